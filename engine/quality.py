"""How good is a pseudo-mesh: spacing, coverage, alignment, fragmentation and counts.

All measures are taken against a metric field M (the one the pseudo-mesh was traced from).
Units: *Euclidean* lengths are plain coordinate lengths; a *metric* length of a curve is
∫ √(t̂ᵀ M t̂) ds (1 = the target size). Angles are in degrees.

Definitions (issue 2 §4):

spacing
    Line samples are taken every ``sample_step`` (default 0.5) metric units along each line (at
    least one per line, at the middle). From each sample the line's Euclidean normal ray is cast
    both ways; the first crossing with a segment of another same-family line ends the ray, and
    the metric length of the ray up to it (M integrated along the ray by the trapezoidal rule,
    steps of ``0.1`` metric unit) is one spacing value. The sample's own line counts too, but
    only at least ``own_gap`` (1) metric units of arc length away from the sample (so the next
    turn of a spiral or the far side of a small loop is a neighbour; the sample's own segment is
    not). A side with no line within ``cutoff`` (3) metric units, or whose ray leaves the domain
    first, gives no value (counted in ``sides_without_line``). Reported: median, p10, p90 and
    the share of values in the unit band [1/√2, √2]; also separately for samples inside / outside
    isotropic regions (as for coverage below) and, on a mesh or a grid, by how fast the metric
    grows where the sample is (``by_growth``: the fastest growth per metric unit along an edge
    of the sample's triangle of any size, in the direction that changes most, as MMG's
    gradation bounds it, :func:`growth_at`, in the bins :data:`GROWTH_BINS`). A
    family of lines can follow a size that changes only by ending lines (T-junctions, whose
    tips leave a gap over √2) or starting them, so where the metric grows fast the band falls
    whatever the tracer does: ``by_growth`` shows how much of a shortfall is there, and a
    graded metric (``--hgrad``) is the remedy.
coverage
    Probes are spread over the field's domain with density ∝ √det M (an adaptive subdivision of
    the bounding box into cells of at most a target metric area, one random probe per cell kept
    with probability ∝ its metric area, :func:`domain_probes`; each probe weighs the metric area
    it stands for, so the shares estimate shares of the domain's metric area). A probe is covered by a family when some
    segment of that family is within metric distance ``radius`` (1), measured with M frozen at
    the probe. Reported per family, and separately for probes inside / outside isotropic
    regions (anisotropy (λ1 − λ2)/(λ1 + λ2) < τ at the probe; τ = the pseudo-mesh's
    ``min_anisotropy`` parameter unless given).
alignment
    The angle between each segment and its family's eigenvector at the segment's midpoint
    (unsigned line directions, 0°..90°): p50, p95, max. Segments whose midpoint is outside the
    domain or isotropic (anisotropy < τ: the eigenvector is undefined) are left out and counted.
fragmentation
    Metric length of every line: from the per-vertex ``arclength`` when the pseudo-mesh has it
    (:meth:`PseudoMesh.line_lengths_metric`), else recomputed from the field (midpoint rule per
    segment). Median and mean.
counts
    Lines and points per family, line ends by stop reason (:meth:`PseudoMesh.stop_counts`).
crossings
    Same-family crossings (issue 15 §3, :mod:`engine.crossings`): points where a line crosses
    itself (``self``) or another line of its family (``other_line``); neighbouring segments and
    a line's end touching a line are not crossings. 0 for a valid pseudo-mesh.
cell_density
    Crossings of a major and a minor line (the pseudo-mesh's cell corners) per unit metric area
    ∫√det M: 1.0 for a perfect unit pseudo-mesh. ``global`` over the domain; over the coarse
    cells of :func:`engine.crossings.density_cells` (about 16 unit cells each where the metric
    is fine, larger where it is coarse; those under 2 are not measured) the metric-area-weighted p10 / median / p90 and ``share_within_tol``, the
    share of the measured metric area whose density is within ±30 % of 1. With ``details`` the
    map itself: ``arrays["density_cells"]`` (corner, size, area) and ``arrays["cell_density"]``.

Python: :func:`pseudomesh_stats`. CLI: ``python -m engine stats OUT.npz SOURCE`` prints the
same dictionary as JSON; ``--size-scale`` and ``--eps``, when not given, are the values the
pseudo-mesh was traced with (its ``meta``), so the field measured against is the traced one.
"""

import json
import math
import os
import threading
import time
import zipfile
from collections import namedtuple

import numpy as np

from ._jit import borrowed, njit, njit_inner
from .eigen import anisotropy as tensor_anisotropy
from .eigen import family_direction
from .errors import EngineError, ParameterError
from .fields import GridField, P1Field, metric_at
from .io import grid_triangles, grid_vertices
from .operations import triangle_growth
from .pseudomesh import PseudoMesh
from .spatial import SpatialIndex, query_box_into
from .stops import STOP_LOOP
from .walls import WALL_BAND, wall_distance, wall_distance_at

UNIT_BAND = (1.0 / math.sqrt(2.0), math.sqrt(2.0))
FAMILY_NAMES = ("major", "minor")

DEFAULT_SAMPLE_STEP = 0.5  # metric units between spacing samples along a line
DEFAULT_CUTOFF = 3.0  # metric units: farther neighbours are "no line on that side"
DEFAULT_OWN_GAP = 1.0  # metric arc length before a line can be its own neighbour
DEFAULT_PROBES = 20000  # coverage probes (about; the subdivision decides the exact count)
DEFAULT_RADIUS = 1.0  # metric units: coverage radius
DEFAULT_ISOTROPIC = 1e-3  # τ when the pseudo-mesh does not record min_anisotropy
# the spacing band by the metric's size growth per metric unit (by_growth): 1.3 is MMG's
# default hgrad; the last bin is open
GROWTH_BINS = (1.0, 1.3, 2.0, 4.0, math.inf)
GROWTH_EDGE_TOL = 1e-6  # a growth this little (relative) above a bin's top is in the bin


def growth_bin(g):
    """Bin of :data:`GROWTH_BINS` of each size growth ``g`` (per metric unit): 0 for [1, 1.3],
    then (1.3, 2], (2, 4], (4, ∞); −1 for NaN (outside the domain). A bin holds its top (to
    GROWTH_EDGE_TOL): a metric graded with hgrad 1.3 is in the first, whose edges
    :func:`engine.operations.gradation` leaves at 1.3 within rounding."""
    g = np.asarray(g, np.float64)
    tops = np.asarray(GROWTH_BINS[1:-1]) * (1.0 + GROWTH_EDGE_TOL)
    out = np.searchsorted(tops, g, side="left").astype(np.int64)
    out[~(g >= GROWTH_BINS[0] - GROWTH_EDGE_TOL)] = -1
    return out


#: The measures :func:`pseudomesh_stats` can take (``measures``); counts and fragmentation,
#: which cost nothing, come with any of them.
MEASURES = ("spacing", "coverage", "alignment", "crossings", "cell_density")
RAY_STEP = 0.1  # metric units per ray-marching step (at most)
RAY_RATIO = 1.5  # a step is halved while √(nᵀMn) changes more than this
RAY_CHUNK = 1.5  # metric units of ray marched between two index queries
MIN_SLOT_SHARE = 0.05  # a length class with fewer segments than this share is merged
RAY_MAX_STEPS = 1024  # hard cap on ray-marching steps per side


# ==============================================================================================
# segments: metric lengths, alignment, index
# ==============================================================================================
@njit
def _segment_measures(fd, points, seg_start, seg_family, out_len, out_angle, out_aniso, out_inside):
    """Per segment (points[k], points[k+1]), M at the midpoint: metric length, angle (degrees)
    between the segment and its family's eigenvector, anisotropy, and whether it is inside."""
    hint = np.zeros(1, np.int64)
    for j in range(seg_start.shape[0]):
        k = seg_start[j]
        ax, ay = points[k, 0], points[k, 1]
        dx, dy = points[k + 1, 0] - ax, points[k + 1, 1] - ay
        ok, m11, m12, m22 = metric_at(fd, ax + 0.5 * dx, ay + 0.5 * dy, hint)
        out_inside[j] = ok
        if not ok:
            out_len[j] = np.nan
            out_angle[j] = np.nan
            out_aniso[j] = np.nan
            continue
        q = m11 * dx * dx + 2.0 * m12 * dx * dy + m22 * dy * dy
        out_len[j] = np.sqrt(q) if q > 0.0 else 0.0
        cx, cy, an = family_direction(m11, m12, m22, seg_family[j])
        out_aniso[j] = an
        if dx == 0.0 and dy == 0.0:
            out_angle[j] = np.nan
        else:
            dot = abs(dx * cx + dy * cy)
            cross = abs(dx * cy - dy * cx)
            out_angle[j] = np.degrees(np.arctan2(cross, dot))


#: What a :class:`SegmentIndex` hands to kernels: its quadtree (``tree``, segment midpoints,
#: each slot's copy shifted by ``shift[slot]``), ``seg_of_item`` (item → segment), per slot the
#: largest half-length ``radius`` and the ``family``, and the unshifted ``bbox``.
SegmentSlots = namedtuple("SegmentSlots", "tree seg_of_item radius family shift bbox")

#: The segments the spacing rays meet, per segment (S,): ``start`` (the segment is points[start],
#: points[start + 1]), ``line``, ``family``, ``cum`` (metric arc of its start within its line),
#: ``length`` (metric, 0 where unknown); per line (L,): ``line_length`` (metric) and
#: ``line_loop`` (bool: the line closes on itself).
RaySegments = namedtuple("RaySegments", "points start line family cum length line_length line_loop")


class SegmentIndex:
    """Segments of both families in the engine's quadtree (:mod:`engine.spatial`), by length class.

    Segments are indexed by their midpoints. A segment of Euclidean half-length r can only touch a
    box if its midpoint is within r of it, so segments are grouped in classes of half-length
    [r0·2^c, r0·2^(c+1)), and a query of class c grows its box by the class's upper bound: exact,
    and still local where sizes vary by orders of magnitude. Classes holding few segments (under
    ``MIN_SLOT_SHARE`` of their family, or 64) are merged into the next larger one.

    Every (family, class) pair is a *slot*: its midpoints are stored shifted by the slot's
    offset, on a grid of copies of the bounding box two box sizes apart, so one tree holds all
    slots and a query of one slot (its box clipped to the bounding box, then shifted) never sees
    another slot's items. Arrays: ``tree``; ``seg_of_item`` (segment number of each item);
    per slot ``radius``, ``family``, ``shift`` (n_slots, 2); ``bbox`` (4,).
    """

    def __init__(self, points, seg_start, seg_family, bbox):
        a = points[seg_start]
        b = points[seg_start + 1]
        mid = 0.5 * (a + b)
        half = 0.5 * np.hypot(b[:, 0] - a[:, 0], b[:, 1] - a[:, 1])
        usable = half > 0
        x0, y0, x1, y1 = (float(v) for v in bbox)
        pitch = 2.0 * max(x1 - x0, y1 - y0, 1e-300)
        slots = []
        if usable.any():
            r0 = max(half[usable].min(), half[usable].max() * 2.0**-40)
            cls = np.floor(np.log2(np.maximum(half, r0) / r0)).astype(np.int64)
            for f in (0, 1):
                fam = usable & (seg_family == f)
                # sparse classes join the next larger one (a larger radius stays exact): fewer
                # slots, fewer tree walks per query
                min_count = max(64, int(MIN_SLOT_SHARE * fam.sum()))
                classes = np.unique(cls[fam])
                group = []
                for m, c in enumerate(classes):
                    group.append(c)
                    count = int(np.isin(cls[fam], group).sum())
                    if count >= min_count or m == len(classes) - 1:
                        sel = np.flatnonzero(fam & np.isin(cls, group))
                        slots.append((f, r0 * 2.0 ** (c + 1) * (1.0 + 1e-12), sel))
                        group = []
        ncol = max(1, int(math.ceil(math.sqrt(len(slots)))))
        shift = np.array([[(k % ncol) * pitch, (k // ncol) * pitch] for k in range(len(slots))]).reshape(-1, 2)
        nrow = max(1, int(math.ceil(len(slots) / ncol)))
        self.bbox = np.array([x0, y0, x1, y1])
        self.radius = np.array([r for _, r, _ in slots], np.float64)
        self.family = np.array([f for f, _, _ in slots], np.int64)
        self.shift = np.ascontiguousarray(shift, dtype=np.float64)
        n_items = sum(len(sel) for _, _, sel in slots)
        index = SpatialIndex(
            (x0, y0, x0 + (ncol - 1) * pitch + (x1 - x0), y0 + (nrow - 1) * pitch + (y1 - y0)),
            item_capacity=n_items + 1,
        )
        self.seg_of_item = np.empty(n_items, np.int64)
        for k, (_, _, sel) in enumerate(slots):
            ids = index.insert(mid[sel] + shift[k])
            self.seg_of_item[ids] = sel
        self.tree = index.tree

    def arrays(self, own_stack=False):
        """The :class:`SegmentSlots` kernels take; with ``own_stack``, on a tree of the same arrays
        but a traversal stack of its own (engine.spatial: a tree answers one query at a time),
        for a second thread."""
        tree = self.tree._replace(stack=np.empty_like(self.tree.stack)) if own_stack else self.tree
        return SegmentSlots(tree, self.seg_of_item, self.radius, self.family, self.shift, self.bbox)


#: Fewer items than this are measured in one thread (a thread costs more than it saves).
SPLIT_MIN_ITEMS = 2000


def _measure_threads():
    """Threads for the spacing and coverage kernels: 2 when this process may run on two cores."""
    from .warmup import _cpus  # the engine's one count of the cores this process may use

    return 2 if _cpus() >= 2 else 1


def _in_two_threads(run, index, n, threads=None):
    """Call ``run(ix, rows)`` on the rows 0..n-1 of a measure's inputs: at once with the index's
    arrays, or (two threads, at least SPLIT_MIN_ITEMS rows) the even rows in a helper thread on
    an index with a stack of its own and the odd rows here. Each row's result depends on that
    row alone, so the output is the same either way. ``rows`` is None for all rows, else an
    int64 index array; ``run`` writes the rows' results."""
    threads = _measure_threads() if threads is None else threads
    if threads < 2 or n < SPLIT_MIN_ITEMS:
        run(index.arrays(), None)
        return
    errors = []

    def helper():
        try:
            run(index.arrays(own_stack=True), np.arange(0, n, 2))
        except BaseException as e:  # noqa: BLE001 - raised in the calling thread
            errors.append(e)

    t = threading.Thread(target=helper, name="pseudomesh-measure", daemon=True)
    t.start()
    try:
        run(index.arrays(), np.arange(1, n, 2))
    finally:
        t.join()
    if errors:
        raise errors[0]


@njit_inner
def _query_slot(tree, bbox, shift, k, x0, y0, x1, y1, buf):
    """Ids of slot k's items in the box (Euclidean, unshifted): (count, buf), buf maybe grown."""
    x0 = max(x0, bbox[0])
    y0 = max(y0, bbox[1])
    x1 = min(x1, bbox[2])
    y1 = min(y1, bbox[3])
    if x0 > x1 or y0 > y1:
        return 0, buf
    sx, sy = shift[k, 0], shift[k, 1]
    return query_box_into(tree, x0 + sx, y0 + sy, x1 + sx, y1 + sy, buf)


# ==============================================================================================
# spacing
# ==============================================================================================
@njit
def _line_samples(points, offsets, seg_first, seg_len, step):
    """Samples every ``step`` metric units along each line: (x, y, tx, ty, segment, arc, line).

    A line of metric length L gets n = max(1, round(L / step)) samples at arc lengths
    (i + ½)·L/n. ``seg_first[i]`` is the index of line i's first segment (segments of a line are
    consecutive). Lines without a segment of positive length get no sample.
    """
    n_lines = offsets.shape[0] - 1
    total = 0
    for i in range(n_lines):
        ns = offsets[i + 1] - offsets[i] - 1
        L = 0.0
        for j in range(seg_first[i], seg_first[i] + max(ns, 0)):
            L += seg_len[j]
        if ns > 0 and L > 0.0:
            total += max(1, int(np.round(L / step)))
    xy = np.empty((total, 2))
    tang = np.empty((total, 2))
    seg = np.empty(total, np.int64)
    arc = np.empty(total)
    line = np.empty(total, np.int64)
    out = 0
    for i in range(n_lines):
        ns = offsets[i + 1] - offsets[i] - 1
        if ns <= 0:
            continue
        j0 = seg_first[i]
        L = 0.0
        for j in range(j0, j0 + ns):
            L += seg_len[j]
        if not L > 0.0:
            continue
        n = max(1, int(np.round(L / step)))
        j = j0
        s0 = 0.0  # arc length at the start of segment j
        for q in range(n):
            target = (q + 0.5) * L / n
            while j < j0 + ns - 1 and (s0 + seg_len[j] < target or seg_len[j] == 0.0):
                s0 += seg_len[j]
                j += 1
            u = (target - s0) / seg_len[j] if seg_len[j] > 0.0 else 0.5
            u = min(max(u, 0.0), 1.0)
            k = offsets[i] + (j - j0)
            ax, ay = points[k, 0], points[k, 1]
            dx, dy = points[k + 1, 0] - ax, points[k + 1, 1] - ay
            d = np.sqrt(dx * dx + dy * dy)
            xy[out, 0] = ax + u * dx
            xy[out, 1] = ay + u * dy
            tang[out, 0] = dx / d
            tang[out, 1] = dy / d
            seg[out] = j
            arc[out] = target
            line[out] = i
            out += 1
    return xy[:out], tang[:out], seg[:out], arc[:out], line[:out]


@njit_inner
def _quad(m11, m12, m22, dx, dy):
    return m11 * dx * dx + 2.0 * m12 * dx * dy + m22 * dy * dy


@njit_inner
def _first_hit(ix, segs, fam, own_line, own_arc, own_gap, px, py, nx, ny, s0, s1, buf):
    """Smallest ray parameter s in [s0, s1] where p + s·n crosses a same-family segment (or inf).

    ``ix``: a :class:`SegmentIndex`'s :class:`SegmentSlots`; ``segs``: :class:`RaySegments`.
    Own-line segments closer than ``own_gap`` (metric arc) to ``own_arc`` do not count.
    Returns (s, buf) — ``buf`` may have been enlarged.
    """
    tree, seg_of_item, slot_radius, slot_family, shift, bbox = ix
    points, seg_start, seg_line, seg_cum, seg_len = segs.points, segs.start, segs.line, segs.cum, segs.length
    line_len, line_loop = segs.line_length, segs.line_loop
    best = np.inf
    xa, xb = px + s0 * nx, px + s1 * nx
    ya, yb = py + s0 * ny, py + s1 * ny
    bx0, bx1 = min(xa, xb), max(xa, xb)
    by0, by1 = min(ya, yb), max(ya, yb)
    for t in range(slot_radius.shape[0]):
        if slot_family[t] != fam:
            continue
        r = slot_radius[t]
        n, buf = _query_slot(tree, bbox, shift, t, bx0 - r, by0 - r, bx1 + r, by1 + r, buf)
        for q in range(n):
            j = seg_of_item[buf[q]]
            k = seg_start[j]
            ax, ay = points[k, 0], points[k, 1]
            dx, dy = points[k + 1, 0] - ax, points[k + 1, 1] - ay
            den = nx * dy - ny * dx
            if den == 0.0:
                continue  # parallel: no single crossing
            wx, wy = ax - px, ay - py
            s = (wx * dy - wy * dx) / den
            u = (wx * ny - wy * nx) / den
            if u < 0.0 or u > 1.0 or s < s0 or s > s1 or s >= best:
                continue
            if seg_line[j] == own_line:
                gap = abs(seg_cum[j] + u * seg_len[j] - own_arc)
                if line_loop[own_line]:
                    gap = min(gap, line_len[own_line] - gap)
                if gap < own_gap:
                    continue
            best = s
    return best, buf


@njit_inner
def _cast_ray(fd, hint, ix, segs, fam, own_line, own_arc, own_gap, px, py, nx, ny, cutoff, ts, ls, buf):
    """Metric length of the ray p + s·n (s ≥ 0) up to the first same-family line, or NaN.

    The ray is marched in steps of about RAY_STEP metric units (Euclidean step RAY_STEP/√(nᵀMn),
    halved where √(nᵀMn) changes by more than RAY_RATIO in a step); the metric length is integrated by
    the trapezoidal rule. Every RAY_CHUNK metric units the new stretch is intersected with the
    index. Marching stops at ``cutoff`` metric units or where the ray leaves the domain (located
    by bisection to 1e-3 of a step). Returns (length or NaN, buf).
    """
    ok, m11, m12, m22 = metric_at(fd, px, py, hint)
    if not ok:
        return np.nan, buf
    cap = ts.shape[0]
    g = np.sqrt(max(_quad(m11, m12, m22, nx, ny), 0.0))  # metric length per Euclidean length
    if not g > 0.0:
        return np.nan, buf
    ts[0] = 0.0
    ls[0] = 0.0
    k = 0
    s = 0.0
    ell = 0.0
    x, y = px, py
    remaining = np.inf  # upper bound of the Euclidean distance to the domain boundary
    exited = False
    chunk_end = RAY_CHUNK
    while True:
        k_chunk = k
        s_chunk = s
        target = min(chunk_end, cutoff)
        while ell < target and not exited and k < cap - 1:
            ds_nominal = RAY_STEP / g
            ds = ds_nominal
            g1 = g
            if remaining < np.inf:
                ds = min(ds, 0.5 * remaining)
            accepted = False
            for _ in range(60):
                ok, a11, a12, a22 = metric_at(fd, x + ds * nx, y + ds * ny, hint)
                if not ok:
                    remaining = ds
                    if remaining < 1e-3 * ds_nominal:
                        exited = True
                        break
                    ds = 0.5 * remaining
                    continue
                g1 = np.sqrt(max(_quad(a11, a12, a22, nx, ny), 0.0))
                if (g1 > RAY_RATIO * g or g1 * RAY_RATIO < g) and ds > 1e-6 * ds_nominal:
                    ds *= 0.5
                    continue
                accepted = True
                break
            if not accepted:
                exited = True
                break
            ell += 0.5 * (g + g1) * ds
            s += ds
            if remaining < np.inf:
                remaining -= ds
                if remaining < 1e-3 * ds_nominal:
                    exited = True  # the boundary is closer than 1e-3 of a step
            x += ds * nx
            y += ds * ny
            g = g1
            k += 1
            ts[k] = s
            ls[k] = ell
        # where the ray left the domain, the boundary is within `remaining` past s: search up
        # to it (lines lying on the boundary count)
        s_end = s + 2.0 * remaining + 1e-12 * s if exited else s
        if s_end > s_chunk:
            hit, buf = _first_hit(ix, segs, fam, own_line, own_arc, own_gap, px, py, nx, ny, s_chunk, s_end, buf)
            if s < hit < np.inf:
                d = ell + (hit - s) * g
                return (d if d <= cutoff else np.nan), buf
            if hit < np.inf:
                q = k_chunk
                while q < k - 1 and ts[q + 1] < hit:
                    q += 1
                w = (hit - ts[q]) / (ts[q + 1] - ts[q]) if ts[q + 1] > ts[q] else 0.0
                d = ls[q] + w * (ls[q + 1] - ls[q])
                return (d if d <= cutoff else np.nan), buf
        if exited or ell >= cutoff or k >= cap - 1:
            return np.nan, buf
        chunk_end += RAY_CHUNK


@njit
def _spacing_kernel(fd, ix, segs, sample_xy, sample_tan, sample_seg, sample_arc, cutoff, own_gap, out):
    """out[i, 0 / 1]: metric spacing on the left / right of sample i (NaN: no line there).

    The field, the index and the segments are borrowed (engine._jit.borrowed): passed down per
    ray and per index query, their dozens of arrays were reference-counted at every call (30 %
    of the measure's time on MMG supersonic)."""
    fd, ix, segs = borrowed(fd), borrowed(ix), borrowed(segs)
    hint = np.zeros(1, np.int64)
    ts = np.empty(RAY_MAX_STEPS)
    ls = np.empty(RAY_MAX_STEPS)
    buf = np.empty(256, np.int64)
    for i in range(sample_xy.shape[0]):
        j = sample_seg[i]
        fam = segs.family[j]
        line = segs.line[j]
        for side in range(2):
            sign = 1.0 if side == 0 else -1.0
            nx = -sign * sample_tan[i, 1]
            ny = sign * sample_tan[i, 0]
            d, buf = _cast_ray(
                fd,
                hint,
                ix,
                segs,
                fam,
                line,
                sample_arc[i],
                own_gap,
                sample_xy[i, 0],
                sample_xy[i, 1],
                nx,
                ny,
                cutoff,
                ts,
                ls,
                buf,
            )
            out[i, side] = d


# ==============================================================================================
# coverage
# ==============================================================================================
class _DensityLattice:
    """√det M at the points :func:`domain_probes` samples, each evaluated once: the corners and
    centres of its cells are points of one integer lattice (a level-ℓ cell (i, j) has its
    corners at (2i, 2j) + {0, 2}² and its centre at (2i + 1, 2j + 1) in units of half its side),
    and a cell's corners are its parent's corners, centre or edge midpoints, and its
    neighbours'. Every round of the subdivision asks again for the same points. About 3 × fewer
    evaluations than 5 per cell and round (a point is evaluated where its first cell puts it)."""

    def __init__(self, field, base, max_level):
        self.field = field
        self.top = max_level + 1  # the finest lattice: half the side of the finest cells
        self.width = base * 2**self.top + 1  # lattice points per row
        if self.width >= 2**31:  # codes y·width + x must fit in int64
            raise ParameterError(f"coverage probes: base {base} × 2^{self.top} levels is too fine a lattice")
        self.codes = np.zeros(0, np.int64)  # sorted
        self.values = np.zeros(0)

    def cell_density(self, corner, size, level, ij, offs):
        shift = 2 ** (self.top - level - 1)  # one lattice step of this level's half cells, in finest steps
        step = np.rint(2.0 * offs).astype(np.int64)  # (5, 2): centre (1, 1), corners (0|2, 0|2)
        lx = (2 * ij[:, None, 0] + step[None, :, 0]) * shift
        ly = (2 * ij[:, None, 1] + step[None, :, 1]) * shift
        codes = (ly * self.width + lx).ravel()
        uniq, first, inverse = np.unique(codes, return_index=True, return_inverse=True)
        at = np.minimum(np.searchsorted(self.codes, uniq), max(len(self.codes) - 1, 0))
        known = (self.codes[at] == uniq) if len(self.codes) else np.zeros(len(uniq), np.bool_)
        values = np.empty(len(uniq))
        values[known] = self.values[at[known]]
        new = np.flatnonzero(~known)
        if len(new):
            cell, k = np.divmod(first[new], len(offs))
            t = self.field.metric(corner[cell] + offs[k] * size)
            with np.errstate(invalid="ignore"):
                d = np.sqrt(np.maximum(t[:, 0] * t[:, 2] - t[:, 1] ** 2, 0.0))
            values[new] = np.nan_to_num(d, nan=0.0)
            order = np.argsort(np.concatenate([self.codes, uniq[new]]), kind="stable")
            self.codes = np.concatenate([self.codes, uniq[new]])[order]
            self.values = np.concatenate([self.values, values[new]])[order]
        return values[inverse].reshape(len(corner), len(offs)).max(axis=1)


def domain_probes(field, n_probes=DEFAULT_PROBES, seed=0, base=64, max_level=20, max_rounds=4):
    """Probes inside the domain with density ∝ √det M, and their weights (metric areas).

    The bounding box is cut into a ``base`` × ``base`` grid, then cells are split in four while
    their estimated metric area a (Euclidean area × the largest √det M among the centre and the
    corners inside the domain) exceeds a target t, chosen so that about ``n_probes`` probes
    result (re-chosen up to ``max_rounds`` times). Each cell draws one uniform point, kept with
    probability p = min(1, a / t) if it is inside the domain; its weight is cell area × √det M
    at the point / p, an unbiased estimate of the cell's metric area, so weighted shares are
    shares of the domain's metric area. Random numbers: ``numpy.random.default_rng(seed)``
    (deterministic for a seed). Returns (xy (n, 2), weights (n,), tensors (n, 3)).
    """
    n_probes = int(n_probes)
    if n_probes < 1:
        raise ParameterError(f"probes must be a positive number, got {n_probes}")
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    w, h = x1 - x0, y1 - y0
    i, j = np.meshgrid(np.arange(base), np.arange(base), indexing="xy")
    start = np.stack([x0 + i.ravel() * w / base, y0 + j.ravel() * h / base], axis=1)
    start_size = np.array([w / base, h / base])
    offs = np.array([[0.5, 0.5], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    lattice = _DensityLattice(field, base, max_level)  # largest √det M over each cell's 5 points
    start_ij = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.int64)
    dens0 = lattice.cell_density(start, start_size, 0, start_ij, offs)
    total0 = float(dens0.sum() * start_size.prod())
    if not total0 > 0:
        raise EngineError(f"{field.name}: no coverage probe falls inside the domain")
    target = total0 / n_probes
    for _ in range(max_rounds):
        leaves_corner, leaves_size, leaves_area = [], [], []
        corner, size, dens, ij = start, start_size, dens0, start_ij
        for level in range(max_level + 1):
            area = dens * size.prod()
            split = (area > target) & (level < max_level)
            keep = ~split & (dens > 0)
            leaves_corner.append(corner[keep])
            leaves_size.append(np.broadcast_to(size, (int(keep.sum()), 2)))
            leaves_area.append(area[keep])
            if not split.any():
                break
            parent, pij = corner[split], 2 * ij[split]
            size = size / 2.0
            corner = np.concatenate([parent, parent + [size[0], 0.0], parent + [0.0, size[1]], parent + size])
            ij = np.concatenate([pij, pij + [1, 0], pij + [0, 1], pij + [1, 1]])
            dens = lattice.cell_density(corner, size, level + 1, ij, offs)
        area = np.concatenate(leaves_area)
        expected = float(np.minimum(1.0, area / target).sum())
        if 0.8 * n_probes <= expected <= 1.25 * n_probes:
            break
        target *= expected / n_probes
    corner = np.concatenate(leaves_corner)
    size = np.concatenate(leaves_size)
    keep_p = np.minimum(1.0, area / target)
    rng = np.random.default_rng(seed)
    xy = corner + rng.random(corner.shape) * size
    kept = rng.random(len(corner)) < keep_p
    xy, size, keep_p = xy[kept], size[kept], keep_p[kept]
    tens = field.metric(xy)
    inside = np.isfinite(tens).all(axis=1)
    xy, tens, size, keep_p = xy[inside], tens[inside], size[inside], keep_p[inside]
    dens = np.sqrt(np.maximum(tens[:, 0] * tens[:, 2] - tens[:, 1] ** 2, 0.0))
    weights = size.prod(axis=1) * dens / keep_p
    return np.ascontiguousarray(xy), weights, tens


@njit_inner
def _segment_metric_dist2(m11, m12, m22, px, py, ax, ay, dx, dy):
    """Squared distance from p to the segment a + u·d, u ∈ [0, 1], in the constant metric M."""
    wx, wy = ax - px, ay - py
    qd = _quad(m11, m12, m22, dx, dy)
    u = 0.0
    if qd > 0.0:
        bwd = m11 * wx * dx + m12 * (wx * dy + wy * dx) + m22 * wy * dy
        u = min(max(-bwd / qd, 0.0), 1.0)
    return _quad(m11, m12, m22, wx + u * dx, wy + u * dy)


@njit
def _coverage_kernel(ix, points, seg_start, probes, tensors, radius, out):
    """out[i, f] = True if a segment of family f is within metric ``radius`` of probe i (M of
    the probe). The query box is the bounding box of the metric disc, grown by the class radius.
    The index and the points are borrowed (engine._jit.borrowed: no reference counts per query)."""
    ix, points, seg_start = borrowed(ix), borrowed(points), borrowed(seg_start)
    tree, seg_of_item, slot_radius, slot_family, shift, bbox = ix
    buf = np.empty(256, np.int64)
    r2 = radius * radius
    for i in range(probes.shape[0]):
        px, py = probes[i, 0], probes[i, 1]
        m11, m12, m22 = tensors[i, 0], tensors[i, 1], tensors[i, 2]
        det = m11 * m22 - m12 * m12
        ex = radius * np.sqrt(m22 / det)
        ey = radius * np.sqrt(m11 / det)
        for f in range(2):
            out[i, f] = False
            for t in range(slot_radius.shape[0]):
                if slot_family[t] != f or out[i, f]:
                    continue
                r = slot_radius[t]
                n, buf = _query_slot(tree, bbox, shift, t, px - ex - r, py - ey - r, px + ex + r, py + ey + r, buf)
                for q in range(n):
                    k = seg_start[seg_of_item[buf[q]]]
                    ax, ay = points[k, 0], points[k, 1]
                    d2 = _segment_metric_dist2(
                        m11, m12, m22, px, py, ax, ay, points[k + 1, 0] - ax, points[k + 1, 1] - ay
                    )
                    if d2 <= r2:
                        out[i, f] = True
                        break


# ==============================================================================================
# the report
# ==============================================================================================
def _num(v):
    """A JSON-friendly float (None for NaN/inf)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _distribution(values, band=None):
    values = np.asarray(values, dtype=np.float64)
    out = {"n": int(len(values))}
    if len(values) == 0:
        out.update(median=None, p10=None, p90=None)
        if band:
            out["share_unit_band"] = None
        return out
    p10, p50, p90 = np.percentile(values, [10, 50, 90])
    out.update(median=_num(p50), p10=_num(p10), p90=_num(p90))
    if band:
        out["share_unit_band"] = _num(np.mean((values >= band[0]) & (values <= band[1])))
    return out


def growth_at(field, xy):
    """The metric's size growth per metric unit (:func:`engine.operations.triangle_growth`)
    where each point of ``xy`` (n, 2) lies: its triangle's on a P1 field; on a grid field the
    faster of its cell's two triangles (the split of :func:`engine.io.grid_triangles`, on the
    nodes' tensors). (n,), NaN outside the domain; None for a field without a mesh (analytic)."""
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    scale2 = field.size_scale**2
    if isinstance(field, P1Field):
        growth = triangle_growth(field.vertices, field.triangles, field.tensors / scale2)
        tri, _ = field.locate(xy) if len(xy) else (np.zeros(0, np.int64), None)
        return np.where(tri >= 0, growth[np.maximum(tri, 0)], np.nan)
    if isinstance(field, GridField):
        ny, nx = field.shape
        nodes = grid_vertices(ny, nx, field.origin, field.spacing)
        growth = triangle_growth(nodes, grid_triangles(ny, nx), field.tensors.reshape(-1, 3) / scale2)
        cells = (ny - 1) * (nx - 1)
        cell = np.maximum(growth[:cells], growth[cells:])
        with np.errstate(invalid="ignore"):
            u = (xy[:, 0] - field.origin[0]) / field.spacing[0]
            v = (xy[:, 1] - field.origin[1]) / field.spacing[1]
            inside = (u >= 0) & (v >= 0) & (u <= nx - 1) & (v <= ny - 1)
        i = np.clip(np.where(inside, u, 0).astype(np.int64), 0, nx - 2)
        j = np.clip(np.where(inside, v, 0).astype(np.int64), 0, ny - 2)
        return np.where(inside, cell[j * (nx - 1) + i], np.nan)
    return None


def _spacing_by_growth(g, values):
    """The spacing distribution of the samples in each bin of :data:`GROWTH_BINS`, by the size
    growth ``g`` (per metric unit, :func:`growth_at`) where each sample lies; samples outside
    the domain are in no bin."""
    rows = []
    bins = growth_bin(g)
    for k, (lo, hi) in enumerate(zip(GROWTH_BINS[:-1], GROWTH_BINS[1:])):
        sel = bins == k
        v = values[sel]
        row = _distribution(v[np.isfinite(v)], UNIT_BAND)
        row.update(growth=[lo, _num(hi)], samples=int(sel.sum()))
        rows.append(row)
    return rows


def _weighted_share(flags, weights):
    total = float(weights.sum())
    return _num((weights * flags).sum() / total) if total > 0 else None


class _Segments:
    """The segments of a pseudo-mesh (point k to k+1 inside a line) and what the field says."""

    def __init__(self, pm, field):
        L = pm.n_lines
        counts = np.diff(pm.offsets)
        n_seg = np.maximum(counts - 1, 0)
        self.line = np.repeat(np.arange(L, dtype=np.int64), n_seg)
        self.first = np.concatenate([[0], np.cumsum(n_seg)[:-1]]).astype(np.int64) if L else np.zeros(0, np.int64)
        within = np.arange(len(self.line)) - self.first[self.line]
        self.start = (pm.offsets[:-1][self.line] + within).astype(np.int64)
        self.family = pm.family[self.line].astype(np.int64)
        n = len(self.start)
        self.length = np.empty(n)
        self.angle = np.empty(n)
        self.aniso = np.empty(n)
        self.inside = np.empty(n, np.bool_)
        _segment_measures(
            field.data, pm.points, self.start, self.family, self.length, self.angle, self.aniso, self.inside
        )
        length0 = np.nan_to_num(self.length, nan=0.0)
        # metric arc length at each segment's start, within its line
        csum = np.cumsum(length0) - length0
        self.cum = csum - csum[self.first[self.line]] if n else csum
        self.line_length = np.bincount(self.line, weights=length0, minlength=L)
        self.length_for_sampling = length0
        self.points = np.ascontiguousarray(pm.points, np.float64)

    def for_rays(self, line_loop):
        """The :class:`RaySegments` the spacing kernel reads (``line_loop``: per line, a loop)."""
        return RaySegments(
            self.points,
            self.start,
            self.line,
            self.family,
            self.cum,
            self.length_for_sampling,
            self.line_length,
            line_loop,
        )


def _measures(measures):
    """The names of :data:`MEASURES` asked for, in their order (all for ``None``)."""
    if measures is None:
        return MEASURES
    if isinstance(measures, str):
        measures = (measures,)
    if not len(measures):
        raise ParameterError(f"no quality measure given; measures are: {', '.join(MEASURES)}")
    unknown = [m for m in measures if m not in MEASURES]
    if unknown:
        raise ParameterError(
            f"unknown quality measure(s) {', '.join(map(repr, unknown))}; measures are: {', '.join(MEASURES)}"
        )
    return tuple(m for m in MEASURES if m in measures)


def _check_inputs(pm, field):
    if not np.isfinite(pm.points).all():
        bad = int(np.flatnonzero(~np.isfinite(pm.points).all(axis=1))[0])
        raise EngineError(f"pseudo-mesh point {bad} has a NaN or infinite coordinate")
    if np.any(np.diff(pm.offsets) < 0):
        raise EngineError("pseudo-mesh offsets must not decrease")
    if pm.n_lines and not np.isin(pm.family, (0, 1)).all():
        bad = int(np.flatnonzero(~np.isin(pm.family, (0, 1)))[0])
        raise EngineError(f"pseudo-mesh line {bad} has family {int(pm.family[bad])} (must be 0 or 1)")
    warnings = []
    src = pm.source or {}
    desc = field.describe()
    if src.get("name") not in (None, desc.get("name")):
        warnings.append(f"the pseudo-mesh was traced from {src.get('name')!r}, measured against {desc.get('name')!r}")
    if src.get("size_scale") is not None and not np.isclose(float(src["size_scale"]), field.size_scale):
        warnings.append(
            f"the pseudo-mesh was traced with size_scale {src['size_scale']}, measured with {field.size_scale}"
        )
    return warnings


def pseudomesh_stats(
    pm,
    field,
    probes=DEFAULT_PROBES,
    seed=0,
    sample_step=DEFAULT_SAMPLE_STEP,
    cutoff=DEFAULT_CUTOFF,
    own_gap=DEFAULT_OWN_GAP,
    radius=DEFAULT_RADIUS,
    isotropic_threshold=None,
    details=False,
    measures=None,
    threads=None,
):
    """Quality measures of pseudo-mesh ``pm`` against ``field`` (see the module docstring).

    Parameters: ``probes`` about how many coverage probes; ``seed`` their random seed;
    ``sample_step``, ``cutoff``, ``own_gap``, ``radius`` in metric units; ``isotropic_threshold``
    τ (default: ``pm.params["min_anisotropy"]``, else 1e-3); ``measures`` the names of
    :data:`MEASURES` to take (default: all; the others' keys are left out: the Blender panel
    shows spacing and coverage only, and the cell density alone costs about as much as both
    on an aerofoil); ``threads`` 1 or 2 for the spacing rays and the coverage probes (half of
    them in a helper thread; default 2 on two cores or more): the same numbers either way.

    Returns a JSON-serialisable dict::

        counts:        lines, points, major/minor {lines, points}, stop_reasons {reason: ends}
        spacing:       median, p10, p90, share_unit_band, n (values), samples,
                       sides_without_line, per_family {major, minor: same keys},
                       isotropic / anisotropic {same keys, samples} (anisotropy < τ at the
                       sample or not), near_wall {same keys, samples, wall_band} (P1 fields
                       with a hole: within WALL_BAND metric units of it, engine.walls),
                       by_growth [{growth [lo, hi or None], same keys, samples}] (P1 and
                       grid fields: by the metric's size growth per metric unit where the
                       sample lies, growth_at, GROWTH_BINS),
                       + settings
        coverage:      major, minor (weighted shares), probes, isotropic / anisotropic /
                       near_wall {probes, major, minor}, isotropic_threshold, radius
        alignment:     p50, p95, max (degrees), segments, excluded, per_family
        fragmentation: median_line_length, mean_line_length, total_length (metric), source
        timings:       seconds per measure
        warnings:      list of str (e.g. the field is not the one the pseudo-mesh came from)

    With ``details=True`` the dict also holds ``arrays`` (numpy, not JSON): ``sample_xy`` (S, 2),
    ``sample_line`` (S,), ``spacing`` (S, 2) left/right values (NaN: none), ``probe_xy`` (Q, 2),
    ``probe_weight`` (Q,), ``probe_covered`` (Q, 2) bool per family, ``segment_angle`` (segments,)
    degrees — to draw where a pseudo-mesh is too dense, too sparse or misaligned.

    Same inputs and seed give the same numbers (timings aside).
    """
    measures = _measures(measures)
    if threads not in (None, 1, 2):
        raise ParameterError(f"threads must be 1 or 2, got {threads!r}")
    for name, value in (("sample_step", sample_step), ("cutoff", cutoff), ("radius", radius)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be a positive number of metric units, got {value!r}")
    if not (np.isfinite(own_gap) and own_gap >= 0):
        raise ParameterError(f"own_gap must be a non-negative number of metric units, got {own_gap!r}")
    if isotropic_threshold is None:
        isotropic_threshold = pm.params.get("min_anisotropy", DEFAULT_ISOTROPIC)
    tau = float(isotropic_threshold)
    if not (0.0 <= tau < 1.0):
        raise ParameterError(f"isotropic threshold must be in [0, 1), got {isotropic_threshold!r}")
    warnings = _check_inputs(pm, field)
    timings = {}
    t0 = time.perf_counter()
    segs = _Segments(pm, field)
    index = SegmentIndex(pm.points, segs.start, segs.family, _union_bbox(pm.bbox, field.bbox, pm.points))
    timings["segments"] = time.perf_counter() - t0

    # ------------------------------------------------------------------ counts
    counts = {"lines": pm.n_lines, "points": pm.n_points}
    sizes = np.diff(pm.offsets)
    for f, name in enumerate(FAMILY_NAMES):
        counts[name] = {"lines": int((pm.family == f).sum()), "points": int(sizes[pm.family == f].sum())}
    counts["stop_reasons"] = pm.stop_counts()
    n_out = int((~segs.inside).sum())
    if n_out:
        warnings.append(f"{n_out} of {len(segs.inside)} segments have their midpoint outside the domain")

    # the near-wall shares of spacing and coverage (the wall distance is a Dijkstra over the mesh)
    near_wall = isinstance(field, P1Field) and {"spacing", "coverage"} & set(measures)
    wall_dist = wall_distance(field) if near_wall else None
    measured, arrays = {}, {}
    # ------------------------------------------------------------------ spacing
    if "spacing" in measures:
        t0 = time.perf_counter()
        sxy, stan, sseg, sarc, sline = _line_samples(
            pm.points, pm.offsets, segs.first, segs.length_for_sampling, float(sample_step)
        )
        line_loop = (pm.stop_reason == STOP_LOOP).any(axis=1) if pm.n_lines else np.zeros(0, np.bool_)
        spacing_lr = np.full((len(sxy), 2), np.nan)
        if len(sxy):
            ray_segs = segs.for_rays(line_loop)

            def measure_spacing(ix, rows):
                if rows is None:
                    _spacing_kernel(
                        field.data, ix, ray_segs, sxy, stan, sseg, sarc, float(cutoff), float(own_gap), spacing_lr
                    )
                    return
                out = np.full((len(rows), 2), np.nan)
                _spacing_kernel(
                    field.data,
                    ix,
                    ray_segs,
                    sxy[rows],
                    stan[rows],
                    sseg[rows],
                    sarc[rows],
                    float(cutoff),
                    float(own_gap),
                    out,
                )
                spacing_lr[rows] = out

            _in_two_threads(measure_spacing, index, len(sxy), threads)
        sample_family = segs.family[sseg] if len(sseg) else np.zeros(0, np.int64)
        spacing = _distribution(spacing_lr[np.isfinite(spacing_lr)], UNIT_BAND)
        spacing.update(
            samples=int(len(sxy)),
            sides_without_line=int((~np.isfinite(spacing_lr)).sum()),
            unit="metric",
            sample_step=float(sample_step),
            cutoff=float(cutoff),
            own_gap=float(own_gap),
            unit_band=[UNIT_BAND[0], UNIT_BAND[1]],
            per_family={},
        )
        for f, name in enumerate(FAMILY_NAMES):
            v = spacing_lr[sample_family == f]
            spacing["per_family"][name] = _distribution(v[np.isfinite(v)], UNIT_BAND)
        # inside / outside isotropic regions (anisotropy < τ at the sample), as for coverage
        sample_iso = (tensor_anisotropy(field.metric(sxy)) < tau) if len(sxy) else np.zeros(0, np.bool_)
        for key, sel in (("isotropic", sample_iso), ("anisotropic", ~sample_iso)):
            v = spacing_lr[sel]
            spacing[key] = _distribution(v[np.isfinite(v)], UNIT_BAND)
            spacing[key]["samples"] = int(sel.sum())
        # within WALL_BAND metric units of a wall (a hole's boundary: an aerofoil), P1 fields only
        if wall_dist is not None:
            near = wall_distance_at(field, sxy, wall_dist) <= WALL_BAND
            v = spacing_lr[near]
            spacing["near_wall"] = _distribution(v[np.isfinite(v)], UNIT_BAND)
            spacing["near_wall"].update(samples=int(near.sum()), wall_band=WALL_BAND)
        growth = growth_at(field, sxy)
        if growth is not None:  # a mesh or a grid: the band by how fast the metric grows
            spacing["by_growth"] = _spacing_by_growth(growth, spacing_lr)
        timings["spacing"] = time.perf_counter() - t0
        measured["spacing"] = spacing
        arrays.update(sample_xy=sxy, sample_line=sline, spacing=spacing_lr)
    # ------------------------------------------------------------------ coverage
    if "coverage" in measures:
        t0 = time.perf_counter()
        pxy, pw, ptens = domain_probes(field, probes, seed)
        covered = np.zeros((len(pxy), 2), np.bool_)

        def measure_coverage(ix, rows):
            if rows is None:
                _coverage_kernel(ix, pm.points, segs.start, pxy, ptens, float(radius), covered)
                return
            out = np.zeros((len(rows), 2), np.bool_)
            _coverage_kernel(ix, pm.points, segs.start, pxy[rows], ptens[rows], float(radius), out)
            covered[rows] = out

        _in_two_threads(measure_coverage, index, len(pxy), threads)
        iso = tensor_anisotropy(ptens) < tau
        coverage = {
            "major": _weighted_share(covered[:, 0], pw),
            "minor": _weighted_share(covered[:, 1], pw),
            "probes": int(len(pxy)),
            "radius": float(radius),
            "unit": "share of metric area",
            "isotropic_threshold": tau,
            "seed": int(seed),
        }
        sel_wall = ()
        if wall_dist is not None:
            sel_wall = (("near_wall", wall_distance_at(field, pxy, wall_dist) <= WALL_BAND),)
        for key, sel in (("isotropic", iso), ("anisotropic", ~iso)) + sel_wall:
            coverage[key] = {
                "probes": int(sel.sum()),
                "major": _weighted_share(covered[sel, 0], pw[sel]),
                "minor": _weighted_share(covered[sel, 1], pw[sel]),
            }
        if wall_dist is not None:
            coverage["near_wall"]["wall_band"] = WALL_BAND
        timings["coverage"] = time.perf_counter() - t0
        measured["coverage"] = coverage
        arrays.update(probe_xy=pxy, probe_weight=pw, probe_covered=covered)
    # ------------------------------------------------------------------ alignment
    if "alignment" in measures:
        usable = segs.inside & np.isfinite(segs.angle) & (segs.aniso >= tau)
        alignment = _angle_summary(segs.angle[usable])
        alignment.update(
            segments=int(usable.sum()), excluded=int(len(usable) - usable.sum()), unit="degrees", per_family={}
        )
        for f, name in enumerate(FAMILY_NAMES):
            alignment["per_family"][name] = _angle_summary(segs.angle[usable & (segs.family == f)])
        measured["alignment"] = alignment
        arrays.update(segment_angle=segs.angle)
    # ------------------------------------------------------------------ same-family crossings
    from .crossings import cell_density, density_summary, family_crossings, family_crossings_summary, line_segments
    from .crossings import crossings as major_minor_crossings

    lsegs = line_segments(pm) if {"crossings", "cell_density"} & set(measures) else None
    if "crossings" in measures:
        t0 = time.perf_counter()
        fc = family_crossings(pm, lsegs)
        crossings = family_crossings_summary(pm, fc, lsegs)
        timings["crossings"] = time.perf_counter() - t0
        measured["crossings"] = crossings
        arrays.update(family_crossings_xy=fc.xy)
    # ------------------------------------------------------------------ cell density
    if "cell_density" in measures:
        t0 = time.perf_counter()
        cross_xy = major_minor_crossings(pm, lsegs, index)
        dmap = cell_density(pm, field, cross=cross_xy)
        density = density_summary(dmap)
        timings["cell_density"] = time.perf_counter() - t0
        measured["cell_density"] = density
        arrays.update(crossings_xy=cross_xy, density_cells=dmap.cells, cell_density=dmap.density)
    # ------------------------------------------------------------------ fragmentation
    if pm.n_lines and np.isfinite(pm.arclength).all():
        lengths, origin = pm.line_lengths_metric(), "arclength"
    else:
        lengths, origin = segs.line_length, "field"
    fragmentation = {
        "median_line_length": _num(np.median(lengths)) if len(lengths) else None,
        "mean_line_length": _num(np.mean(lengths)) if len(lengths) else None,
        "total_length": _num(np.sum(lengths)),
        "unit": "metric",
        "source": origin,
    }

    out = {"source": field.describe(), "counts": counts}
    out.update((k, measured[k]) for k in ("spacing", "coverage", "alignment") if k in measured)
    out["fragmentation"] = fragmentation
    out.update((k, measured[k]) for k in ("crossings", "cell_density") if k in measured)
    out.update(timings={k: round(v, 4) for k, v in timings.items()}, warnings=warnings)
    if details:
        out["arrays"] = arrays
    return out


def _angle_summary(angles):
    if len(angles) == 0:
        return {"p50": None, "p95": None, "max": None}
    p50, p95 = np.percentile(angles, [50, 95])
    return {"p50": _num(p50), "p95": _num(p95), "max": _num(np.max(angles))}


def _union_bbox(*boxes_and_points):
    pm_bbox, field_bbox, points = boxes_and_points
    lo = np.fmin(np.asarray(pm_bbox)[:2], np.asarray(field_bbox)[:2])
    hi = np.fmax(np.asarray(pm_bbox)[2:], np.asarray(field_bbox)[2:])
    if len(points):
        lo = np.minimum(lo, points.min(axis=0))
        hi = np.maximum(hi, points.max(axis=0))
    return (lo[0], lo[1], hi[0], hi[1])


# ==============================================================================================
# reading a pseudo-mesh file
# ==============================================================================================
def load_pseudomesh(path):
    """:meth:`PseudoMesh.load_npz` with every failure turned into an :class:`EngineError`."""
    path = os.fspath(path)
    try:
        return PseudoMesh.load_npz(path)
    except EngineError:
        raise
    except (ValueError, KeyError, TypeError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise EngineError(f"{path}: malformed pseudo-mesh .npz ({exc})") from None
