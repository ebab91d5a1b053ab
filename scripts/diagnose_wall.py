"""Why a pseudo-mesh looks blank along an aerofoil's wall (issue 15, item 2: Fig. 10's halo).

For a real case of ``scripts/figures/cases.py`` (default: SU2 transonic, after 10 smoothing
iterations, as Fig. 10 draws it) prints, at the wall vertices (boundary edges within 5 chords
of the origin):

- the CFD mesh's own wall edge length (Euclidean, median) against the metric's sizes h1, h2
  there (Euclidean, medians): what a unit element at the wall should measure;
- the metric distance from each wall vertex to the nearest wall-parallel pseudo-mesh segment
  (within 30° of the wall tangent), in the metric at the vertex: median, p90, share within 1
  (a unit pseudo-mesh puts its first line about half a unit off the wall);
- the stop reasons of the line ends within ``--near`` (Euclidean) of the wall;

and writes a zoomed PNG of the window (the wall, the CFD mesh faint, the two families).

With ``--profile X``: along the wall normal at the upper-surface wall vertex nearest x = X,
each wall-parallel line the normal crosses (distance from the wall, the gap to the previous one
in Euclidean and metric units), the metric's size along the normal there, 1/√(nᵀMn), and the
CFD mesh's layer spacing there (its vertices near the normal): whether the pseudo-mesh's
spacing follows the metric, and whether the metric follows the mesh the flow was solved on.

    python scripts/diagnose_wall.py [--case su2] [--smooth 10] [--window x0,y0,x1,y1] [--out PNG]
        [--profile X] [--hmin H]
"""

import argparse
import importlib
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
os.environ.setdefault("NUMBA_CACHE_DIR", os.path.join(ROOT, ".numba_cache"))

import numpy as np  # noqa: E402

from scripts.figures import cases  # noqa: E402

PARALLEL_DEG = 30.0  # a segment within this angle of the wall tangent is wall-parallel
DEFAULT_WINDOW = (0.15, 0.045, 0.40, 0.135)  # upper surface ahead of the SU2 shock (x ≈ 0.62)


def wall_edges(vertices, triangles, radius=5.0):
    """(B, 2) boundary edges of the mesh with both ends within ``radius`` of the origin."""
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    b = uniq[count == 1]
    near = (np.hypot(*vertices[b[:, 0]].T) < radius) & (np.hypot(*vertices[b[:, 1]].T) < radius)
    return b[near]


def wall_tangents(vertices, edges):
    """Wall vertex ids and their unit tangents: the direction from one wall neighbour to the
    other (from the vertex to its only neighbour at an open end)."""
    nb = {}
    for a, b in edges:
        nb.setdefault(int(a), []).append(int(b))
        nb.setdefault(int(b), []).append(int(a))
    ids = np.array(sorted(nb), np.int64)
    t = np.array([vertices[nb[i][-1]] - (vertices[nb[i][0]] if len(nb[i]) > 1 else vertices[i]) for i in ids])
    return ids, t / np.maximum(np.hypot(*t.T), 1e-300)[:, None]


def nearest_parallel(points, m, tangent, seg_a, seg_b, max_deg=PARALLEL_DEG):
    """Metric distance (in M at each point) from each point to the nearest segment within
    ``max_deg`` of its tangent (inf when there is none)."""
    out = np.full(len(points), np.inf)
    d = seg_b - seg_a
    dn = d / np.maximum(np.hypot(*d.T), 1e-300)[:, None]
    cos_max = np.cos(np.radians(max_deg))
    for k, (p, (m11, m12, m22), t) in enumerate(zip(points, m, tangent)):
        par = np.abs(dn @ t) >= cos_max
        if not par.any():
            continue
        a, dd = seg_a[par], d[par]
        # closest point in the metric: minimise (a + s d − p)ᵀ M (a + s d − p) over s ∈ [0, 1]
        w = a - p
        mdd = m11 * dd[:, 0] ** 2 + 2 * m12 * dd[:, 0] * dd[:, 1] + m22 * dd[:, 1] ** 2
        mwd = m11 * w[:, 0] * dd[:, 0] + m12 * (w[:, 0] * dd[:, 1] + w[:, 1] * dd[:, 0]) + m22 * w[:, 1] * dd[:, 1]
        s = np.clip(-mwd / np.maximum(mdd, 1e-300), 0.0, 1.0)
        q = w + s[:, None] * dd
        dist2 = m11 * q[:, 0] ** 2 + 2 * m12 * q[:, 0] * q[:, 1] + m22 * q[:, 1] ** 2
        out[k] = float(np.sqrt(dist2.min()))
    return out


def sizes(m):
    """Euclidean target sizes (h1, h2) of tensor rows (m11, m12, m22)."""
    t = 0.5 * (m[:, 0] + m[:, 2])
    r = np.hypot(0.5 * (m[:, 0] - m[:, 2]), m[:, 1])
    return 1.0 / np.sqrt(t + r), 1.0 / np.sqrt(np.maximum(t - r, 1e-300))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--case", default="su2", choices=sorted(cases.REAL_CASES))
    ap.add_argument("--smooth", type=int, default=10)
    ap.add_argument("--window", default=",".join(str(v) for v in DEFAULT_WINDOW))
    ap.add_argument("--near", type=float, default=0.05, help="Euclidean distance of a line end 'at the wall'")
    ap.add_argument("--hmin", type=float, default=None, help="the source's h_min instead of its default")
    ap.add_argument("--profile", type=float, default=None, help="x of a wall-normal profile (upper surface)")
    ap.add_argument("--out", default=None, help="PNG (default docs/figures/diagnose_wall_<case>.png)")
    args = ap.parse_args()
    if args.out is None:
        args.out = os.path.join(ROOT, "docs", "figures", f"diagnose_wall_{args.case}.png")
    from engine.stops import StopReason

    cases.set_engine(lambda name: importlib.import_module("engine." + name))
    if args.hmin is None:
        ms = cases.source(args.case, args.smooth)
        field = ms.to_field()
        pm = cases.real_pseudomesh(args.case, args.smooth)
    else:  # the case's source options with another h_min
        from engine.placement import trace
        from engine.sources import load_source

        opts = dict(cases.REAL_CASES[args.case][1], hmin=args.hmin)
        if args.smooth:
            opts.update(smooth=args.smooth, relax=cases.RELAX)
        ms = load_source(cases.data_path(args.case), **opts)
        field = ms.to_field()
        pm = trace(field, seed=cases.SEED)
    v = np.asarray(ms.vertices, np.float64)
    tri = np.asarray(ms.triangles, np.int64)
    edges = wall_edges(v, tri)
    ids, tangent = wall_tangents(v, edges)
    m_wall = field.metric(v[ids])
    h1, h2 = sizes(m_wall)
    seg_a, seg_b, fam = [], [], []
    for i in range(pm.n_lines):
        p = pm.points[pm.offsets[i] : pm.offsets[i + 1]]
        seg_a.append(p[:-1])
        seg_b.append(p[1:])
        fam.append(np.full(len(p) - 1, pm.family[i]))
    seg_a, seg_b = np.concatenate(seg_a), np.concatenate(seg_b)
    dist = nearest_parallel(v[ids], m_wall, tangent, seg_a, seg_b)
    # line ends near the wall, by stop reason
    wall_pts = v[ids]
    ends = np.concatenate([pm.points[pm.offsets[:-1]], pm.points[pm.offsets[1:] - 1]])
    reasons = np.concatenate([pm.stop_reason[:, 0], pm.stop_reason[:, 1]])
    dmin = np.array([np.hypot(*(wall_pts - e).T).min() for e in ends])
    at_wall = dmin < args.near
    edge_len = np.hypot(*(v[edges[:, 1]] - v[edges[:, 0]]).T)
    finite = np.isfinite(dist)
    report = {
        "case": args.case,
        "smooth": args.smooth,
        "wall_vertices": int(len(ids)),
        "cfd_wall_edge_median": round(float(np.median(edge_len)), 4),
        "metric_h1_median": round(float(np.median(h1)), 4),
        "metric_h2_median": round(float(np.median(h2)), 4),
        "nearest_wall_parallel_line_metric": {
            "median": round(float(np.median(dist[finite])), 3),
            "p90": round(float(np.percentile(dist[finite], 90)), 3),
            "share_within_1": round(float(np.mean(dist <= 1.0)), 4),
        },
        "line_ends_at_wall": {
            StopReason(int(r)).name.lower(): int((reasons[at_wall] == r).sum()) for r in np.unique(reasons[at_wall])
        },
    }
    if args.profile is not None:
        report["profile"] = normal_profile(field, v, ids, tangent, pm, seg_a, seg_b, args.profile)
    print(json.dumps(report, indent=1))
    draw(args, v, tri, edges, pm)


def normal_profile(field, v, ids, tangent, pm, seg_a, seg_b, x, length=0.1):
    """Rows (distance, gap, metric gap, metric normal size, mesh layer spacing) at the crossings
    of the wall normal at x (upper surface) with wall-parallel lines: see the module docstring."""
    upper = np.flatnonzero(v[ids, 1] > 0)
    k = upper[np.argmin(np.abs(v[ids[upper], 0] - x))]
    p, t = v[ids[k]], tangent[k]
    n = np.array([-t[1], t[0]])
    if not np.isfinite(field.metric((p + 1e-3 * n)[None])).all():
        n = -n  # into the fluid
    d = seg_b - seg_a
    dn = d / np.maximum(np.hypot(*d.T), 1e-300)[:, None]
    par = np.abs(dn @ t) >= np.cos(np.radians(PARALLEL_DEG))
    # crossings of the segment [p, p + length n] with each wall-parallel segment
    a, dd = seg_a[par], d[par]
    den = n[0] * dd[:, 1] - n[1] * dd[:, 0]
    w = a - p
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (w[:, 0] * dd[:, 1] - w[:, 1] * dd[:, 0]) / den
        u = (w[:, 0] * n[1] - w[:, 1] * n[0]) / den
    hit = np.isfinite(s) & (s >= 0) & (s <= length) & (u >= 0) & (u <= 1)
    dist = np.sort(s[hit])
    # the CFD mesh's vertices near the normal, by distance from the wall
    q = v - p
    along, across = q @ n, np.abs(q @ t)
    near = (along > -1e-12) & (along <= length) & (across < 2e-3 + 0.05 * along)
    layers = np.unique(np.round(along[near], 7))
    rows = []
    prev = 0.0
    for s_ in dist:
        mid = p + 0.5 * (prev + s_) * n
        m = field.metric(mid[None])[0]
        mn = float(np.sqrt(m[0] * n[0] ** 2 + 2 * m[1] * n[0] * n[1] + m[2] * n[1] ** 2))
        at = p + s_ * n
        mm = field.metric(at[None])[0]
        h_n = 1.0 / float(np.sqrt(mm[0] * n[0] ** 2 + 2 * mm[1] * n[0] * n[1] + mm[2] * n[1] ** 2))
        j = np.searchsorted(layers, s_)
        spacing = float(layers[j] - layers[j - 1]) if 0 < j < len(layers) else float("nan")
        rows.append(
            {
                "distance": round(float(s_), 5),
                "gap": round(float(s_ - prev), 5),
                "metric_gap": round((s_ - prev) * mn, 3),
                "metric_normal_size": round(h_n, 5),
                "mesh_layer_spacing": round(spacing, 6),
            }
        )
        prev = s_
    return {
        "wall_point": [round(float(c), 4) for c in p],
        "first_mesh_layers": [round(float(c), 6) for c in layers[:6]],
        "crossings": rows,
    }


def draw(args, v, tri, edges, pm):
    """Zoomed PNG: CFD mesh (grey), wall (black), major (red) and minor (blue) lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    x0, y0, x1, y1 = (float(s) for s in args.window.split(","))
    fig, ax = plt.subplots(figsize=(8, 8 * (y1 - y0) / (x1 - x0) + 0.6), dpi=150)
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    ax.add_collection(LineCollection(v[e], colors="0.85", linewidths=0.3))
    for i in range(pm.n_lines):
        p = pm.points[pm.offsets[i] : pm.offsets[i + 1]]
        ax.plot(p[:, 0], p[:, 1], color="tab:red" if pm.family[i] == 0 else "tab:blue", lw=0.7)
    ax.add_collection(LineCollection(v[edges], colors="k", linewidths=1.2))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    hmin = "" if args.hmin is None else f", h_min {args.hmin:g}"
    ax.set_title(f"{args.case}, {args.smooth} smoothing iterations{hmin}: CFD mesh (grey), pseudo-mesh", fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
