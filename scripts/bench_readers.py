"""Reading benchmark (issue 13, item 3): a 1M-vertex P1 metric through the CLI, end to end.

Writes a 1001 × 1001-vertex grid over [0, 7] × [0, 9] (2M triangles) carrying Eq. 13's metric
(diag(h1(x)⁻², h2(y)⁻²), rotated by a gentle angle field so the tensors are not diagonal) as
ASCII Medit ``.mesh``/``.sol`` and as binary ``.meshb``/``.solb`` (version 2: 32-bit integers,
64-bit floats) in a temporary folder, then times ``python -m engine trace FILE -o out.npz
--size-scale S --quiet`` in a fresh process (warm numba cache) and reads the child's peak RSS
(``resource.getrusage(RUSAGE_CHILDREN)`` after each run, in a fresh helper process per run so
the maximum is that run's). ``S`` is chosen so that the trace itself takes about 1-2 s: the point
is the reading. The trace's own time (the CLI's "in X s") is printed too.

Targets: ASCII ≤ 5 s, binary ≤ 3 s end to end, peak RSS ≤ 800 MB.

Usage: python scripts/bench_readers.py [--n 1001] [--repeats 3] [--size-scale 3] [--formats ascii,binary]
"""

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

import numpy as np  # noqa: E402
from fresh_process import fresh_process_env  # noqa: E402  (scripts/ is this script's folder)


def h_profile(t, a, b):
    """Eq. 11/13's piecewise size profile with breakpoints 2, a, b (vectorised)."""
    out = np.empty_like(t)
    m1 = t <= 2.0
    m2 = (t > 2.0) & (t <= a)
    m3 = (t > a) & (t <= b)
    m4 = t > b
    mid = 2.0 * a
    out[m1] = 1.0 - 19.0 * t[m1] / 40.0
    out[m2] = 20.0 ** ((2.0 * t[m2] - mid) / (b - 2.0))
    out[m3] = 5.0 ** ((mid - 2.0 * t[m3]) / (b - 2.0))
    out[m4] = 0.2 + (t[m4] - b) ** 4 / 20.0
    return out


def grid_metric(n):
    """(vertices (n², 2), triangles (2(n-1)², 3) 0-based, tensors (n², 3))."""
    from engine.io import grid_triangles, grid_vertices

    v = grid_vertices(n, n, (0.0, 0.0), (7.0 / (n - 1), 9.0 / (n - 1)))
    t = grid_triangles(n, n)
    x, y = v[:, 0], v[:, 1]
    h1 = h_profile(x, 3.5, 5.0)
    h2 = h_profile(y, 4.5, 7.0)
    l1, l2 = h1**-2.0, h2**-2.0
    th = 0.15 * np.sin(0.5 * x) * np.cos(0.4 * y)
    c, s = np.cos(th), np.sin(th)
    m11 = l1 * c * c + l2 * s * s
    m12 = (l1 - l2) * c * s
    m22 = l1 * s * s + l2 * c * c
    return v, t, np.column_stack([m11, m12, m22])


def write_files(folder, n):
    from engine.io import medit

    v, t, m = grid_metric(n)
    t0 = time.perf_counter()
    medit.write_mesh(os.path.join(folder, "grid.mesh"), v, t)
    medit.write_sol(os.path.join(folder, "grid.sol"), [("metric", "tensor", m)])
    t_ascii = time.perf_counter() - t0
    t_bin = None
    if hasattr(medit, "write_meshb"):
        t0 = time.perf_counter()
        medit.write_meshb(os.path.join(folder, "grid.meshb"), v, t)
        medit.write_solb(os.path.join(folder, "grid.solb"), [("metric", "tensor", m)])
        t_bin = time.perf_counter() - t0
    return t_ascii, t_bin


_CHILD = r"""
import resource, subprocess, sys, time, json
t0 = time.perf_counter()
r = subprocess.run(sys.argv[1:], capture_output=True, text=True)
wall = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
print(json.dumps(dict(code=r.returncode, wall=wall, rss=rss, stderr=r.stderr[-2000:])))
"""


def run_trace(path, out, size_scale):
    cmd = [sys.executable, "-m", "engine", "trace", path, "-o", out, "--size-scale", str(size_scale), "--quiet"]
    env = fresh_process_env()
    r = subprocess.run([sys.executable, "-c", _CHILD, *cmd], capture_output=True, text=True, env=env, check=True)
    res = json.loads(r.stdout.strip().splitlines()[-1])
    if res["code"] != 0:
        raise SystemExit(f"trace failed ({res['code']}): {res['stderr']}")
    m = re.search(r"(\d+) lines, (\d+) points in ([0-9.]+) s", res["stderr"])
    res["lines"], res["points"], res["trace"] = (
        (int(m.group(1)), int(m.group(2)), float(m.group(3))) if m else (0, 0, 0.0)
    )
    return res


_READ = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from engine.io import read_source
d = read_source(sys.argv[1])
print(json.dumps(dict(read=time.perf_counter() - t0, rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)))
"""


def run_read(path):
    """read_source alone in a fresh process: (seconds, peak RSS MB)."""
    env = fresh_process_env()
    r = subprocess.run([sys.executable, "-c", _READ, path], capture_output=True, text=True, env=env, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1001, help="vertices per side (default 1001)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--size-scale", type=float, default=3.0)
    ap.add_argument("--formats", default="ascii,binary")
    ap.add_argument("--keep", metavar="DIR", help="write the files here (and keep them) instead of a temporary folder")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or tmp
        os.makedirs(folder, exist_ok=True)
        t_ascii, t_bin = write_files(folder, args.n)
        sizes = {f: os.path.getsize(os.path.join(folder, f)) / 1e6 for f in os.listdir(folder) if f.startswith("grid.")}
        print(
            f"{args.n} x {args.n} vertices; written in {t_ascii:.1f} s (ASCII)"
            + (f", {t_bin:.1f} s (binary)" if t_bin is not None else "")
            + "; sizes MB: "
            + ", ".join(f"{k} {v:.0f}" for k, v in sorted(sizes.items()))
        )
        targets = {"ascii": ("grid.mesh", 5.0), "binary": ("grid.meshb", 3.0)}
        out = os.path.join(tmp, "out.npz")
        # warm the numba cache (a changed engine recompiles on its first run) on a small grid
        from engine.io import medit

        v, t, m = grid_metric(21)
        medit.write_mesh(os.path.join(tmp, "warm.mesh"), v, t)
        medit.write_sol(os.path.join(tmp, "warm.sol"), [("metric", "tensor", m)])
        run_trace(os.path.join(tmp, "warm.mesh"), out, args.size_scale)
        for fmt in args.formats.split(","):
            name, target = targets[fmt]
            path = os.path.join(folder, name)
            if not os.path.exists(path):
                print(f"{fmt}: {name} not written (no binary writer)")
                continue
            reads = [run_read(path) for _ in range(args.repeats)]
            rd = statistics.median(r["read"] for r in reads)
            rd_rss = statistics.median(r["rss"] for r in reads)
            each_read = ", ".join("%.2f" % r["read"] for r in reads)
            print(f"{fmt:>6}: read_source alone {rd:.2f} s (runs {each_read}), peak RSS {rd_rss:.0f} MB")
            runs = [run_trace(path, out, args.size_scale) for _ in range(args.repeats)]
            wall = statistics.median(r["wall"] for r in runs)
            rss = statistics.median(r["rss"] for r in runs)
            tr = statistics.median(r["trace"] for r in runs)
            each = ", ".join(f"{r['wall']:.2f}" for r in runs)
            print(
                f"{fmt:>6}: end to end {wall:.2f} s (runs {each}; target "
                f"<= {target:g} s), trace {tr:.2f} s, peak RSS {rss:.0f} MB (target <= 800), "
                f"{runs[0]['lines']} lines, {runs[0]['points']} points"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
