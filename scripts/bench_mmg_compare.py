"""Does the pseudo-mesh look like MMG's adapted mesh of the same metric? (issue 15 §1)

For each real case (default source options, as in ``stats``): trace the pseudo-mesh
(``engine.placement.trace``, default parameters) and adapt the source mesh to the *same* metric
with MMG2D (PyPI ``mmgpy``, no gradation: ``hgrad=-1``). Both are measured on the same map
cells (:func:`engine.crossings.density_cells`: about 16 unit cells each where the metric is
fine, larger where it is coarse; metric areas summed on sub-triangles of the source mesh):

- pseudo-mesh cell density = crossings of a major and a minor line per unit metric area ∫√det M
  (1.0 for a perfect unit pseudo-mesh);
- MMG density = triangles × √3/4 per unit metric area (a unit equilateral triangle has metric
  area √3/4: 1.0 for a perfect unit mesh), each triangle in the cell of its centroid. The
  issue's first definition, vertices × √3/2 (a mesh has about two triangles per vertex),
  counts a boundary vertex, which has about half an interior vertex's triangles, as a whole
  one: along the far field and the wall it put MMG's density 1.5-2 × above its triangles'.

The metric's own unit-ness, on the band ``stats`` uses (issue 15 §5: a band target the
pseudo-mesh misses may be the metric's fault): the share of MMG's edges whose metric length is
in [1/√2, √2] (MMG's own quality histogram; Simpson's rule on MMG's interpolated metric), over
the domain and within 10 metric units of the wall (edge midpoints, engine.walls), next to the
pseudo-mesh's spacing band (``stats``) on the same two regions. ``--smooth N`` smooths the
metric first (Eq. 14 with engine.sources' default ω = 0.1), as the smoothed targets are measured.

By the metric's size growth per metric unit (engine.operations.triangle_growth, in the bins
of engine.quality.GROWTH_BINS: up to 1.3, MMG's default hgrad, to over 4), a second line per
case gives the share of the pseudo-mesh's spacing samples and of MMG's edges in each bin and
their unit bands (``stats``' ``spacing.by_growth``; an edge by its midpoint's source triangle).
``--hgrad X`` grades the metric first (engine.operations.gradation), as ``--smooth`` smooths it.

Reported per case: both global densities, the share of metric area where the two agree within
±30 % (|d_pm − d_mmg| ≤ 0.3·d_mmg, cells with at least 2 unit cells of metric area), and the
share where each is within ±30 % of 1.0 (its own unit-ness).

The measure's own noise floor, from the same cells: the pseudo-mesh against itself traced with
another seed (``pm/pm``), and MMG's mesh against a second MMG mesh of the same metric (MMG run
again on its own result, ``MMG/MMG``). Two equally good meshes of one metric do not agree
everywhere on cells of a few unit cells (a cell's count moves by the lines its border cuts);
these columns say how far below them the pseudo-mesh against MMG is, i.e. how much of the gap
is the measure and how much a real difference. ``unit/MMG``: the agreement a perfect unit
pseudo-mesh (density exactly 1.0 in every cell) would have with MMG, the bound that MMG's own
departures from unit density put on the comparison (where MMG's density is below 1/1.3 or above
1/0.7, no unit pseudo-mesh agrees with it).

``--maps DIR`` writes, per case, DIR/density_<case>.png: the pseudo-mesh's density, MMG's and
their ratio on the map cells (log scale), each cell labelled with its metric area.

Usage: python scripts/bench_mmg_compare.py [--cases mmg,su2,laminar] [--tol 0.3] [--smooth N] [--hgrad X] [--maps DIR]
       [--seed S]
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
    "mmg": (
        os.path.join(DATA, "mmg_naca_supersonic", "naca-multiSols.mesh"),
        dict(hessian_of="norm(f1)/f4", domain="f6"),  # the fluid only, as the figures (the file meshes the inside too)
    ),
    "su2": (os.path.join(DATA, "su2_naca0012_transonic", "mesh_NACA0012_inv.su2"), dict(hessian_of="mach")),
    "laminar": (os.path.join(DATA, "su2_naca0012_laminar", "mesh_NACA0012_lam_hybrid_v1.su2"), dict()),
}
MMG_TRIANGLE_AREA = np.sqrt(3.0) / 4.0  # metric area of a unit equilateral triangle


def mmg_mesh(ms, passes=1):
    """(vertices (N, 2), triangles (T, 3), metric rows (N, 3)) of MMG2D's adaptation of the
    source mesh to its metric (hgrad −1; the metric is MMG's, interpolated onto its vertices);
    ``passes`` = 2 adapts MMG's result once more (a second mesh of the same metric: MMG carries
    the metric over to its own mesh). MMG's Hausdorff bound (hausd 0.01) refines the curved far
    field a little beyond the metric; without it (hausd 100) MMG's global density moves by
    0.2-2.6 % and the agreement below by -3 to +5 points."""
    import mmgpy

    mesh = mmgpy.MmgMesh2D(np.ascontiguousarray(ms.vertices, np.float64), np.ascontiguousarray(ms.triangles, np.int32))
    mesh.set_field("tensor", np.ascontiguousarray(ms.metric, np.float64))
    for _ in range(passes):
        mesh.remesh(verbose=-1, hgrad=-1)
    return (
        np.asarray(mesh.get_vertices(), np.float64)[:, :2],
        np.asarray(mesh.get_triangles(), np.int64),
        np.asarray(mesh.get_field("tensor"), np.float64),
    )


def edge_lengths(mesh):
    """(edges (E, 2), metric lengths (E,)) of a mesh's unique edges: Simpson's rule on the
    metric interpolated linearly along the edge (the ends' and the midpoint's tensors)."""
    from figures.meshers import element_edges

    verts, tris, metric = mesh
    e = element_edges(tris)
    d = verts[e[:, 1]] - verts[e[:, 0]]

    def norm(m):
        return np.sqrt(np.maximum(m[:, 0] * d[:, 0] ** 2 + 2 * m[:, 1] * d[:, 0] * d[:, 1] + m[:, 2] * d[:, 1] ** 2, 0))

    ma, mb = metric[e[:, 0]], metric[e[:, 1]]
    return e, (norm(ma) + 4.0 * norm(0.5 * (ma + mb)) + norm(mb)) / 6.0


def edge_bands(mesh, field):
    """Share of MMG's edges with metric length in the unit band: (all, within WALL_BAND of the
    wall or NaN without a wall)."""
    from engine.quality import UNIT_BAND
    from engine.walls import WALL_BAND, wall_distance, wall_distance_at

    e, length = edge_lengths(mesh)
    inb = (length >= UNIT_BAND[0]) & (length <= UNIT_BAND[1])
    dist = wall_distance(field)
    if dist is None:
        return float(inb.mean()), float("nan")
    mid = 0.5 * (mesh[0][e[:, 0]] + mesh[0][e[:, 1]])
    near = wall_distance_at(field, mid, dist) <= WALL_BAND
    return float(inb.mean()), (float(inb[near].mean()) if near.any() else float("nan"))


def edge_bands_by_growth(mesh, field):
    """Share of MMG's edges in the unit band per bin of engine.quality.GROWTH_BINS, by the size
    growth (per metric unit) of the source triangle holding the edge's midpoint, as the
    pseudo-mesh's ``spacing.by_growth``: [(share of the edges, share in band)]."""
    from engine.quality import GROWTH_BINS, UNIT_BAND, growth_at, growth_bin

    e, length = edge_lengths(mesh)
    inb = (length >= UNIT_BAND[0]) & (length <= UNIT_BAND[1])
    g = growth_at(field, 0.5 * (mesh[0][e[:, 0]] + mesh[0][e[:, 1]]))
    rows = []
    bins = growth_bin(g)
    for k in range(len(GROWTH_BINS) - 1):
        sel = bins == k
        rows.append((float(sel.mean()), float(inb[sel].mean()) if sel.any() else float("nan")))
    return rows


def mesh_density(mesh, cells, unit_cells):
    """MMG's :class:`~engine.crossings.DensityMap`: triangles × √3/4 per unit metric area, each
    triangle counted in the cell of its centroid."""
    verts, tris = mesh[:2]
    return points_density(verts[tris].mean(axis=1), MMG_TRIANGLE_AREA, cells, unit_cells)


def run_case(path, options, tol, maps=None, name="case", seed=0):
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    t0 = time.perf_counter()
    ms = load_source(read_source(path), **options)
    field = ms.to_field()
    pm = trace(field, seed=seed)
    t_trace = time.perf_counter() - t0
    cells = density_cells(field)
    unit_cells = float(field.unit_cells())
    pmd = cell_density(pm, field, cells)
    t0 = time.perf_counter()
    mesh = mmg_mesh(ms)
    t_mmg = time.perf_counter() - t0
    mmd = mesh_density(mesh, cells, unit_cells)
    pm_again = cell_density(trace(field, seed=seed + 1), field, cells)
    mmg_again = mesh_density(mmg_mesh(ms, passes=2), cells, unit_cells)
    spacing = pseudomesh_stats(pm, field)["spacing"]
    mmg_band, mmg_band_wall = edge_bands(mesh, field)
    if maps:
        write_map(os.path.join(maps, f"density_{name}.png"), name, pmd, mmd)
    return {
        "lines": pm.n_lines,
        "mmg_vertices": len(mesh[0]),
        "cells": int(np.isfinite(pmd.density).sum()),
        "unit_cells": unit_cells,
        "pm": pmd.density_global,
        "mmg": mmd.density_global,
        "agree": density_agreement(pmd, mmd, tol),
        "unit_mmg": density_agreement(unit_density(pmd), mmd, tol),
        "pm_unit": density_agreement(pmd, None, tol),
        "mmg_unit": density_agreement(mmd, None, tol),
        "pm_pm": density_agreement(pm_again, pmd, tol),
        "mmg_mmg": density_agreement(mmg_again, mmd, tol),
        "pm_band": spacing["share_unit_band"],
        "pm_band_wall": spacing.get("near_wall", {}).get("share_unit_band", float("nan")),
        "mmg_band": mmg_band,
        "mmg_band_wall": mmg_band_wall,
        "pm_by_growth": [
            (r["samples"] / max(spacing["samples"], 1), r["share_unit_band"]) for r in spacing.get("by_growth", [])
        ],
        "mmg_by_growth": edge_bands_by_growth(mesh, field),
        "t_trace": t_trace,
        "t_mmg": t_mmg,
    }


def growth_line(pm_rows, mmg_rows):
    """One line: by the metric's size growth per unit, the share of the pseudo-mesh's samples
    and of MMG's edges in each bin and their unit bands."""
    from engine.quality import GROWTH_BINS

    names = [f"<={GROWTH_BINS[1]:g}"] + [f"{a:g}-{b:g}" for a, b in zip(GROWTH_BINS[1:-2], GROWTH_BINS[2:-1])]
    names.append(f">{GROWTH_BINS[-2]:g}")

    def pct(rows, k):
        return "/".join("-" if v is None or v != v else f"{100 * v:.1f}" for v in (r[k] for r in rows))

    return (
        f"by size growth per unit {' / '.join(names)}: pm samples {pct(pm_rows, 0)} %, band {pct(pm_rows, 1)} %; "
        f"MMG edges {pct(mmg_rows, 0)} %, band {pct(mmg_rows, 1)} %"
    )


def unit_density(dmap):
    """``dmap`` with density exactly 1.0 in every measured cell: a perfect unit pseudo-mesh."""
    return dmap._replace(density=np.where(np.isfinite(dmap.density), 1.0, np.nan))


def write_map(path, name, pmd, mmd):
    """Three panels on the map cells, log2 scale: the pseudo-mesh's density, MMG's, their
    ratio; each cell labelled with its metric area (unit cells)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    corner, size, area = pmd.cells
    fig, axes = plt.subplots(1, 3, figsize=(18, 6))
    panels = [(pmd.density, "pseudo-mesh", "RdBu_r"), (mmd.density, "MMG", "RdBu_r")]
    with np.errstate(invalid="ignore", divide="ignore"):
        panels.append((pmd.density / mmd.density, "pseudo-mesh / MMG", "PuOr_r"))
        for ax, (value, title, cmap) in zip(axes, panels):
            boxes = PatchCollection(
                [Rectangle(c, s[0], s[1]) for c, s in zip(corner, size)], cmap=cmap, edgecolor="k", linewidth=0.3
            )
            boxes.set_array(np.log2(value))
            boxes.set_clim(-1.5, 1.5)
            ax.add_collection(boxes)
            for c, s, a in zip(corner, size, area):
                ax.text(c[0] + s[0] / 2, c[1] + s[1] / 2, f"{a:.0f}", fontsize=5, ha="center", va="center")
            ax.autoscale()
            ax.set_aspect("equal")
            ax.set_title(f"{name}: log2 {title}" + (" density" if "/" not in title else ""))
            fig.colorbar(boxes, ax=ax, fraction=0.046, pad=0.03)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated subset of: " + ", ".join(CASES))
    ap.add_argument("--tol", type=float, default=0.3, help="relative agreement tolerance (default 0.3)")
    ap.add_argument("--smooth", type=int, default=0, help="smooth the metric first: N iterations of Eq. 14 (default ω)")
    ap.add_argument(
        "--hgrad", type=float, help="grade the metric first (MMG-style gradation, engine.operations.gradation)"
    )
    ap.add_argument("--maps", metavar="DIR", help="write density maps (PNG) per case into DIR")
    ap.add_argument(
        "--seed", type=int, default=0, help="the pseudo-mesh's seed (default 0; pm/pm traces it again with seed + 1)"
    )
    args = ap.parse_args(argv)
    names = [c for c in args.cases.split(",") if c]
    for c in names:
        if c not in CASES:
            ap.error(f"unknown case {c!r}")
    pct = f"±{100 * args.tol:.0f}%"
    print(
        f"{'case':8s} {'∫√detM':>8s} {'cells':>5s} {'lines':>6s} {'MMG vx':>7s} {'pm dens':>8s} {'MMG dens':>8s} "
        f"{'agree ' + pct:>10s} {'unit/MMG':>8s} {'pm/pm':>7s} {'MMG/MMG':>8s} {'pm~1 ' + pct:>10s} {'MMG~1 ' + pct:>10s} "
        f"{'pm band':>8s} {'MMG band':>8s} {'pm wall':>8s} {'MMG wall':>8s} {'trace s':>8s} {'MMG s':>6s}"
    )
    for name in names:
        path, options = CASES[name]
        if args.smooth:
            options = dict(options, smooth=args.smooth)  # ω: engine.sources' default, 0.1
        if args.hgrad:
            options = dict(options, hgrad=args.hgrad)
        r = run_case(path, options, args.tol, maps=args.maps, name=name, seed=args.seed)
        print(
            f"{name:8s} {r['unit_cells']:8.0f} {r['cells']:5d} {r['lines']:6d} {r['mmg_vertices']:7d} {r['pm']:8.3f} "
            f"{r['mmg']:8.3f} {100 * r['agree']:9.1f}% {100 * r['unit_mmg']:7.1f}% {100 * r['pm_pm']:6.1f}% {100 * r['mmg_mmg']:7.1f}% "
            f"{100 * r['pm_unit']:9.1f}% {100 * r['mmg_unit']:9.1f}% "
            f"{100 * r['pm_band']:7.1f}% {100 * r['mmg_band']:7.1f}% {100 * r['pm_band_wall']:7.1f}% "
            f"{100 * r['mmg_band_wall']:7.1f}% {r['t_trace']:8.1f} {r['t_mmg']:6.1f}",
            flush=True,
        )
        if r["pm_by_growth"]:
            print("         " + growth_line(r["pm_by_growth"], r["mmg_by_growth"]), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
