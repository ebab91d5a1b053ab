"""Tensor-line integration: one half-line at a time (paper §3.2), with the placement's stop tests.

Coordinates and step sizes are Euclidean; spacing tests are in metric units (√(dᵀ M d)).
A line follows the eigenvector field of its family (0 major, 1 minor). Eigenvectors have no
sign, so every Runge–Kutta stage is flipped to agree with the direction of the last accepted
step (Teem's ``_tenFiberAlign``). The scheme is Dormand–Prince 5(4), integrated in Euclidean arc
length; the paper's normalised speed v = (r/t)² (Eq. 10) is the anisotropy test: the line stops
where r/t falls below ``min_anisotropy``. The step is capped so that a step is at most
``max_step`` metric units, and the error is measured relative to the local target size along the
line, so a step never skips over a line one unit away.

Lines live in the *item store* (:class:`ItemStore`, one per family, shared with
engine.placement): every accepted point is inserted at once into the store's quadtree
(``tree``, engine.spatial) and described by per-item arrays::

    item_line  int64 (I,)    line id, -1 for a removed item
    item_fam   int64 (I,)    family of the line
    item_arc   float64 (I,)  metric arc length along the line (negative on the second half)
    item_dir   float64 (I,2) unit tangent at the item (Euclidean)
    item_back  int64 (I,)    previous item along the line towards the seed (-1 at the seed)
    item_m     float64 (I,3) the metric (m11, m12, m22) at the item

The store's queries (:func:`proximity_hit`, :func:`side_distances`, :func:`any_line_within`)
take the store, the family and the query point: p = (px, py), the unit tangent there
(dirx, diry) and the metric there (m11, m12, m22).

Parameter vector ``prm`` (float64), by index — see :data:`PRM_NAMES`.
"""

from collections import namedtuple

import numpy as np

from ._jit import njit_borrowing, njit_inline, njit_inner
from .eigen import deviator, major_cos_sin, metric_norm
from .fields import metric_at, metric_at_cold
from .nocross import step_crosses
from .spatial import qt_insert, qt_query_ellipse, qt_query_ellipse_leaves
from .stops import (
    STOP_ANISOTROPY,
    STOP_DIRECTION,
    STOP_DOMAIN,
    STOP_LENGTH,
    STOP_LOOP,
    STOP_PROXIMITY,
    STOP_STEP,
    STOP_STORE_FULL,
)

ItemStore = namedtuple("ItemStore", "tree item_line item_fam item_arc item_dir item_back item_m")

# indices into the parameter vector
P_TAN_THETA = 0  # tan(θ_p): proximity cone half-angle about the normal, in metric space
P_DP = 1  # d_p: proximity distance (metric)
P_MIN_ANISO = 2  # min anisotropy r/t
P_MAX_STEP = 3  # largest step (metric length)
P_TOL = 4  # RK error tolerance, relative to the local size along the line
P_MAX_LEN = 5  # maximum metric length of a half-line
P_MAX_PTS = 6  # maximum number of points of a half-line
P_COS_TURN = 7  # cos of the largest turn of the tangent within one step
P_COS_PAR = 8  # same-family segments count only if |cos(angle)| ≥ this (parallel-ish)
P_SELF_EXCL = 9  # own-line items closer than this along the line (metric arc) are ignored
P_GRACE = 10  # metric arc during which a separatrix line ignores the anisotropy stop
P_DS = 11  # seed distance d_s (metric), used by placement
P_D_ACCEPT = 12  # a seed is traced only if its nearest same-family line is ≥ this (metric)
P_SEED_STRIDE = 13  # metric arc between seed candidates along a line
P_MIN_LEN = 14  # lines shorter than this (metric) are discarded
P_MIDGAP = 15  # 1: move seeds to the middle of gaps narrower than 2 units; 0: paper
P_PROX_TOL = 16  # metric arc a line may stay too close before it stops (0: the paper's rule)
P_PROX_FLOOR = 17  # a line nearer than this (metric) to a same-family line stops at once
P_MIN_BOUNDARY_LEN = 18  # lines with an end on the domain boundary shorter than this (metric) are discarded
N_PRM = 19
PRM_NAMES = (
    "tan_theta_p",
    "d_p",
    "min_anisotropy",
    "max_step",
    "rk_tol",
    "max_length",
    "max_points",
    "cos_turn",
    "cos_parallel",
    "self_exclusion",
    "grace",
    "d_s",
    "d_accept",
    "seed_stride",
    "min_line_length",
    "midgap",
    "proximity_tolerance",
    "proximity_floor",
    "min_boundary_line_length",
)

# Dormand–Prince 5(4) tableau: stage nodes use rows of _DP_A; the 7th stage is the 5th-order
# solution (FSAL), _DP_E = b5 − b4 gives the embedded error estimate.
_DP_A = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 5, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40, 9.0 / 40, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45, -56.0 / 15, 32.0 / 9, 0.0, 0.0, 0.0],
        [19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0.0, 0.0],
        [9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656, 0.0],
        [35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84],
    ]
)
_DP_E = np.array(
    [
        35.0 / 384 - 5179.0 / 57600,
        0.0,
        500.0 / 1113 - 7571.0 / 16695,
        125.0 / 192 - 393.0 / 640,
        -2187.0 / 6784 + 92097.0 / 339200,
        11.0 / 84 - 187.0 / 2100,
        -1.0 / 40,
    ]
)


@njit_inner
def eigvec_aligned(m11, m12, m22, family, rx, ry):
    """Unit eigenvector of ``family`` (0 major, 1 minor) of M, flipped to agree with (rx, ry)
    (no flip when (rx, ry) = 0). Returns (dx, dy, anisotropy r/t)."""
    t, a, b, r = deviator(m11, m12, m22)
    c, s = major_cos_sin(a, b, r)
    if family == 0:
        dx, dy = c, s
    else:
        dx, dy = -s, c
    if dx * rx + dy * ry < 0.0:
        dx, dy = -dx, -dy
    return dx, dy, r / t


@njit_inline
def aligned_direction(fd, family, x, y, rx, ry, hint):
    """Unit eigenvector of ``family`` at (x, y), flipped to agree with (rx, ry).

    Returns (inside, dx, dy, anisotropy r/t, m11, m12, m22).
    """
    ok, m11, m12, m22 = metric_at(fd, x, y, hint)
    if not ok:
        return False, 0.0, 0.0, 0.0, m11, m12, m22
    dx, dy, aniso = eigvec_aligned(m11, m12, m22, family, rx, ry)
    return True, dx, dy, aniso, m11, m12, m22


@njit_borrowing
def rk_step(fd, family, x, y, dx, dy, h, cos_turn, hint, k, fsal):
    """One Dormand–Prince step of Euclidean length h from (x, y) along the field near (dx, dy).

    ``k`` is a (7, 2) scratch array for the stage directions. ``fsal``: (dx, dy) is already the
    aligned eigenvector at (x, y) (the last stage of the step that ended there: first same as
    last), so the first stage is not evaluated again. Returns
    (status, x5, y5, err, (ex, ey), anisotropy, m11, m12, m22) with status 0 = ok, 1 = a stage
    left the domain, 2 = the field turned more than allowed within the step; ``err`` is the
    Euclidean difference between the 5th- and 4th-order solutions, (ex, ey) the aligned unit
    eigenvector at the new point and m the metric there.
    """
    px, py = x, y
    aniso = 0.0
    m11 = m12 = m22 = 0.0
    ex = ey = 0.0
    for stage in range(7):
        if stage == 0 and fsal:
            k[0, 0] = dx
            k[0, 1] = dy
            continue
        if stage > 0:
            px, py = x, y
            for j in range(stage):
                px += h * _DP_A[stage, j] * k[j, 0]
                py += h * _DP_A[stage, j] * k[j, 1]
        ok, ex, ey, aniso, m11, m12, m22 = aligned_direction(fd, family, px, py, dx, dy, hint)
        if not ok:
            return 1, x, y, 0.0, dx, dy, 0.0, m11, m12, m22
        if ex * dx + ey * dy < cos_turn:
            return 2, x, y, 0.0, dx, dy, 0.0, m11, m12, m22
        k[stage, 0] = ex
        k[stage, 1] = ey
    errx = 0.0
    erry = 0.0
    for j in range(7):
        errx += _DP_E[j] * k[j, 0]
        erry += _DP_E[j] * k[j, 1]
    return 0, px, py, h * np.sqrt(errx * errx + erry * erry), ex, ey, aniso, m11, m12, m22


@njit_inner
def closest_on_segment(m11, m12, m22, px, py, ax, ay, bx, by):
    """Point of segment [a, b] closest to p in the metric M; returns (cx, cy)."""
    ux, uy = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    uu = m11 * ux * ux + 2.0 * m12 * ux * uy + m22 * uy * uy
    if uu <= 0.0:
        return ax, ay
    uw = m11 * ux * wx + m12 * (ux * wy + uy * wx) + m22 * uy * wy
    s = uw / uu
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    return ax + s * ux, ay + s * uy


# Typed constants for arguments of compiled (not inlined) helpers: a bare literal such as -1 makes
# numba compile one more specialisation of the callee (Literal[int](-1)) per distinct value.
NO_LINE = np.int64(-7)  # "no own line" for segment_candidates
NO_ITEM = np.int64(-1)  # "no previous point" for add_item
QUERY_STRETCH = 1.5  # metric balls are searched this much wider: M(p) may overestimate distances


@njit_inner
def pair_distance(m11, m12, m22, q11, q12, q22, wx, wy):
    """Metric length of the Euclidean vector w from p to a point near item q: the trapezoid
    rule on the straight path, ½(|w|_M(p) + |w|_M(q)), M(q) = (q11, q12, q22) (scalars, not the
    item array: an array argument costs two atomic reference-count updates per call). With M(p) alone, distances toward finer
    sizes would be underestimated where the metric grades quickly (seeds wrongly rejected,
    lines wrongly stopped), and toward coarser sizes overestimated."""
    return 0.5 * (metric_norm(m11, m12, m22, wx, wy) + metric_norm(q11, q12, q22, wx, wy))


@njit_inline
def segment_candidates(store, family, px, py, dirx, diry, m11, m12, m22, r, cos_par, line, arc, excl, buf):
    """Collect ids of same-family items within metric distance ``r`` of p (metric M = M(p))
    whose segments may count (helper for queries). Callers add to ``r`` the metric length of a
    segment (the largest step), so that a segment crossing their ball has an end point inside.

    Returns (number of candidate items written to ``buf``, the buffer: a larger one when
    ``buf`` was too small). Filters out removed items, items of the other family, non-parallel
    items, and own-line items within ``excl`` metric arc.
    """
    k = _segment_candidates_once(store, family, px, py, dirx, diry, m11, m12, m22, r, cos_par, line, arc, excl, buf)
    if k < 0:
        buf = np.empty(-2 * k, np.int64)
        k = _segment_candidates_once(store, family, px, py, dirx, diry, m11, m12, m22, r, cos_par, line, arc, excl, buf)
    return k, buf


@njit_borrowing
def _segment_candidates_once(store, family, px, py, dirx, diry, m11, m12, m22, r, cos_par, line, arc, excl, buf):
    """:func:`segment_candidates` into ``buf`` as it is: the number of candidates, or −(the
    number of items in the ball) when ``buf`` cannot hold them (nothing is filtered then)."""
    n = qt_query_ellipse(store.tree, px, py, m11, m12, m22, r, buf)
    if n > len(buf):
        return -n
    return _keep_candidates(store, family, dirx, diry, cos_par, line, arc, excl, buf, n)


@njit_borrowing
def _keep_candidates(store, family, dirx, diry, cos_par, line, arc, excl, buf, n):
    """Keep, in order at the front of ``buf``, the items of ``buf[:n]`` whose segments may
    count (see :func:`segment_candidates`); returns how many."""
    item_line, item_fam, item_arc, item_dir = store.item_line, store.item_fam, store.item_arc, store.item_dir
    k = 0
    for j in range(n):
        q = buf[j]
        if item_line[q] < 0 or item_fam[q] != family:
            continue
        if abs(item_dir[q, 0] * dirx + item_dir[q, 1] * diry) < cos_par:
            continue
        if item_line[q] == line and abs(item_arc[q] - arc) < excl:
            continue
        buf[k] = q
        k += 1
    return k


@njit_inline
def proximity_radius(prm):
    """Metric radius of the proximity test's query: d_p stretched (QUERY_STRETCH), plus the
    longest segment."""
    return QUERY_STRETCH * prm[P_DP] + prm[P_MAX_STEP]


@njit_inline
def proximity_hit(store, family, px, py, dirx, diry, m11, m12, m22, prm, line, arc, buf):
    """Is a same-family line within d_p of p, inside the ±θ_p cone about the normal?

    Distances are metric, with M = M(p); the cone is measured in metric space (for an isotropic
    metric it is the paper's Euclidean cone). Returns (the first item id hit or -1, whether some
    hit is nearer than ``proximity_floor``: then the line stops at once, its proximity tolerance
    notwithstanding, the buffer).
    """
    n, buf = segment_candidates(
        store,
        family,
        px,
        py,
        dirx,
        diry,
        m11,
        m12,
        m22,
        proximity_radius(prm),
        prm[P_COS_PAR],
        line,
        arc,
        prm[P_SELF_EXCL],
        buf,
    )
    first, hard = _proximity_among(store, px, py, dirx, diry, m11, m12, m22, prm, line, arc, buf, n)
    return first, hard, buf


@njit_inline
def proximity_hit_in_ball(store, family, px, py, dirx, diry, m11, m12, m22, prm, line, arc, buf, n_ball):
    """:func:`proximity_hit` on the items of the ball of radius :func:`proximity_radius` about p
    (metric M = M(p)) that ``buf[:n_ball]`` already holds, in the query's order (the crossing
    test's query, engine.nocross.step_crosses): the same result without a second traversal."""
    n = _keep_candidates(store, family, dirx, diry, prm[P_COS_PAR], line, arc, prm[P_SELF_EXCL], buf, n_ball)
    first, hard = _proximity_among(store, px, py, dirx, diry, m11, m12, m22, prm, line, arc, buf, n)
    return first, hard, buf


@njit_borrowing
def _proximity_among(store, px, py, dirx, diry, m11, m12, m22, prm, line, arc, buf, n):
    """The test of :func:`proximity_hit` on its candidates ``buf[:n]``: (first item hit or −1,
    nearer than the floor). Returns no array: its arguments are borrowed (engine._jit)."""
    dp = prm[P_DP]
    floor = min(prm[P_PROX_FLOOR], dp)
    tolerant = prm[P_PROX_TOL] > 0.0 and floor > 0.0  # look on for a hit nearer than the floor
    excl = prm[P_SELF_EXCL]
    item_xy, item_back, item_line, item_arc, item_m = (
        store.tree.item_xy,
        store.item_back,
        store.item_line,
        store.item_arc,
        store.item_m,
    )
    nx, ny = -diry, dirx
    lt = np.sqrt(max(m11 * dirx * dirx + 2.0 * m12 * dirx * diry + m22 * diry * diry, 0.0))
    ln = np.sqrt(max(m11 * nx * nx + 2.0 * m12 * nx * ny + m22 * ny * ny, 0.0))
    tan_t = prm[P_TAN_THETA]
    first = -1
    for j in range(n):
        q = buf[j]
        qx, qy = item_xy[q, 0], item_xy[q, 1]
        cx, cy = qx, qy
        bq = item_back[q]
        if bq >= 0 and item_line[bq] >= 0 and not (item_line[bq] == line and abs(item_arc[bq] - arc) < excl):
            cx, cy = closest_on_segment(m11, m12, m22, px, py, item_xy[bq, 0], item_xy[bq, 1], qx, qy)
        wx, wy = cx - px, cy - py
        d = pair_distance(m11, m12, m22, item_m[q, 0], item_m[q, 1], item_m[q, 2], wx, wy)
        if d >= dp:
            continue
        wt = lt * (wx * dirx + wy * diry)
        wn = ln * (wx * nx + wy * ny)
        if abs(wt) <= tan_t * abs(wn) or d < 0.25 * dp:
            if first < 0:
                first = q
            if d < floor or not tolerant:
                return first, d < floor
    return first, False


@njit_inline
def side_distances(store, family, px, py, dirx, diry, m11, m12, m22, dmax, margin, cos_par, buf):
    """Metric distances from p to the nearest same-family line on each side of the normal.

    Returns (d_plus, d_minus, d_min, buffer): along +n = (−diry, dirx), along −n, and overall,
    each capped at ``dmax``. Only parallel-ish segments count; ``margin`` is the metric length of
    the longest segment.
    """
    n, buf = segment_candidates(
        store, family, px, py, dirx, diry, m11, m12, m22, QUERY_STRETCH * dmax + margin, cos_par, NO_LINE, 0.0, 0.0, buf
    )
    item_xy, item_back, item_line, item_m = store.tree.item_xy, store.item_back, store.item_line, store.item_m
    nx, ny = -diry, dirx
    dplus = dmax
    dminus = dmax
    for j in range(n):
        q = buf[j]
        qx, qy = item_xy[q, 0], item_xy[q, 1]
        cx, cy = qx, qy
        bq = item_back[q]
        if bq >= 0 and item_line[bq] >= 0:
            cx, cy = closest_on_segment(m11, m12, m22, px, py, item_xy[bq, 0], item_xy[bq, 1], qx, qy)
        wx, wy = cx - px, cy - py
        d = pair_distance(m11, m12, m22, item_m[q, 0], item_m[q, 1], item_m[q, 2], wx, wy)
        if wx * nx + wy * ny >= 0.0:
            if d < dplus:
                dplus = d
        elif d < dminus:
            dminus = d
    return dplus, dminus, min(dplus, dminus), buf


@njit_borrowing
def _any_line_within_once(store, family, px, py, dirx, diry, m11, m12, m22, dist, margin, cos_par, buf):
    """Is some parallel-ish same-family line closer than ``dist`` (metric, M = M(p)) to p?

    ``margin``: the metric length of the longest segment. Returns 1 (yes), 0 (no) or -1 (grow
    ``buf`` and ask again). Stops at the first hit: the ball is searched leaf by leaf, nearest
    first (:func:`engine.spatial.qt_query_ellipse_leaves`), so a covered point costs a few items
    instead of the whole ball (most seed candidates and probes are covered).
    """
    tree, item_line, item_fam, item_arc, item_dir, item_back, item_m = store
    item_xy = tree.item_xy
    top = -1
    r = QUERY_STRETCH * dist + margin
    while top != 0:
        n, top = qt_query_ellipse_leaves(tree, top, px, py, m11, m12, m22, r, buf)
        if n > len(buf):
            return -1
        for j in range(n):
            q = buf[j]
            if item_line[q] < 0 or item_fam[q] != family:
                continue
            if abs(item_dir[q, 0] * dirx + item_dir[q, 1] * diry) < cos_par:
                continue
            qx, qy = item_xy[q, 0], item_xy[q, 1]
            if pair_distance(m11, m12, m22, item_m[q, 0], item_m[q, 1], item_m[q, 2], qx - px, qy - py) < dist:
                return 1
            bq = item_back[q]
            if bq >= 0 and item_line[bq] >= 0:
                cx, cy = closest_on_segment(m11, m12, m22, px, py, item_xy[bq, 0], item_xy[bq, 1], qx, qy)
                if pair_distance(m11, m12, m22, item_m[q, 0], item_m[q, 1], item_m[q, 2], cx - px, cy - py) < dist:
                    return 1
    return 0


@njit_inline
def any_line_within(store, family, px, py, dirx, diry, m11, m12, m22, dist, margin, cos_par, buf):
    """(1 if some parallel-ish same-family line is closer than ``dist`` to p else 0, the buffer).

    The leaf-by-leaf search (:func:`_any_line_within_once`) cannot resume a leaf whose items
    overflowed ``buf``, so it starts over with a buffer twice as large: the only such loop.
    """
    while True:
        r = _any_line_within_once(store, family, px, py, dirx, diry, m11, m12, m22, dist, margin, cos_par, buf)
        if r >= 0:
            return r, buf
        buf = np.empty(2 * len(buf), np.int64)


@njit_borrowing
def _boundary_point(fd, x, y, dx, dy, h, hint):
    """Last inside point on the segment (x, y) + s·(dx, dy), s ∈ [0, h], by bisection."""
    lo, hi = 0.0, h
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok, _, _, _ = metric_at_cold(fd, x + mid * dx, y + mid * dy, hint)
        if ok:
            lo = mid
        else:
            hi = mid
    return x + lo * dx, y + lo * dy, lo


@njit_borrowing
def add_item(store, x, y, line, family, arc, dx, dy, back, m11, m12, m22):
    """Insert one accepted line point (with the metric there) into the quadtree and the item
    arrays; returns its id."""
    tree, item_line, item_fam, item_arc, item_dir, item_back, item_m = store
    q = qt_insert(tree, x, y)
    if q < 0:
        return -1
    item_line[q] = line
    item_fam[q] = family
    item_arc[q] = arc
    item_dir[q, 0] = dx
    item_dir[q, 1] = dy
    item_back[q] = back
    item_m[q, 0] = m11
    item_m[q, 1] = m12
    item_m[q, 2] = m22
    return q


@njit_borrowing
def _truncate(store, keep_last, n_added, first_new):
    """Remove the items added after ``keep_last`` (they stay in the tree, marked removed)."""
    item_line = store.item_line
    for q in range(keep_last + 1, first_new + n_added):
        item_line[q] = -1
    return keep_last + 1 - first_new


@njit_inner
def integrate_half(fd, family, store, start_item, x, y, dx, dy, arc_sign, line, prm, grace, buf, hint):
    """Integrate one half-line from item ``start_item`` at (x, y) along ±(dx, dy).

    Accepted points are appended to the store (item ids are consecutive from the current item
    count). ``arc_sign`` is +1 for the first half (arc grows) and −1 for the second. ``grace`` > 0
    (metric arc) disables the anisotropy stop near a degenerate point (separatrices start where
    r/t = 0). Proximity: with ``proximity_tolerance`` L > 0 a line that comes within d_p of a
    same-family line goes on; if it is still too close L units later, or comes nearer than
    ``proximity_floor``, it is cut back to where it first came too close (paper §5: lines stop
    only if they stay close), otherwise it continues.
    Returns (number of points added, stop reason, buffer) — the buffer may have been grown.
    """
    item_line, item_arc = store.item_line, store.item_arc
    first_new = store.tree.counts[1]
    min_aniso = prm[P_MIN_ANISO]
    max_step = prm[P_MAX_STEP]
    tol = prm[P_TOL]
    max_len = prm[P_MAX_LEN]
    max_pts = int(prm[P_MAX_PTS])
    cos_turn = prm[P_COS_TURN]
    prox_tol = prm[P_PROX_TOL]
    r_prox = proximity_radius(prm)
    kbuf = np.empty((7, 2))
    ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
    if not ok:
        return 0, STOP_DOMAIN, buf
    size_t = 1.0 / max(metric_norm(m11, m12, m22, dx, dy), 1e-300)  # Euclidean size along the line
    h = 0.25 * max_step * size_t
    arc = 0.0
    back = start_item
    sx, sy = x, y
    n_added = 0
    trigger = -1  # item where the line first came too close (-1: not close)
    trigger_arc = 0.0
    stop = STOP_LENGTH
    cut = True  # a natural end: cut back to ``trigger`` if the line is still too close
    fsal = False  # the first step evaluates its first stage (a separatrix's start direction is given)
    while True:
        if n_added >= max_pts or arc >= max_len:
            stop = STOP_LENGTH
            break
        size_t = 1.0 / max(metric_norm(m11, m12, m22, dx, dy), 1e-300)
        h = min(h, max_step * size_t)
        h_min = 1e-6 * size_t
        status, nx_, ny_, err, ndx, ndy, aniso, n11, n12, n22 = rk_step(
            fd, family, x, y, dx, dy, h, cos_turn, hint, kbuf, fsal
        )
        if status == 1:
            if h > 0.02 * size_t:
                h *= 0.5
                continue
            stop = STOP_DOMAIN
            if trigger < 0:
                bx, by, s = _boundary_point(fd, x, y, dx, dy, 4.0 * h, hint)
                if s > 1e-3 * size_t:
                    q = add_item(
                        store, bx, by, line, family, arc_sign * (arc + s / size_t), dx, dy, back, m11, m12, m22
                    )
                    if q >= 0:
                        n_added += 1
            break
        if status == 2:
            if h > 1e-3 * size_t:
                h *= 0.25
                continue
            stop = STOP_DIRECTION
            break
        enorm = err / (tol * size_t)
        if enorm > 1.0:
            h *= max(0.2, 0.9 * enorm**-0.2)
            if h < h_min:
                stop = STOP_STEP
                break
            continue
        # accept (rk_step evaluated the direction and metric at the new point: FSAL)
        sx_, sy_ = nx_ - x, ny_ - y
        dl = 0.5 * (metric_norm(m11, m12, m22, sx_, sy_) + metric_norm(n11, n12, n22, sx_, sy_))
        arc += dl
        q = add_item(store, nx_, ny_, line, family, arc_sign * arc, ndx, ndy, back, n11, n12, n22)
        if q < 0:
            stop, cut = STOP_STORE_FULL, False  # the store is full
            break
        n_added += 1
        # a step through a same-family segment ends the line before it (issue 15 §3)
        # one query of the tree for the crossing test and the proximity test below, when the
        # crossing test's ball (step + longest segment, stretched) fits in the proximity one's
        r_cross = QUERY_STRETCH * (dl + max_step)
        shared = r_cross <= r_prox
        crossed, n_ball, buf = step_crosses(
            store, family, back, q, n11, n12, n22, r_cross, r_prox if shared else r_cross, buf
        )
        if crossed == 1:
            stop = STOP_PROXIMITY
            if trigger < 0:
                trigger = max(back, first_new - 1)
            break
        back = q
        x, y, dx, dy = nx_, ny_, ndx, ndy
        fsal = True  # (dx, dy) is the aligned eigenvector at the new (x, y)
        m11, m12, m22 = n11, n12, n22
        if aniso < min_aniso and arc >= grace:
            stop = STOP_ANISOTROPY
            break
        # closing a loop: back near the seed after a long way round
        if arc > 4.0 and metric_norm(m11, m12, m22, sx - x, sy - y) < 0.5 * max_step:
            stop, cut = STOP_LOOP, False
            break
        if shared:  # (x, y) is item q's point and m its metric: the ball step_crosses collected
            hit, hard, buf = proximity_hit_in_ball(
                store, family, x, y, dx, dy, m11, m12, m22, prm, line, arc_sign * arc, buf, n_ball
            )
        else:
            hit, hard, buf = proximity_hit(store, family, x, y, dx, dy, m11, m12, m22, prm, line, arc_sign * arc, buf)
        if hit >= 0:
            if item_line[hit] == line and abs(item_arc[hit]) < 2.0:
                stop, cut = STOP_LOOP, False
                break
            if trigger < 0:
                trigger = q
                trigger_arc = arc
            if hard or arc - trigger_arc >= prox_tol:
                break  # nearer than the floor, or too close for prox_tol units: cut back below
        else:
            trigger = -1
        if enorm > 0.0:
            h *= min(4.0, 0.9 * enorm**-0.2)
        else:
            h *= 4.0
    if cut and trigger >= 0:
        return _truncate(store, np.int64(trigger), np.int64(n_added), first_new), STOP_PROXIMITY, buf
    return n_added, stop, buf
