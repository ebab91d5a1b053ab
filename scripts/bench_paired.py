"""A/B trace time against another checkout, in paired runs (issue 14's cost target: ≤ 20 % over
the trace time of 637aeef, when the issue was filed).

This VM's speed drifts by up to 1.5 × within minutes, so the medians of two separate benchmark
runs are not comparable. Here two long-lived worker processes, one per checkout (each with its
own numba cache, ``<checkout>/.numba_cache``), load the same case once, trace it once to warm
up, then trace it alternately (A B, B A, A B, ...) ``--pairs`` times; each reports the CPU
seconds of its ``trace(field)`` call. Printed per case: both medians, and the median of the
per-pair ratios (this checkout / the base), the number to hold against a target. The cases
are interleaved within each round of pairs (every case once per round), so that the drift
moves all of them alike and the per-point ratio between two cases is comparable too.

Cases: eq11, eq12, eq13, their ``_paper`` variants (``--preset paper``), ``eq12_s0.25`` (size
scale 0.25), and the real metrics ``mmg`` (MMG supersonic, Hessian of |f1|/f4, whole mesh) and
``su2`` (SU2 transonic, Hessian of Mach), and ``peer`` (issue 13's VTK problem as a P1 metric on
a 201 × 201 grid, d_sep 0.02), default parameters, seed 0. With both ``peer`` and ``eq13`` it
also prints the P1 cost per point against the analytic one (issue 13, item 2: ≤ 1.5 ×), for
both checkouts.

    python scripts/bench_paired.py [--base ../wt-base] [--cases su2,eq13] [--pairs 12]

(``git worktree add ../wt-base 637aeef`` makes the base checkout; without one, and without
``--base``, the script says so and exits 0, as ``make bench`` runs it.)
"""

import argparse
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The worker runs inside a checkout (its cwd), so it imports that checkout's engine; the source
# options moved from engine.sources to engine.cli.source_options after 637aeef.
WORKER = r"""
import argparse, os, sys, time
sys.path.insert(0, os.getcwd())
try:
    from engine.cli.source_options import add_source_arguments, field_from_args
except ImportError:
    from engine.sources import add_source_arguments, field_from_args
from engine.fields import AnalyticField
from engine.placement import trace

data = sys.argv[1]
real = {
    "mmg": [os.path.join(data, "mmg_naca_supersonic", "naca-multiSols.mesh"), "--hessian-of", "norm(f1)/f4"],
    "su2": [os.path.join(data, "su2_naca0012_transonic", "mesh_NACA0012_inv.su2"), "--hessian-of", "mach"],
}
loaded = {}


def case(name):
    if name not in loaded:
        kw = {"seed": 0}
        if name == "peer":  # issue 13's VTK problem as a P1 metric, d_sep 0.02
            sys.path.insert(0, os.path.join(os.getcwd(), "scripts"))
            import bench_peer_vtk

            field = bench_peer_vtk.p1_field(0.02)
        elif name in real:
            p = argparse.ArgumentParser()
            add_source_arguments(p)
            field = field_from_args(p.parse_args(real[name]))
        else:
            base = name.split("_")[0]
            field = AnalyticField(base, size_scale=0.25) if name.endswith("_s0.25") else AnalyticField(base)
            if name.endswith("_paper"):
                kw["preset"] = "paper"
        trace(field, **kw)  # warm-up: kernels loaded, caches filled
        loaded[name] = (field, kw)
    return loaded[name]


for line in sys.stdin:
    field, kw = case(line.strip())
    c0 = time.process_time()
    pm = trace(field, **kw)
    print(f"{time.process_time() - c0:.6f} {pm.n_lines} {pm.n_points}", flush=True)
"""


class Worker:
    """One checkout's worker process: ``time(case)`` → (CPU seconds, lines, points)."""

    def __init__(self, checkout, data):
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(checkout, ".numba_cache"))
        env.pop("PYTHONPATH", None)
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER, data],
            cwd=checkout,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def time(self, case):
        self.proc.stdin.write(case + "\n")
        self.proc.stdin.flush()
        reply = self.proc.stdout.readline().split()
        if len(reply) != 3:
            print(f"error: the worker in {self.proc.args[-2:]} stopped at case {case!r}", file=sys.stderr)
            sys.exit(2)
        return float(reply[0]), int(reply[1]), int(reply[2])

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=60)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=None, help="the other checkout (default: ../wt-base, if it is there)")
    ap.add_argument("--cases", default="eq12,eq13,eq13_paper,su2")
    ap.add_argument("--pairs", type=int, default=12)
    args = ap.parse_args()
    sys.path.insert(0, ROOT)
    from scripts.shared_data import shared_data_dir

    if args.base is None:  # `make bench` runs every benchmark without arguments
        args.base = os.path.join(os.path.dirname(ROOT), "wt-base")
        if not os.path.isdir(args.base):
            print(f"skipped: no base checkout at {args.base} (git worktree add {args.base} 637aeef, or --base DIR)")
            return
    base = os.path.abspath(args.base)
    if not os.path.isfile(os.path.join(base, "engine", "placement.py")):
        print(f"error: {base} is not a checkout of this project (no engine/placement.py)", file=sys.stderr)
        sys.exit(2)
    data = str(shared_data_dir())
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; this checkout {ROOT}, base {base}")
    this, other = Worker(ROOT, data), Worker(base, data)
    per_point = {}  # case -> (this, base) median µs per point
    try:
        names = args.cases.split(",")
        for name in names:  # the first call of a case also loads and warms it up
            this.time(name)
            other.time(name)
        # the cases are interleaved within each pair round, so that the VM's drift moves every
        # case alike and the per-point ratio between two cases (peer / eq13) is paired too
        t_this = {name: [] for name in names}
        t_base = {name: [] for name in names}
        counts = {}
        for k in range(args.pairs):
            for name in names:
                order = (this, other) if k % 2 == 0 else (other, this)
                for w in order:
                    t, lines, points = w.time(name)
                    (t_this if w is this else t_base)[name].append(t)
                    counts[(name, w is this)] = (lines, points)
        for name in names:
            mine, theirs = counts[(name, True)], counts[(name, False)]
            ratio = statistics.median(a / b for a, b in zip(t_this[name], t_base[name]))
            per_point[name] = tuple(  # µs per point (None with no points: eq11 blank at the base)
                1e6 * statistics.median(t) / n if n else None
                for t, n in ((t_this[name], mine[1]), (t_base[name], theirs[1]))
            )
            print(
                f"{name:12s} this {statistics.median(t_this[name]):.3f} s ({mine[0]} lines, {mine[1]} points), "
                f"base {statistics.median(t_base[name]):.3f} s ({theirs[0]} lines, {theirs[1]} points); "
                f"median paired ratio {ratio:.3f} (n = {args.pairs})",
                flush=True,
            )
        if "peer" in per_point and "eq13" in per_point:  # issue 13 item 2: P1 ≤ 1.5 × analytic
            (p1, p1_base), (an, an_base) = per_point["peer"], per_point["eq13"]
            print(
                f"P1 cost per point (peer) against analytic (eq13): this {p1:.1f} / {an:.1f} µs = {p1 / an:.2f} x, "
                f"base {p1_base:.1f} / {an_base:.1f} µs = {p1_base / an_base:.2f} x (target <= 1.5 x)"
            )
    finally:
        this.close()
        other.close()


if __name__ == "__main__":
    main()
