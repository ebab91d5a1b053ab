"""Benchmark of the 3-D tensor surfaces (issue 6): all three families on a 64³ grid in <= 10 s.

Cases (warm: one untimed run first fills the numba cache, then ``--repeats`` timed runs; the
table gives the median of each phase of engine.surfaces.tensor_surfaces):

    spherical       SphericalField() (centre 0 0 0, default sizes), 64³ analysis grid   <= 10 s
    spherical-grid  the off-centre spherical metric as 57³ grid samples (trilinear)    <= 10 s

The wall time is what the target is about; the CPU time (this process, all threads) is printed
too because this benchmark often runs on a shared machine, where wall time is inflated by
other jobs (load average printed). Exit code 1 if a case misses its target.

Usage: python scripts/bench_surfaces.py [--cases spherical] [--repeats 3] [--resolution 64]
"""

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

from engine.fields3d import SphericalField, sample_grid3d  # noqa: E402
from engine.surfaces import tensor_surfaces  # noqa: E402

TARGET = 10.0


def case_field(name):
    if name == "spherical":
        return SphericalField()
    if name == "spherical-grid":
        return sample_grid3d(SphericalField(center=(0.2, -0.15, 0.1)), (57, 57, 57))
    raise SystemExit(f"unknown case {name!r}")


CASES = ("spherical", "spherical-grid")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per case after the warm-up (default 3)")
    ap.add_argument("--resolution", type=int, default=64, help="analysis-grid nodes per side (default 64)")
    args = ap.parse_args(argv)
    failed = False
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs")
    for name in [c for c in args.cases.split(",") if c]:
        field = case_field(name)
        tensor_surfaces(field, resolution=args.resolution)  # warm-up: numba cache
        runs = []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            result = tensor_surfaces(field, resolution=args.resolution)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            runs.append(dict(result.timings, wall=wall, cpu=cpu))
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        phases = " ".join(f"{k}={v:.2f}" for k, v in med.items() if k not in ("total", "wall", "cpu"))
        faces = sum(len(f.faces) for f in result.families)
        surfaces = [f.n_surfaces for f in result.families]
        ok = med["wall"] <= TARGET
        failed |= not ok
        print(
            f"{name:15s} {args.resolution}^3  median {med['wall']:.2f} s wall ({med['cpu']:.2f} s CPU) of {args.repeats} "
            f"(target <= {TARGET:.0f} s: {'ok' if ok else 'MISSED'})  surfaces {surfaces}  faces {faces}"
        )
        print(f"{'':15s} phases (median s): {phases}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
