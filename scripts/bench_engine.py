"""Engine benchmark (issue 2 §5): speed, memory and quality of the pseudo-mesh on eq12 / eq13.

    .venv/bin/python scripts/bench_engine.py [--runs 5] [--json OUT]

Each case runs in its own subprocess (so peak RSS is per case): a warm-up trace (fills the numba
cache), then ``--runs`` timed traces; the table shows the median wall time and the median CPU
time of the process (CPU time is what the machine's other load does not inflate). ``cold`` is
the first trace in a fresh process with an *empty* numba cache (compilation included). Quality
numbers come from ``engine.quality.pseudomesh_stats``. The CLI rows time ``python -m engine
trace eq13 -o x.npz`` end to end, with a filled and with an empty numba cache.

Fresh process (issue 13 §5): ``fresh`` is the first trace of each case's process (warm numba
cache: the cached kernels are loaded, numba initialises), against ``wall``, the warm in-process
time (target: within 0.3 s); ``CLI`` runs ``python -m engine trace <case> -o x.npz`` end to end
in a fresh process, against the engine time that process reports (target: within 1 s).

Lines (issue 13 §4): a case with >= 20k lines (the Riemann portrait's Hessian metric at size
scale 0.6, from the shared data; ``--lines-case``) records time against lines from the progress
callback and checks that the last 10 % of the lines cost no more than 2x the first 10 % per line.
"""

import argparse
import json
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fresh_process import fresh_process_env  # scripts/ is this script's folder

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "eq12": dict(source="eq12"),
    "eq13": dict(source="eq13"),
    "eq12 paper": dict(source="eq12", preset="paper"),
    "eq13 paper": dict(source="eq13", preset="paper"),
    "eq12 s=0.25": dict(source="eq12", size_scale=0.25),
}
CLI_ARGS = {
    "eq12": ["eq12"],
    "eq13": ["eq13"],
    "eq12 paper": ["eq12", "--preset", "paper"],
    "eq13 paper": ["eq13", "--preset", "paper"],
    "eq12 s=0.25": ["eq12", "--size-scale", "0.25"],
}
# 21.3k lines (x0.53 gave 24.6k, 18.2k since separatrices obey min_line_length)
LINES_CASE = dict(source="riemann", size_scale=0.48)
TARGETS = (
    "targets: eq12/eq13 <= 0.5 s warm; eq12 s=0.25 <= 20x eq12; CLI warm <= 3 s, cold <= 30 s; "
    "spacing median in [0.85, 1.2], >= 80% in [1/sqrt2, sqrt2], coverage >= 99%, alignment p95 <= 1 deg"
)


def speed_reference():
    """CPU seconds of a fixed pure-Python loop (10M additions): how fast the machine is now."""
    t = time.process_time()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.process_time() - t


def run_case(spec, runs):
    """In the child process: time the case, compute stats, print one JSON line."""
    sys.path.insert(0, str(ROOT))
    from engine.fields import AnalyticField
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    field = AnalyticField(spec["source"], size_scale=spec.get("size_scale", 1.0))
    kw = {"preset": spec["preset"]} if "preset" in spec else {}
    t0, c0 = time.perf_counter(), time.process_time()
    pm = trace(field, **kw)
    first = time.perf_counter() - t0
    first_cpu = time.process_time() - c0
    walls, cpus = [], []
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        pm = trace(field, **kw)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    st = pseudomesh_stats(pm, field)
    out = dict(
        lines=pm.n_lines,
        points=pm.n_points,
        first=first,
        first_cpu=first_cpu,
        wall=statistics.median(walls),
        cpu=statistics.median(cpus),
        rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        spacing_median=st["spacing"]["median"],
        spacing_band=st["spacing"]["share_unit_band"],
        coverage_major=st["coverage"]["major"],
        coverage_minor=st["coverage"]["minor"],
        align_p95=st["alignment"]["p95"],
        median_length=st["fragmentation"]["median_line_length"],
        mean_length=st["fragmentation"]["mean_line_length"],
        timings=pm.timings,
    )
    print(json.dumps(out))


def lines_field(spec):
    """The field of the lines case (None if its shared data is missing)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    from shared_data import shared_data_dir

    from engine.io import read_source
    from engine.sources import load_source

    path = shared_data_dir() / "riemann_portrait" / "Georg_Friedrich_Bernhard_Riemann.jpeg"
    if not path.exists():
        return None
    return load_source(read_source(str(path))).to_field().with_size_scale(spec["size_scale"])


def run_lines_case(spec):
    """In the child process: one warm-up trace, then (seconds, lines) at every progress tick."""
    sys.path.insert(0, str(ROOT))
    from engine.placement import trace

    field = lines_field(spec)
    if field is None:
        print(json.dumps(dict(skipped="shared data not found")))
        return
    trace(field, max_cells=float("inf"))
    log = []
    t0 = time.perf_counter()

    def progress(fraction, message):
        m = re.search(r"(\d+) lines", message)
        if m and not message.startswith("done"):
            log.append((time.perf_counter() - t0, int(m.group(1)), float(fraction)))

    pm = trace(field, progress=progress, max_cells=float("inf"))
    total = time.perf_counter() - t0
    print(json.dumps(dict(lines=pm.n_lines, points=pm.n_points, total=total, log=log, timings=pm.timings)))


def line_costs(log, n_lines):
    """Seconds per line over the first and the last 10 % of the lines (from the progress log:
    rows (seconds, lines, fraction))."""
    t = [row[0] for row in log]
    n = [row[1] for row in log]

    def at(k):  # time at which k lines were traced (linear between ticks)
        for i in range(1, len(n)):
            if n[i] >= k:
                f = (k - n[i - 1]) / max(n[i] - n[i - 1], 1)
                return t[i - 1] + f * (t[i] - t[i - 1])
        return t[-1]

    lo, hi = int(0.1 * n_lines), int(0.9 * n_lines)
    first = (at(lo) - t[0]) / max(lo, 1)
    last = (at(n[-1]) - at(hi)) / max(n[-1] - hi, 1)
    return first, last


def length_costs(log):
    """Seconds per unit of traced metric length over the first and the last 10 % of it (the
    progress fraction is the metric length traced over the expected total, 2 × ∫√det M):
    the same check per unit of work, whatever the lines' lengths (separatrices, traced first,
    are half-lines cut short by their neighbours; the saturation's lines are whole lines)."""
    t = [row[0] for row in log]
    f = [row[2] for row in log]

    def at(x):  # time at which the fraction x was reached (linear between ticks)
        for i in range(1, len(f)):
            if f[i] >= x:
                w = (x - f[i - 1]) / max(f[i] - f[i - 1], 1e-300)
                return t[i - 1] + w * (t[i] - t[i - 1])
        return t[-1]

    lo, hi = f[0] + 0.1 * (f[-1] - f[0]), f[0] + 0.9 * (f[-1] - f[0])
    return (at(lo) - t[0]) / (lo - f[0]), (t[-1] - at(hi)) / (f[-1] - hi)


def cli_case(name, cache_dir, out):
    """``python -m engine trace`` for a benchmark case in a fresh process: (wall, engine total)."""
    env = fresh_process_env(NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "engine", "trace", *CLI_ARGS[name], "-o", out, "--quiet"],
        env=env,
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    wall = time.perf_counter() - t0
    import numpy as np

    with np.load(out) as z:
        engine = json.loads(str(z["meta"]))["timings"]["total"]
    return wall, engine


def child(spec, runs, cache_dir):
    env = fresh_process_env(NUMBA_CACHE_DIR=cache_dir)
    r = subprocess.run(
        [sys.executable, __file__, "--child", json.dumps(spec), "--runs", str(runs)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def cli_time(cache_dir, out):
    env = fresh_process_env(NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "engine", "trace", "eq13", "-o", out, "--quiet"],
        env=env,
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--cold-runs", type=int, default=3, help="CLI runs on an empty numba cache (median)")
    ap.add_argument("--json", help="also write the results as JSON here")
    ap.add_argument("--cli-runs", type=int, default=3, help="CLI runs per case on the warm cache (median)")
    ap.add_argument("--no-lines", action="store_true", help="skip the >= 20k-line case")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--lines-child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        run_case(json.loads(args.child), args.runs)
        return 0
    if args.lines_child:
        run_lines_case(json.loads(args.lines_child))
        return 0
    warm_cache = os.environ.get("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        cold_cache = os.path.join(tmp, "numba_cold")
        # cold: compile everything in a fresh cache (first trace of eq13 in that process)
        cold_run = child(dict(source="eq13"), 1, cold_cache)
        cold, cold_cpu = cold_run["first"], cold_run["first_cpu"]
        for name, spec in CASES.items():
            results[name] = child(spec, args.runs, warm_cache)
        out = os.path.join(tmp, "x.npz")
        cli_time(warm_cache, out)
        cli_warm = statistics.median(cli_time(warm_cache, out) for _ in range(3))
        cli_colds = [cli_time(os.path.join(tmp, f"numba_cli_cold{i}"), out) for i in range(max(1, args.cold_runs))]
        cli_cold = statistics.median(cli_colds)
        for name in results:
            runs = [cli_case(name, warm_cache, out) for _ in range(max(1, args.cli_runs))]
            results[name]["cli"] = statistics.median(w for w, _ in runs)
            results[name]["cli_engine"] = statistics.median(e for _, e in runs)
        lines = None
        if not args.no_lines:
            env = fresh_process_env(NUMBA_CACHE_DIR=warm_cache)
            r = subprocess.run(
                [sys.executable, __file__, "--lines-child", json.dumps(LINES_CASE)],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            lines = json.loads(r.stdout.strip().splitlines()[-1])
    print(
        f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.2f}; python {platform.python_version()}; "
        f"speed reference {speed_reference():.2f} s (a fixed pure-Python loop; this VM varies by up to 1.5x)"
    )
    head = (
        "case",
        "lines",
        "points",
        "wall s",
        "cpu s",
        "pts/s",
        "RSS MB",
        "spacing",
        "in band",
        "cov maj",
        "cov min",
        "align95",
        "med len",
        "mean len",
    )
    print(" | ".join(f"{h:>10}" for h in head))
    for name, r in results.items():
        row = (
            name,
            r["lines"],
            r["points"],
            f"{r['wall']:.3f}",
            f"{r['cpu']:.3f}",
            f"{r['points'] / r['wall']:.0f}",
            f"{r['rss_mb']:.0f}",
            f"{r['spacing_median']:.3f}",
            f"{r['spacing_band']:.3f}",
            f"{r['coverage_major']:.4f}",
            f"{r['coverage_minor']:.4f}",
            f"{r['align_p95']:.3f}",
            f"{r['median_length']:.2f}",
            f"{r['mean_length']:.2f}",
        )
        print(" | ".join(f"{str(v):>10}" for v in row))
    ratio = results["eq12 s=0.25"]["wall"] / results["eq12"]["wall"]
    ratio_cpu = results["eq12 s=0.25"]["cpu"] / results["eq12"]["cpu"]
    print(
        f"scaling: eq12 s=0.25 / eq12 = {ratio:.1f}x wall, {ratio_cpu:.1f}x cpu "
        f"({results['eq12 s=0.25']['points'] / results['eq12']['points']:.1f}x the points)"
    )
    print(
        "fresh process (warm cache) against warm in-process, and the CLI end to end (median of "
        f"{args.cli_runs}) against the engine time it reports:"
    )
    for name, r in results.items():
        ok = r["first"] - r["wall"] <= 0.3 and r["cli"] - r["cli_engine"] <= 1.0
        print(
            f"  {name:12s} fresh {r['first']:.3f} s, warm {r['wall']:.3f} s (+{r['first'] - r['wall']:.3f}); "
            f"CLI {r['cli']:.2f} s, its engine {r['cli_engine']:.3f} s (+{r['cli'] - r['cli_engine']:.2f})"
            f"{'' if ok else '  [target: fresh <= warm + 0.3 s, CLI <= engine + 1 s]'}"
        )
    if lines is not None and "skipped" not in lines:
        first, last = line_costs(lines["log"], lines["lines"])
        verdict = "ok" if last <= 2.0 * first else "FAIL"
        lfirst, llast = length_costs(lines["log"])
        # the saturation alone (after the separatrices, which the fill makes numerous on a photo)
        tm = lines["timings"]
        # (the probes may be spread beside the topology: "probes_wait" is their share of the wall time)
        t_sat = sum(tm.get(k, 0.0) for k in ("topology", "cross_field", "probes_wait", "separatrices"))
        sat_log = [row for row in lines["log"] if row[0] >= t_sat]
        sat_ratio = None
        if len(sat_log) > 10:
            n0 = sat_log[0][1]
            sfirst, slast = line_costs([(t, k - n0, f) for t, k, f in sat_log], sat_log[-1][1] - n0)
            sat_ratio = slast / sfirst
        print(
            f"lines: Riemann portrait x{LINES_CASE['size_scale']}: {lines['lines']} lines, {lines['points']} points "
            f"in {lines['total']:.1f} s; per line: first 10 % {first * 1e3:.2f} ms, last 10 % {last * 1e3:.2f} ms "
            f"({last / first:.2f}x; target <= 2x: {verdict}); per unit of metric length, first / last 10 %: "
            f"{llast / lfirst:.2f}x; the saturation's lines alone (after the separatrices), per line: "
            f"{'n/a' if sat_ratio is None else f'{sat_ratio:.2f}x'}; longest wait between progress updates "
            f"{max(b[0] - a[0] for a, b in zip(lines['log'], lines['log'][1:])):.2f} s"
        )
    elif lines is not None:
        print(f"lines: skipped ({lines['skipped']})")
    print(
        f"cold (empty numba cache, first trace of eq13, compilation included): {cold:.1f} s wall, {cold_cpu:.1f} s cpu"
    )
    print(
        f"CLI end to end (trace eq13 -o x.npz): warm {cli_warm:.2f} s, cold {cli_cold:.1f} s "
        f"(median of {len(cli_colds)}: {', '.join(f'{t:.1f}' for t in cli_colds)})"
    )
    print(TARGETS)
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                dict(
                    cases=results,
                    cold=cold,
                    cold_cpu=cold_cpu,
                    cli_warm=cli_warm,
                    cli_cold=cli_cold,
                    cli_colds=cli_colds,
                    scaling=ratio,
                    lines=lines,
                ),
                indent=2,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
