"""Crossings between the lines of a pseudo-mesh (issue 15 §3).

A pseudo-mesh line must never cross itself or another line of its own family: same-family
lines are a unit metric distance apart, so a crossing is a defect (a small loop, a line that ran
through its neighbour). :func:`family_crossings` finds every such crossing.

Definition. Two segments (consecutive points of a line, Euclidean coordinates) of the same family
*cross* when they share a point and are not neighbours on their line (consecutive segments share
a vertex by construction; so do the first and last segments of a closed loop). A point shared
exactly at a segment's end is counted once (parameters in [0, 1) on both segments). A *touch* is
not a crossing: when the shared point is within ``tol`` (parameter units, relative to the
segment) of the first or last point of either line — a line that was cut where it met another
one, or a loop closed on itself. Collinear overlapping segments count as one crossing (at the
middle of the overlap).

Python: :func:`family_crossings` (points and the segments involved), used by
:func:`engine.quality.pseudomesh_stats` (``stats["crossings"]``).
"""

import math
from collections import namedtuple

import numpy as np

from ._jit import borrowed, grown, njit, njit_borrowing, njit_inner
from .quality import SegmentIndex, _query_slot, _union_bbox
from .spatial import SpatialIndex, leaf_order, leaves_meeting, node_extents

TOUCH_TOL = 1e-6  # parameter units along a segment: closer to a line's end = a touch

#: The segments of a pseudo-mesh, per segment (S,): ``start`` index of its first point in
#: ``points`` (the segment is points[start], points[start + 1]), ``line``, ``family`` (0 major,
#: 1 minor), ``rank`` (position within its line, 0 = first); per line (L,): ``n_seg`` (number of
#: segments) and ``closed`` (the line is a loop: its last point is its first).
LineSegments = namedtuple("LineSegments", "points start line family rank n_seg closed")

#: What :func:`family_crossings` returns: ``xy`` (n, 2) Euclidean crossing points, ``seg_a``
#: and ``seg_b`` (n,) the two segments (seg_a < seg_b), ``same_line`` (n,) bool: a line crossing
#: itself.
FamilyCrossings = namedtuple("FamilyCrossings", "xy seg_a seg_b same_line")


def line_segments(pm, closed_tol=1e-12):
    """:class:`LineSegments` of a :class:`~engine.pseudomesh.PseudoMesh`. A line is *closed* when
    its last point is within ``closed_tol`` × (bounding-box size) of its first (Euclidean)."""
    L = pm.n_lines
    counts = np.diff(pm.offsets)
    n_seg = np.maximum(counts - 1, 0).astype(np.int64)
    line = np.repeat(np.arange(L, dtype=np.int64), n_seg)
    first = np.concatenate([[0], np.cumsum(n_seg)[:-1]]).astype(np.int64) if L else np.zeros(0, np.int64)
    rank = (np.arange(len(line)) - first[line]).astype(np.int64)
    start = (pm.offsets[:-1][line] + rank).astype(np.int64)
    family = pm.family[line].astype(np.int64)
    closed = np.zeros(L, np.bool_)
    if L:
        scale = float(np.max(np.abs(pm.points))) if pm.n_points else 1.0
        a = pm.points[pm.offsets[:-1][n_seg > 0]]
        b = pm.points[pm.offsets[1:][n_seg > 0] - 1]
        closed[n_seg > 0] = np.hypot(*(a - b).T) <= closed_tol * max(scale, 1e-300)
        closed &= n_seg >= 3
    return LineSegments(np.ascontiguousarray(pm.points, np.float64), start, line, family, rank, n_seg, closed)


@njit_borrowing
def _neighbours(segs, j, m):
    """True when segments j and m are consecutive on the same line (or the two ends of a loop)."""
    if segs.line[j] != segs.line[m]:
        return False
    rj, rm = segs.rank[j], segs.rank[m]
    if abs(rj - rm) <= 1:
        return True
    i = segs.line[j]
    last = segs.n_seg[i] - 1
    return segs.closed[i] and ((rj == 0 and rm == last) or (rm == 0 and rj == last))


@njit_borrowing
def _at_line_end(segs, j, s, tol):
    """True when parameter s on segment j is within tol of its line's first or last point
    (a loop has no ends)."""
    i = segs.line[j]
    if segs.closed[i]:
        return False
    return (segs.rank[j] == 0 and s <= tol) or (segs.rank[j] == segs.n_seg[i] - 1 and s >= 1.0 - tol)


@njit_inner
def _segment_crossing(ax, ay, dx, dy, bx, by, ex, ey):
    """Where segment a + s·d meets b + u·e: (kind, s, u). kind 0 none, 1 a single point (s, u in
    [0, 1)), 2 collinear overlap of positive length (s, u: the middle of the overlap)."""
    den = dx * ey - dy * ex
    wx, wy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    ee = ex * ex + ey * ey
    if dd == 0.0 or ee == 0.0:
        return 0, 0.0, 0.0
    if abs(den) <= 1e-12 * np.sqrt(dd * ee):
        # parallel: collinear when b lies on a's line
        if abs(wx * dy - wy * dx) > 1e-12 * dd:
            return 0, 0.0, 0.0
        t0 = (wx * dx + wy * dy) / dd  # b's ends in a's parameter
        t1 = ((wx + ex) * dx + (wy + ey) * dy) / dd
        lo = max(0.0, min(t0, t1))
        hi = min(1.0, max(t0, t1))
        if hi - lo <= 1e-9:
            return 0, 0.0, 0.0
        s = 0.5 * (lo + hi)
        u = ((ax + s * dx - bx) * ex + (ay + s * dy - by) * ey) / ee
        return 2, s, u
    s = (wx * ey - wy * ex) / den
    u = (wx * dy - wy * dx) / den
    if 0.0 <= s < 1.0 and 0.0 <= u < 1.0:
        return 1, s, u
    return 0, s, u


#: One family's segments in a quadtree of their midpoints (:mod:`engine.spatial`): ``tree``,
#: ``ext`` (per node, the union of its segments' bounding boxes, :func:`engine.spatial.node_extents`),
#: and the segments leaf by leaf (:func:`engine.spatial.leaf_order`): node k's are rows
#: ``start[k]:start[k + 1]`` of ``seg`` (segment number) and ``seg_box`` (its bounding box).
#: Zero-length segments are left out.
FamilySegments = namedtuple("FamilySegments", "tree ext start seg seg_box")


def _segment_boxes(segs):
    """Bounding box (x0, y0, x1, y1) of every segment, Euclidean; (inf, inf, −inf, −inf) for a
    zero-length one (it crosses nothing)."""
    a = segs.points[segs.start]
    b = segs.points[segs.start + 1]
    box = np.empty((len(segs.start), 4))
    np.minimum(a, b, out=box[:, :2])
    np.maximum(a, b, out=box[:, 2:])
    box[(a[:, 0] == b[:, 0]) & (a[:, 1] == b[:, 1])] = (np.inf, np.inf, -np.inf, -np.inf)
    return box


def _points_bbox(points):
    """(xmin, ymin, xmax, ymax) of (P, 2) points, (0, 0, 1, 1) when there are none (column by
    column: numpy reduces a contiguous column 20 × faster than axis 0 of the pairs)."""
    if not len(points):
        return (0.0, 0.0, 1.0, 1.0)
    x, y = points[:, 0], points[:, 1]
    return (x.min(), y.min(), x.max(), y.max())


def _family_segments(segs, box, family, bbox):
    """:class:`FamilySegments` of one family (0 major, 1 minor); ``bbox``: the points' own
    (:func:`_points_bbox`), the root of the tree."""
    sel = np.flatnonzero((segs.family == family) & (box[:, 0] <= box[:, 2]))
    fbox = box[sel]
    mid = 0.5 * (fbox[:, :2] + fbox[:, 2:])
    # as many free nodes as items: SpatialIndex.insert reserves that many, and grows otherwise
    index = SpatialIndex(bbox, item_capacity=len(sel) + 1, node_capacity=len(sel) + 1)
    index.insert(mid)  # item ids 0, 1, ... in the order of ``sel``
    start, order = leaf_order(index.tree)
    return FamilySegments(index.tree, node_extents(index.tree, fbox), start, sel[order], fbox[order])


@njit_borrowing
def _pair_crossing(segs, a, b, tol):
    """Whether segments a < b of one family cross (see the module docstring): (found, x, y),
    the point computed on a."""
    points = segs.points
    if _neighbours(segs, a, b):
        return False, 0.0, 0.0
    ka, kb = segs.start[a], segs.start[b]
    ax, ay = points[ka, 0], points[ka, 1]
    dx, dy = points[ka + 1, 0] - ax, points[ka + 1, 1] - ay
    bx, by = points[kb, 0], points[kb, 1]
    ex, ey = points[kb + 1, 0] - bx, points[kb + 1, 1] - by
    kind, s, u = _segment_crossing(ax, ay, dx, dy, bx, by, ex, ey)
    if kind == 0 or _at_line_end(segs, a, s, tol) or _at_line_end(segs, b, u, tol):
        return False, 0.0, 0.0
    return True, ax + s * dx, ay + s * dy


@njit
def _family_crossings_kernel(fs, segs, tol, xy, pair):
    """Every crossing of two segments of one family (:class:`FamilySegments` ``fs``; ``tol``
    in parameter units). Leaf by leaf: the leaves whose extent meets the leaf's are found once,
    then each of the leaf's segments is tested against their segments whose boxes meet its own
    (a pair once, from its lower-numbered segment).
    Writes the first ``len(pair)`` crossings to ``xy`` (n, 2) and ``pair`` (n, 2: seg_a <
    seg_b), unsorted, and returns how many there are (the caller asks again with larger
    buffers when they fell short: no buffer grows inside the loops, where numba would count
    its references at every turn).

    Its arguments are borrowed (engine._jit.borrowed): the per-leaf and per-pair calls pass
    the tree and the segments, namedtuples of arrays, whose references would otherwise be
    counted at every call."""
    fs, segs = borrowed(fs), borrowed(segs)
    tree, ext, start, seg, box = fs.tree, fs.ext, fs.start, fs.seg, fs.seg_box
    node_child, seg_line = tree.node_child, segs.line
    cap = pair.shape[0]
    n_out = 0
    leaves = np.empty(tree.counts[0], np.int64)  # holds every leaf: never short
    for leaf in range(tree.counts[0]):
        if node_child[leaf] >= 0 or start[leaf] == start[leaf + 1]:
            continue
        nl = leaves_meeting(tree, ext, ext[leaf, 0], ext[leaf, 1], ext[leaf, 2], ext[leaf, 3], leaves)
        for a in range(start[leaf], start[leaf + 1]):
            j = seg[a]
            x0, y0, x1, y1 = box[a, 0], box[a, 1], box[a, 2], box[a, 3]
            for k in range(nl):
                node = leaves[k]
                if ext[node, 0] > x1 or ext[node, 1] > y1 or ext[node, 2] < x0 or ext[node, 3] < y0:
                    continue
                for b in range(start[node], start[node + 1]):
                    m = seg[b]
                    if m <= j or box[b, 0] > x1 or box[b, 1] > y1 or box[b, 2] < x0 or box[b, 3] < y0:
                        continue
                    if m == j + 1 and seg_line[m] == seg_line[j]:
                        continue  # the next segment of j's line (most pairs): neighbours
                    found, cx, cy = _pair_crossing(segs, j, m, tol)
                    if not found:
                        continue
                    if n_out < cap:
                        xy[n_out, 0], xy[n_out, 1] = cx, cy
                        pair[n_out, 0], pair[n_out, 1] = j, m
                    n_out += 1
    return n_out


def _family_crossing_pairs(fs, segs, tol):
    """:func:`_family_crossings_kernel`'s crossings of one family: (xy (n, 2), seg_a, seg_b)."""
    cap = 64
    while True:
        xy, pair = np.empty((cap, 2)), np.empty((cap, 2), np.int64)
        n = _family_crossings_kernel(fs, segs, tol, xy, pair)
        if n <= cap:
            return xy[:n].copy(), pair[:n, 0].copy(), pair[:n, 1].copy()
        cap = n


def family_crossings(pm, segs=None, tol=TOUCH_TOL):
    """Crossings of a line with itself or with another line of its family: a
    :class:`FamilyCrossings` (Euclidean points; segment numbers as in :func:`line_segments`),
    sorted by (seg_a, seg_b). ``segs`` is built when not given."""
    if segs is None:
        segs = line_segments(pm)
    if len(segs.start) == 0:
        z = np.zeros(0, np.int64)
        return FamilyCrossings(np.zeros((0, 2)), z, z, np.zeros(0, np.bool_))
    box = _segment_boxes(segs)
    bbox = _points_bbox(segs.points)
    found = [_family_crossing_pairs(_family_segments(segs, box, f, bbox), segs, float(tol)) for f in (0, 1)]
    xy = np.concatenate([f[0] for f in found])
    a = np.concatenate([f[1] for f in found])
    b = np.concatenate([f[2] for f in found])
    order = np.lexsort((b, a))
    return FamilyCrossings(xy[order], a[order], b[order], segs.line[a[order]] == segs.line[b[order]])


def family_crossings_summary(pm, fc, segs):
    """The ``stats["crossings"]`` dictionary: counts in total, per family, self (a line crossing
    itself) vs other (two lines of one family), and the number of lines involved."""
    fam = segs.family[fc.seg_a] if len(fc.seg_a) else np.zeros(0, np.int64)
    lines = np.unique(np.concatenate([segs.line[fc.seg_a], segs.line[fc.seg_b]])) if len(fc.seg_a) else []
    out = {
        "same_family": int(len(fc.seg_a)),
        "self": int(fc.same_line.sum()),
        "other_line": int((~fc.same_line).sum()),
        "lines_involved": int(len(lines)),
        "per_family": {},
    }
    for f, name in enumerate(("major", "minor")):
        sel = fam == f
        out["per_family"][name] = {
            "self": int((fc.same_line & sel).sum()),
            "other_line": int((~fc.same_line & sel).sum()),
        }
    return out


# ==============================================================================================
# cell density (issue 15 §1): crossings of a major and a minor line per unit metric area
# (moved here from engine/report.py, which imports them)
# ==============================================================================================
BIN_CELLS = 16  # about how many unit cells (metric area) a density / coverage map cell holds
MIN_BIN_AREA = 2.0  # map cells with less metric area are not measured

#: Coarse map cells (leaves of a quadtree over the domain): ``corner`` (n, 2) and ``size``
#: (n, 2) Euclidean, ``area`` (n,) metric area ∫√det M of each (unit cells).
DensityCells = namedtuple("DensityCells", "corner size area")

#: A density map on :class:`DensityCells`: ``count`` (n,) items per cell (crossings, or
#: vertices × the metric area per vertex), ``density`` (n,) count / area (NaN where the cell
#: has less than ``MIN_BIN_AREA`` unit cells), ``density_global`` (total count / total metric
#: area of the field), ``cells``.
DensityMap = namedtuple("DensityMap", "cells count density density_global")


@njit
def _crossings_kernel(ix, points, seg_start, seg_family):
    """Points where a major segment crosses a minor one: (n, 2). Parameters in [0, 1) on both
    segments, so a crossing at a shared vertex of consecutive segments counts once. The index
    and the points are borrowed (engine._jit.borrowed: no reference counts per query)."""
    ix, points, seg_start, seg_family = borrowed(ix), borrowed(points), borrowed(seg_start), borrowed(seg_family)
    tree, seg_of_item, slot_radius, slot_family, shift, bbox = ix
    buf = np.empty(256, np.int64)
    out = np.empty((1024, 2))
    n_out = 0
    for j in range(seg_start.shape[0]):
        if seg_family[j] != 0:
            continue
        k = seg_start[j]
        ax, ay = points[k, 0], points[k, 1]
        dx, dy = points[k + 1, 0] - ax, points[k + 1, 1] - ay
        x0, x1 = min(ax, ax + dx), max(ax, ax + dx)
        y0, y1 = min(ay, ay + dy), max(ay, ay + dy)
        for t in range(slot_radius.shape[0]):
            if slot_family[t] != 1:
                continue
            r = slot_radius[t]
            n, buf = _query_slot(tree, bbox, shift, t, x0 - r, y0 - r, x1 + r, y1 + r, buf)
            for q in range(n):
                m = seg_start[seg_of_item[buf[q]]]
                bx, by = points[m, 0], points[m, 1]
                ex, ey = points[m + 1, 0] - bx, points[m + 1, 1] - by
                den = dx * ey - dy * ex
                if den == 0.0:
                    continue
                wx, wy = bx - ax, by - ay
                s = (wx * ey - wy * ex) / den
                u = (wx * dy - wy * dx) / den
                if 0.0 <= s < 1.0 and 0.0 <= u < 1.0:
                    if n_out == out.shape[0]:
                        out = grown(out, n_out, 2 * n_out)
                    out[n_out, 0] = ax + s * dx
                    out[n_out, 1] = ay + s * dy
                    n_out += 1
    return out[:n_out].copy()


def crossings(pm, segs=None, index=None):
    """Points (n, 2), Euclidean, where a major line crosses a minor line of ``pm`` (the
    pseudo-mesh's cells' corners). ``segs`` (:func:`line_segments`) and ``index`` (a
    :class:`~engine.quality.SegmentIndex` over the same segments) are built when not given."""
    if segs is None:
        segs = line_segments(pm)
    if len(segs.start) == 0:
        return np.zeros((0, 2))
    if index is None:
        index = SegmentIndex(segs.points, segs.start, segs.family, _union_bbox(pm.bbox, pm.bbox, segs.points))
    return _crossings_kernel(index.arrays(), segs.points, segs.start, segs.family)


SUB_SAMPLES = 8  # midpoint rule of a map cell's metric area on analytic and grid fields: 8 × 8
TRIANGLE_SPLITS = 4  # a P1 triangle's metric area is spread on 4 × 4 = 16 sub-triangles


def metric_area_samples(field, splits=TRIANGLE_SPLITS):
    """Weighted points that carry a P1 field's metric area (``None`` for other fields): each
    triangle cut into ``splits``² similar sub-triangles, the sub-triangle's centroid weighted by
    its Euclidean area × the mean √det M of the triangle's corners (as
    :meth:`~engine.fields.P1Field.unit_cells`; the weights add up to ``unit_cells()``). Summed
    per map cell they give its metric area to within the width of a sub-triangle along its
    border, including features (a shock, a boundary layer) far thinner than the cell, which a
    midpoint rule on the cell misses or overweights (returns (xy (n, 2), w (n,)))."""
    from .fields import P1Field, _triangle_cells, sqrt_det

    if not isinstance(field, P1Field):
        return None
    v, t = field.vertices, field.triangles
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    per = np.empty(len(t))
    _triangle_cells(v, t, sqrt_det(field.tensors), per)  # as unit_cells()
    per *= float(field.data.fparams[0])
    n = int(splits)
    # barycentric centroids of the n² sub-triangles: "up" (i, j) and "down" (i, j) ones
    bary = []
    for i in range(n):
        for j in range(n - i):
            bary.append(((i + 1 / 3) / n, (j + 1 / 3) / n))
            if i + j < n - 1:
                bary.append(((i + 2 / 3) / n, (j + 2 / 3) / n))
    u = np.array(bary)  # (n², 2) weights of b and c
    xy = a[:, None, :] + u[None, :, 0:1] * (b - a)[:, None, :] + u[None, :, 1:2] * (c - a)[:, None, :]
    w = np.repeat(per / len(u), len(u))
    return xy.reshape(-1, 2), w


def _metric_area(field, corner, size, sub=SUB_SAMPLES):
    """∫√det M over each box (corner (n, 2), size (n, 2)) by a midpoint rule on ``sub`` × ``sub``
    points of each box (0 outside the domain); :func:`density_cells` sums
    :func:`metric_area_samples` instead on P1 fields."""
    u = (np.arange(sub) + 0.5) / sub
    U, V = np.meshgrid(u, u)
    uv = np.stack([U.ravel(), V.ravel()], axis=1)
    xy = corner[:, None, :] + uv[None, :, :] * size[:, None, :]
    t = field.metric(xy.reshape(-1, 2))
    with np.errstate(invalid="ignore"):
        d = np.sqrt(np.maximum(t[:, 0] * t[:, 2] - t[:, 1] ** 2, 0.0))
    d = np.nan_to_num(d, nan=0.0).reshape(len(corner), -1)
    return d.mean(axis=1) * size.prod(axis=1)


def density_cells(field, target=BIN_CELLS, max_level=10):
    """Map cells for the density and coverage maps: a quadtree over the domain's bounding box,
    whose roots are the squares of the box's shorter side tiling it along the longer one (one
    square for a square box), each split in four while its metric area exceeds 4 × ``target``:
    so the leaves hold about ``target`` unit cells where the metric is fine and are larger
    where it is coarse, never a cell of a few unit cells only because a fixed grid put it
    there. The metric area comes from sub-triangles on P1 fields (:func:`metric_area_samples`),
    from a midpoint rule elsewhere. Returns a :class:`DensityCells`
    (corner (n, 2), size (n, 2), metric area (n,))."""
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    w, h = max(x1 - x0, 1e-300), max(y1 - y0, 1e-300)
    nx, ny = (max(1, int(round(w / h))), 1) if w >= h else (1, max(1, int(round(h / w))))
    sx, sy = w / nx, h / ny  # nearly square cells that tile the box exactly
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    corner = np.stack([x0 + i.ravel() * sx, y0 + j.ravel() * sy], axis=1).astype(np.float64)
    size = np.tile([sx, sy], (len(corner), 1)).astype(np.float64)
    samples = metric_area_samples(field)
    leaves = []
    for level in range(max_level + 1):
        if samples is None:
            area = _metric_area(field, corner, size)
        else:
            owner = _owner_cells(samples[0], corner, size)
            area = np.bincount(owner[owner >= 0], weights=samples[1][owner >= 0], minlength=len(corner))
        split = (area > 4.0 * target) & (level < max_level)
        leaves.append((corner[~split], size[~split], area[~split]))
        if not split.any():
            break
        if samples is not None:  # the next level's cells tile the split ones: only their samples
            keep = owner >= 0
            keep[keep] = split[owner[keep]]
            samples = (samples[0][keep], samples[1][keep])
        c, s2 = corner[split], size[split] / 2.0
        corner = np.concatenate([c, c + s2 * [1, 0], c + s2 * [0, 1], c + s2])
        size = np.concatenate([s2] * 4)
    return DensityCells(*(np.concatenate([lf[k] for lf in leaves]) for k in range(3)))


def _in_cells(xy, corner, size, weights=None):
    """Sum of ``weights`` (default 1) of the points in each cell (cells do not overlap)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return np.zeros(len(corner))
    w = np.ones(len(xy)) if weights is None else np.asarray(weights, dtype=np.float64)
    o = _owner_cells(xy, corner, size)
    ok = o >= 0
    return np.bincount(o[ok], weights=w[ok], minlength=len(corner))


def _owner_cells(xy, corner, size):
    """The cell (index into ``corner``) holding each point of ``xy`` (n, 2), −1 for none; the
    cells are leaves of one quadtree (they do not overlap)."""
    if len(xy) == 0 or len(corner) == 0:
        return np.full(len(xy), -1, np.int64)
    # leaves of one quadtree: locate by the finest level's integer grid
    fx, fy = size[:, 0].min(), size[:, 1].min()
    x0, y0 = corner[:, 0].min(), corner[:, 1].min()
    span = np.round(size[:, 0] / fx).astype(np.int64)
    ci = np.round((corner[:, 0] - x0) / fx).astype(np.int64)
    cj = np.round((corner[:, 1] - y0) / fy).astype(np.int64)
    nx = int((ci + span).max())
    ny = int((cj + span).max())
    owner = np.full((ny, nx), -1, np.int64)
    for k in np.unique(span):  # the cells of one size at once (k × k fine squares each)
        sel = np.flatnonzero(span == k)
        d = np.arange(k)
        owner[cj[sel][:, None, None] + d[None, :, None], ci[sel][:, None, None] + d[None, None, :]] = sel[:, None, None]
    fi, fj = (xy[:, 0] - x0) / fx, (xy[:, 1] - y0) / fy
    # beyond the cells' extent (a level's cells need not tile the box): no cell; on its far
    # edge (the bounding box's maximum, to rounding): the last row or column
    inside = (fi >= -1e-9) & (fi <= nx + 1e-9) & (fj >= -1e-9) & (fj <= ny + 1e-9)
    pi = np.clip(np.floor(np.where(inside, fi, 0.0)).astype(np.int64), 0, nx - 1)
    pj = np.clip(np.floor(np.where(inside, fj, 0.0)).astype(np.int64), 0, ny - 1)
    return np.where(inside, owner[pj, pi], -1)


def points_density(xy, weight, cells, total_area):
    """:class:`DensityMap` of points ``xy`` (n, 2), each standing for ``weight`` unit cells of
    metric area (1 for pseudo-mesh crossings; √3/2 for the vertices of a triangle mesh), on
    ``cells``; ``total_area`` = ∫√det M over the domain (the global density's denominator)."""
    count = _in_cells(xy, cells.corner, cells.size) * float(weight)
    with np.errstate(invalid="ignore", divide="ignore"):
        dens = np.where(cells.area >= MIN_BIN_AREA, count / np.maximum(cells.area, 1e-300), np.nan)
    total = float(len(xy)) * float(weight)
    return DensityMap(cells, count, dens, total / total_area if total_area > 0 else float("nan"))


def cell_density(pm, field, cells=None, cross=None):
    """The pseudo-mesh's :class:`DensityMap`: crossings of a major and a minor line per unit
    metric area, on ``cells`` (default :func:`density_cells`); 1.0 for a perfect unit
    pseudo-mesh. ``cross``: the crossing points if already computed."""
    if cells is None:
        cells = density_cells(field)
    if cross is None:
        cross = crossings(pm)
    return points_density(cross, 1.0, cells, float(field.unit_cells()))


def density_agreement(a, b=None, tol=0.3):
    """Share of the measured metric area (cells with a finite density in ``a``) where ``a``'s
    density is within ±``tol`` of ``b``'s (|d_a − d_b| ≤ tol·d_b), or of 1.0 when ``b`` is None."""
    ref = np.ones_like(a.density) if b is None else b.density
    ok = np.isfinite(a.density) & np.isfinite(ref)
    area = a.cells.area
    total = float(area[ok].sum())
    if total <= 0:
        return float("nan")
    good = ok & (np.abs(a.density - ref) <= tol * ref)
    return float(area[good].sum()) / total


def density_summary(dm, tol=0.3):
    """The ``stats["cell_density"]`` dictionary of a :class:`DensityMap`."""
    ok = np.isfinite(dm.density)
    w = dm.cells.area[ok]
    d = dm.density[ok]
    out = {
        "global": _jsonable(dm.density_global),
        "crossings": int(round(float(dm.count.sum()))),
        "unit": "crossings per unit metric area",
        "cells": int(len(dm.density)),
        "cells_measured": int(ok.sum()),
        "min_cell_area": MIN_BIN_AREA,
    }
    if len(d):
        order = np.argsort(d)
        cw = np.cumsum(w[order]) / w.sum()
        pick = lambda p: _jsonable(d[order][min(np.searchsorted(cw, p), len(d) - 1)])  # noqa: E731
        out.update(
            p10=pick(0.1),
            median=pick(0.5),
            p90=pick(0.9),
            share_within_tol=_jsonable(density_agreement(dm, None, tol)),
            tol=tol,
        )
    return out


def _jsonable(v):
    v = float(v)
    return v if math.isfinite(v) else None


# ==============================================================================================
# the tracer's safety net: cut lines where they cross their own family
# ==============================================================================================
def cut_family_crossings(points, offsets, family, stops, origin, arc, bbox, stop_cut):
    """Cut the pseudo-mesh's lines so that no line crosses itself or its family (a safety net
    after tracing: the tracer's own test, :func:`engine.nocross.step_crosses`, misses a crossing
    segment whose ends are both far away in the metric of the step, e.g. across a metric jump).

    Of each crossing, the line traced later (larger line number; for a self-crossing, the line
    itself) is cut: every crossing point on it splits it, and the longest piece is kept (its cut
    ends end exactly *on* the crossing point: a touch, not a crossing, and their stop reason is
    ``stop_cut``). Arrays as :meth:`engine.placement._Saturation.to_pseudomesh` returns them
    (points (P, 2), offsets (L+1,), family, stops (L, 2), origin (L,), arc (P,) metric arc
    from each line's first point); returns them cut (the same arrays when nothing crosses) and
    the number of crossings found.
    """
    L = len(family)
    if L == 0:
        return points, offsets, family, stops, origin, arc, 0
    pm = _Lines(points, offsets, family, bbox)
    segs = line_segments(pm)
    fc = family_crossings(pm, segs)
    if len(fc.seg_a) == 0:
        return points, offsets, family, stops, origin, arc, 0
    # cut positions on each line: (segment rank + parameter) of the crossing on the later line
    cuts = {}
    P = segs.points
    for c in range(len(fc.seg_a)):
        a, b = int(fc.seg_a[c]), int(fc.seg_b[c])
        la, lb = int(segs.line[a]), int(segs.line[b])
        victims = [a, b] if la == lb else [a if la > lb else b]
        for j in victims:
            k = segs.start[j]
            d = P[k + 1] - P[k]
            s = float(np.dot(fc.xy[c] - P[k], d) / max(np.dot(d, d), 1e-300))
            cuts.setdefault(int(segs.line[j]), []).append(segs.rank[j] + min(max(s, 0.0), 1.0))
    out_pts, out_arc, out_off = [], [], [0]
    out_stop = stops.copy()
    for i in range(L):
        lo, hi = offsets[i], offsets[i + 1]
        pts, ar = points[lo:hi], arc[lo:hi]
        if i in cuts and hi - lo >= 2:
            n_seg = hi - lo - 1
            pos = np.unique(np.concatenate([[0.0], np.clip(cuts[i], 0.0, n_seg), [float(n_seg)]]))
            length = _arc_at(ar, pos)
            k = int(np.argmax(np.diff(length)))
            t0, t1 = pos[k], pos[k + 1]
            pts, ar = _piece(pts, ar, t0, t1)
            ar = ar - ar[0]
            if t0 > 0.0:
                out_stop[i, 0] = stop_cut
            if t1 < n_seg:
                out_stop[i, 1] = stop_cut
        out_pts.append(pts)
        out_arc.append(ar)
        out_off.append(out_off[-1] + len(pts))
    return (
        np.concatenate(out_pts),
        np.asarray(out_off, np.int64),
        family,
        out_stop,
        origin,
        np.concatenate(out_arc),
        int(len(fc.seg_a)),
    )


class _Lines:
    """The little of a PseudoMesh that :func:`line_segments` and :func:`family_crossings` read."""

    def __init__(self, points, offsets, family, bbox):
        self.points = np.ascontiguousarray(points, np.float64)
        self.offsets = np.asarray(offsets, np.int64)
        self.family = np.asarray(family)
        self.bbox = np.asarray(bbox, np.float64)
        self.n_lines = len(self.family)
        self.n_points = len(self.points)


def _arc_at(arc, pos):
    """Arc length at fractional vertex positions ``pos`` (segment rank + parameter)."""
    return np.interp(pos, np.arange(len(arc), dtype=np.float64), arc)


def _piece(pts, arc, t0, t1):
    """Vertices of a polyline between fractional positions t0 < t1 (ends interpolated)."""
    idx = np.arange(len(pts), dtype=np.float64)
    inner = np.flatnonzero((idx > t0) & (idx < t1))
    x = np.interp(np.concatenate([[t0], inner, [t1]]), idx, pts[:, 0])
    y = np.interp(np.concatenate([[t0], inner, [t1]]), idx, pts[:, 1])
    a = np.interp(np.concatenate([[t0], inner, [t1]]), idx, arc)
    return np.stack([x, y], axis=1), a
