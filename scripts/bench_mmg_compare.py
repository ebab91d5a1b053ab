"""Does the pseudo-mesh look like MMG's adapted mesh of the same metric? (issue 15 §1)

For each real case (default source options, as in ``stats``): trace the pseudo-mesh
(``engine.placement.trace``, default parameters) and adapt the source mesh to the *same* metric
with MMG2D (PyPI ``mmgpy``, no gradation: ``hgrad=-1``). Both are measured on the same coarse
cells (:func:`engine.crossings.density_cells`, about 16 unit cells each):

- pseudo-mesh cell density = crossings of a major and a minor line per unit metric area ∫√det M
  (1.0 for a perfect unit pseudo-mesh);
- MMG density = vertices × √3/2 per unit metric area (a unit equilateral triangle has area √3/4
  and a mesh has about two triangles per vertex: 1.0 for a perfect unit mesh).

Reported per case: both global densities, the share of metric area where the two agree within
±30 % (|d_pm − d_mmg| ≤ 0.3·d_mmg, cells with at least 2 unit cells of metric area), and the
share where each is within ±30 % of 1.0 (its own unit-ness).

The measure's own noise floor, from the same cells: the pseudo-mesh against itself traced with
another seed (``pm/pm``), and MMG's mesh against a second MMG mesh of the same metric (MMG run
again on its own result, ``MMG/MMG``). Two equally good meshes of one metric do not agree
everywhere on cells of a few unit cells (a cell's count moves by the lines its border cuts);
these columns say how far below them the pseudo-mesh against MMG is, i.e. how much of the gap
is the measure and how much a real difference.

Usage: python scripts/bench_mmg_compare.py [--cases mmg,su2,laminar] [--tol 0.3] [--smooth N]
"""

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

import numpy as np  # noqa: E402

from engine.crossings import cell_density, density_agreement, density_cells, points_density  # noqa: E402
from engine.io import read_source  # noqa: E402
from engine.sources import load_source  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "scripts"))
from shared_data import shared_data_dir  # noqa: E402

DATA = str(shared_data_dir())
CASES = {
    "mmg": (os.path.join(DATA, "mmg_naca_supersonic", "naca-multiSols.mesh"), dict(hessian_of="norm(f1)/f4")),
    "su2": (os.path.join(DATA, "su2_naca0012_transonic", "mesh_NACA0012_inv.su2"), dict(hessian_of="mach")),
    "laminar": (os.path.join(DATA, "su2_naca0012_laminar", "mesh_NACA0012_lam_hybrid_v1.su2"), dict()),
}
MMG_CELL_AREA = np.sqrt(3.0) / 2.0  # metric area per vertex of a unit equilateral mesh


def mmg_vertices(ms, passes=1):
    """Vertices (N, 2) of MMG2D's adaptation of the source mesh to its metric (hgrad −1);
    ``passes`` = 2 adapts MMG's result once more (a second mesh of the same metric: MMG
    carries the metric over to its own mesh)."""
    import mmgpy

    mesh = mmgpy.MmgMesh2D(np.ascontiguousarray(ms.vertices, np.float64), np.ascontiguousarray(ms.triangles, np.int32))
    mesh.set_field("tensor", np.ascontiguousarray(ms.metric, np.float64))
    for _ in range(passes):
        mesh.remesh(verbose=-1, hgrad=-1)
    return np.asarray(mesh.get_vertices(), np.float64)[:, :2]


def run_case(path, options, tol):
    from engine.placement import trace

    t0 = time.perf_counter()
    ms = load_source(read_source(path), **options)
    field = ms.to_field()
    pm = trace(field)
    t_trace = time.perf_counter() - t0
    cells = density_cells(field)
    pmd = cell_density(pm, field, cells)
    t0 = time.perf_counter()
    verts = mmg_vertices(ms)
    t_mmg = time.perf_counter() - t0
    mmd = points_density(verts, MMG_CELL_AREA, cells, field.unit_cells())
    pm_again = cell_density(trace(field, seed=1), field, cells)
    mmg_again = points_density(mmg_vertices(ms, passes=2), MMG_CELL_AREA, cells, field.unit_cells())
    return {
        "lines": pm.n_lines,
        "mmg_vertices": len(verts),
        "unit_cells": float(field.unit_cells()),
        "pm": pmd.density_global,
        "mmg": mmd.density_global,
        "agree": density_agreement(pmd, mmd, tol),
        "pm_unit": density_agreement(pmd, None, tol),
        "mmg_unit": density_agreement(mmd, None, tol),
        "pm_pm": density_agreement(pm_again, pmd, tol),
        "mmg_mmg": density_agreement(mmg_again, mmd, tol),
        "t_trace": t_trace,
        "t_mmg": t_mmg,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    ap.add_argument("--tol", type=float, default=0.3, help="relative agreement tolerance (default 0.3)")
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    for c in names:
        if c not in CASES:
            ap.error(f"unknown case {c!r}")
    pct = f"±{100 * args.tol:.0f}%"
    print(
        f"{'case':8s} {'∫√detM':>8s} {'lines':>6s} {'MMG vx':>7s} {'pm dens':>8s} {'MMG dens':>8s} "
        f"{'agree ' + pct:>10s} {'pm/pm':>7s} {'MMG/MMG':>8s} {'pm~1 ' + pct:>10s} {'MMG~1 ' + pct:>10s} "
        f"{'trace s':>8s} {'MMG s':>6s}"
    )
    for name in names:
        r = run_case(*CASES[name], args.tol)
        print(
            f"{name:8s} {r['unit_cells']:8.0f} {r['lines']:6d} {r['mmg_vertices']:7d} {r['pm']:8.3f} "
            f"{r['mmg']:8.3f} {100 * r['agree']:9.1f}% {100 * r['pm_pm']:6.1f}% {100 * r['mmg_mmg']:7.1f}% "
            f"{100 * r['pm_unit']:9.1f}% {100 * r['mmg_unit']:9.1f}% "
            f"{r['t_trace']:8.1f} {r['t_mmg']:6.1f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
