"""Benchmark of the metric topology (issue 4, §5): degenerate points, separatrices, curves, regions.

Cases, with the issue's targets (warm, seconds, median of ``--repeats`` runs after a warm-up):

    p1-1m         a P1 mesh of ~1M triangles (the portrait's Hessian metric on a 707 × 708
                  node crop of its pixel grid, two triangles per pixel): locate the degenerate
                  points triangle by triangle                                        locate <= 1
    riemann       the Riemann portrait's Hessian metric (engine.sources defaults, a 903 × 986
                  bilinear grid, no smoothing): locate + classify (δ, separatrix rays) and the
                  whole topology; then the full pseudo-mesh with separatrices           trace <= 60
    riemann-s10   the same after --smooth 10 --relax 0.1                               trace <= 20
    eq13          the analytic Eq. 13 (graded background, degenerate curves)

Columns: points (K), wedges/trisectors, seeds (separatrix half-lines passed to trace, after the
wedge/trisector pairs closer than one metric unit cancel: engine.topology.cancel_pairs),
locate, classify (δ + separatrix rays), topology (all products, incl. curves and isotropic
regions), trace (engine.placement.trace, separatrices on), lines. The paper reports about
140 thousand degenerate points for its portrait.

Wall times are what the targets are about; CPU times (this process, all threads) are printed
too, with the load average, because the machine is often shared.

Usage: python scripts/bench_topology.py [--cases p1-1m,riemann] [--repeats 3] [--no-trace]
"""

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

import numpy as np  # noqa: E402

from engine import topology as T  # noqa: E402
from engine.fields import AnalyticField, P1Field  # noqa: E402
from engine.io import grid_triangles  # noqa: E402
from engine.sources import load_field  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "scripts"))
from shared_data import shared_data_dir  # noqa: E402

DATA = str(shared_data_dir())
RIEMANN = os.path.join(DATA, "riemann_portrait", "Georg_Friedrich_Bernhard_Riemann.jpeg")


def riemann(smooth=0):
    opts = dict(smooth=smooth, relax=0.1) if smooth else {}
    return load_field(RIEMANN, **opts)


def p1_million():
    """The portrait metric as a P1 field on a crop of its pixel grid with ~1M triangles."""
    g = riemann()
    ny, nx = g.shape
    cx, cy = min(nx, 707), min(ny, 708)
    tens = g.tensors[:cy, :cx].reshape(-1, 3)
    X, Y = np.meshgrid(np.arange(cx, dtype=float), np.arange(cy, dtype=float))
    verts = np.stack([X.ravel(), Y.ravel()], axis=1)
    return P1Field(verts, grid_triangles(cy, cx), tens, name="riemann-p1-crop")


CASES = {
    "p1-1m": (p1_million, {"locate": 1.0}),
    "riemann": (lambda: riemann(0), {"trace": 60.0}),
    "riemann-s10": (lambda: riemann(10), {"trace": 20.0}),
    "eq13": (lambda: AnalyticField("eq13"), {}),
}


def run_once(field, bg, do_trace):
    t = {}
    t0, c0 = time.perf_counter(), time.process_time()
    xy, grad, cell = T.locate_degenerate_points(field, bg)
    t["locate"] = time.perf_counter() - t0
    t["locate_cpu"] = time.process_time() - c0
    t0 = time.perf_counter()
    kind, _, _ = T.classify(grad)
    rows, _ = T.separatrices(xy, grad)
    t["classify"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    topo = T.compute_topology(field)
    t["topology"] = time.perf_counter() - t0
    seeds, _ = T.separatrix_seeds(field, topo=topo)
    counts = dict(
        points=len(xy),
        wedges=int((kind == T.WEDGE).sum()),
        trisectors=int((kind == T.TRISECTOR).sum()),
        seeds=len(seeds),
        curves=len(topo["degenerate_curves_offsets"]) - 1,
        iso_share=float(topo["isotropic_area_share"]),
        lines=0,
        cancelled=int((topo["degenerate_partner"] >= 0).sum()),
    )
    if do_trace:
        from engine.placement import trace

        t0, c0 = time.perf_counter(), time.process_time()
        pm = trace(field)
        t["trace"] = time.perf_counter() - t0
        t["trace_cpu"] = time.process_time() - c0
        counts["lines"] = pm.n_lines
        counts["sep_lines"] = int((pm.line_origin == 1).sum())
    return t, counts


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per case after the warm-up (default 3)")
    ap.add_argument("--no-trace", action="store_true", help="topology only, no pseudo-mesh")
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    for c in names:
        if c not in CASES:
            ap.error(f"unknown case {c!r}")
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} CPUs")
    print(
        f"{'case':12s} {'points':>7s} {'wedge':>6s} {'trisec':>6s} {'seeds':>7s} {'curves':>6s} {'iso%':>5s} "
        f"{'locate':>7s} {'classify':>8s} {'topology':>8s} {'trace':>7s} {'lines':>6s}  targets"
    )
    failed = False
    for name in names:
        make, targets = CASES[name]
        field = make()
        bg = T.background_for(field)
        do_trace = not args.no_trace and name != "p1-1m"
        run_once(field, bg, do_trace)  # warm-up (numba caches)
        runs = [run_once(field, bg, do_trace) for _ in range(args.repeats)]
        med = {p: statistics.median(r[0][p] for r in runs) for p in runs[0][0]}
        c = runs[-1][1]
        verdict = []
        for phase, limit in targets.items():
            if phase in med:
                ok = med[phase] <= limit
                failed |= not ok
                verdict.append(f"{phase} <= {limit:g}: {'ok' if ok else 'SLOW'}")
        tr = f"{med['trace']:7.2f}" if "trace" in med else f"{'-':>7s}"
        print(
            f"{name:12s} {c['points']:7d} {c['wedges']:6d} {c['trisectors']:6d} {c['seeds']:7d} {c['curves']:6d} "
            f"{100 * c['iso_share']:5.1f} {med['locate']:7.3f} {med['classify']:8.3f} {med['topology']:8.3f} "
            f"{tr} {c['lines']:6d}  {'; '.join(verdict)}",
            flush=True,
        )
        cpu = f"locate {med['locate_cpu']:.3f} s" + (f", trace {med['trace_cpu']:.2f} s" if "trace_cpu" in med else "")
        print(
            f"{'':12s} CPU (this process, all threads): {cpu}; {c['cancelled']} points cancelled in pairs (not seeded); separatrix lines {c.get('sep_lines', 0)}",
            flush=True,
        )
    return 0  # SLOW rows are reported, not fatal (timings depend on the machine)


if __name__ == "__main__":
    sys.exit(main())
