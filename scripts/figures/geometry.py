"""Clipping to an axis-aligned window (Euclidean coordinates of the data), pure numpy.

A window is (xmin, ymin, xmax, ymax). Polylines are (points (P, 2), offsets (L+1,)): line i is
points[offsets[i]:offsets[i+1]], the layout of engine.pseudomesh.PseudoMesh.
"""

import numpy as np


def inside(points, window):
    """Boolean mask of the points inside the closed window."""
    x0, y0, x1, y1 = window
    p = np.asarray(points, np.float64)
    return (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)


def clip_segments(a, b, window):
    """Liang–Barsky clipping of the segments a[k]→b[k] (each (n, 2)) to the window.

    Returns (a', b', kept): the clipped end points of the segments that meet the window and the
    indices of those segments in the input.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    x0, y0, x1, y1 = window
    d = b - a
    t0 = np.zeros(len(a))
    t1 = np.ones(len(a))
    ok = np.ones(len(a), bool)
    for p, q in ((-d[:, 0], a[:, 0] - x0), (d[:, 0], x1 - a[:, 0]), (-d[:, 1], a[:, 1] - y0), (d[:, 1], y1 - a[:, 1])):
        parallel = p == 0
        ok &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        enter = (p < 0) & ~parallel
        leave = (p > 0) & ~parallel
        t0 = np.where(enter, np.maximum(t0, r), t0)
        t1 = np.where(leave, np.minimum(t1, r), t1)
    ok &= t0 <= t1
    kept = np.flatnonzero(ok)
    return a[kept] + t0[kept, None] * d[kept], a[kept] + t1[kept, None] * d[kept], kept


def clip_polylines(points, offsets, window):
    """The parts of the polylines inside the window, ends cut exactly on its border.

    A line that leaves and re-enters the window becomes several lines. Segments with both ends
    outside are dropped even if they cross a corner of the window (the lines the figures clip are
    sampled far more finely than a window). Returns (points (Q, 2), offsets (M+1,), source line
    index (M,), source point index (Q,)); a point cut on the border names its inside neighbour,
    so per-point attributes can be carried over.
    """
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    offsets = np.asarray(offsets, np.int64)
    inn = inside(pts, window)
    out_pts, out_off, out_src, out_idx = [], [0], [], []
    for i in range(len(offsets) - 1):
        s, e = int(offsets[i]), int(offsets[i + 1])
        if e - s < 2:
            continue
        m = inn[s:e]
        if not m.any():
            continue
        # runs of consecutive inside points
        edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
        starts = np.flatnonzero(edges == 1)
        ends = np.flatnonzero(edges == -1)  # exclusive
        for r0, r1 in zip(starts, ends):
            run = [pts[s + r0 : s + r1]]
            idx = [np.arange(s + r0, s + r1)]
            if r0 > 0:  # entering: cut the segment before the run
                a, b, k = clip_segments(pts[s + r0 - 1][None], pts[s + r0][None], window)
                if len(k):
                    run.insert(0, a)
                    idx.insert(0, [s + r0])
            if r1 < e - s:  # leaving: cut the segment after the run
                a, b, k = clip_segments(pts[s + r1 - 1][None], pts[s + r1][None], window)
                if len(k):
                    run.append(b)
                    idx.append([s + r1 - 1])
            run = np.concatenate(run)
            if len(run) >= 2:
                out_pts.append(run)
                out_idx.append(np.concatenate(idx))
                out_off.append(out_off[-1] + len(run))
                out_src.append(i)
    if not out_pts:
        return np.zeros((0, 2)), np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    return (
        np.concatenate(out_pts),
        np.asarray(out_off, np.int64),
        np.asarray(out_src, np.int64),
        np.concatenate(out_idx).astype(np.int64),
    )


def mesh_edges(triangles):
    """Unique undirected edges (E, 2) of a triangle array (T, 3)."""
    t = np.asarray(triangles, np.int64)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def segments_as_polylines(a, b):
    """Two-point polylines (points, offsets) from segment end points a, b (n, 2)."""
    n = len(a)
    pts = np.empty((2 * n, 2))
    pts[0::2] = a
    pts[1::2] = b
    return pts, np.arange(0, 2 * n + 1, 2, dtype=np.int64)


def clip_pseudomesh(pm, window, pseudomesh_class):
    """A new pseudo-mesh (of ``pseudomesh_class``) with the parts of ``pm``'s lines inside the
    window; per-point and per-line arrays follow, degenerate points/curves are clipped too and
    isotropic-region polygons are kept only when wholly inside. ``pm`` is not modified."""
    pts, off, src, idx = clip_polylines(pm.points, pm.offsets, window)
    extras = {}
    ex = pm.extras
    if "degenerate_points" in ex and len(ex["degenerate_points"]):
        keep = inside(ex["degenerate_points"], window)
        extras["degenerate_points"] = np.asarray(ex["degenerate_points"])[keep]
        if "degenerate_kind" in ex:
            extras["degenerate_kind"] = np.asarray(ex["degenerate_kind"])[keep]
    if "degenerate_curves_points" in ex and len(ex["degenerate_curves_points"]):
        cp, co, _, _ = clip_polylines(ex["degenerate_curves_points"], ex["degenerate_curves_offsets"], window)
        extras["degenerate_curves_points"], extras["degenerate_curves_offsets"] = cp, co
    if "isotropic_regions_points" in ex and len(ex["isotropic_regions_points"]):
        rp, ro = np.asarray(ex["isotropic_regions_points"]), np.asarray(ex["isotropic_regions_offsets"])
        ins = inside(rp, window)
        keep = [i for i in range(len(ro) - 1) if ins[ro[i] : ro[i + 1]].all()]
        if keep:
            extras["isotropic_regions_points"] = np.concatenate([rp[ro[i] : ro[i + 1]] for i in keep])
            extras["isotropic_regions_offsets"] = np.concatenate([[0], np.cumsum([ro[i + 1] - ro[i] for i in keep])])
    return pseudomesh_class(
        pts,
        off,
        pm.family[src],
        window,
        stop_reason=pm.stop_reason[src],
        line_origin=pm.line_origin[src],
        anisotropy=pm.anisotropy[idx],
        sizes=pm.sizes[idx],
        arclength=pm.arclength[idx],
        params=pm.params,
        source=pm.source,
        extras=extras,
        messages=pm.messages,
    )
