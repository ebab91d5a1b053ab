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

    python scripts/diagnose_wall.py [--case su2] [--smooth 10] [--window x0,y0,x1,y1] [--out PNG]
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
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "figures", "diagnose_wall_su2.png"))
    args = ap.parse_args()
    from engine.stops import StopReason

    cases.set_engine(lambda name: importlib.import_module("engine." + name))
    ms = cases.source(args.case, args.smooth)
    field = ms.to_field()
    v = np.asarray(ms.vertices, np.float64)
    tri = np.asarray(ms.triangles, np.int64)
    edges = wall_edges(v, tri)
    ids, tangent = wall_tangents(v, edges)
    m_wall = field.metric(v[ids])
    h1, h2 = sizes(m_wall)
    pm = cases.real_pseudomesh(args.case, args.smooth)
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
    print(json.dumps(report, indent=1))
    draw(args, v, tri, edges, pm)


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
    ax.set_title(f"{args.case}, {args.smooth} smoothing iterations: CFD mesh (grey), pseudo-mesh", fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    fig.savefig(args.out)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
