"""2-D Delaunay triangulation of a point set (numba).

:func:`delaunay` triangulates the convex hull of n distinct points (units: those of the input)
and returns counter-clockwise triangles (indices into the input). Method:

- **Bowyer–Watson** incremental insertion: the triangles whose open circumdisk contains the new
  point (the *cavity*, found by a flood from the triangle that contains the point) are removed
  and the star-shaped hole is re-filled by joining the point to the cavity boundary.
- **Ghost triangles** instead of a finite super-triangle: every hull edge (a, b) carries a
  triangle (b, a, ∞) whose "circumdisk" is the open outer half-plane of the edge plus the open
  edge itself (Shewchuk's convention). The triangulation is a closed sphere at every step, so
  the result covers exactly the convex hull (a finite super-triangle can leave hull edges out).
- **Exact predicates**: orientation and in-circle tests are evaluated in float64 with
  Shewchuk's a-priori error bounds, and exactly (floating-point expansions, Shewchuk 1997) when
  the float result is not certain. Degenerate inputs are therefore handled consistently:
  cocircular points (regular grids) give one of their Delaunay triangulations, with no
  overlaps, holes or zero-area triangles; points exactly on a hull edge split it.
- **Insertion order** along a Hilbert curve (spatially coherent: each point is located by a
  short *visibility walk* from the last triangle made; the walk picks its first edge
  pseudo-randomly, which guarantees termination, and falls back to a scan if it runs long).

Everything is deterministic: the same points in the same order give the same triangles.
Expected cost O(n log n) (the sort) + O(n) insertion work for well-spread points.
"""

import numpy as np

from ._jit import njit, njit_inner

_EPS = 2.0**-53  # half an ulp of 1: the unit roundoff of float64
_SPLITTER = 2.0**27 + 1.0
_CCW_BOUND = (3.0 + 16.0 * _EPS) * _EPS
_ICC_BOUND = (10.0 + 96.0 * _EPS) * _EPS
_WORK = 2048  # float64 scratch for the exact in-circle expansions (needs 1460)

STATUS_OK = 0
STATUS_FEW = 1
STATUS_COLLINEAR = 2
STATUS_LOST = 3  # a point found no triangle (a bug): never expected


class DelaunayError(ValueError):
    """The points have no 2-D triangulation (fewer than 3 points, or all on one line)."""


# ----------------------------------------------------------------------------------------------
# exact arithmetic (Shewchuk, "Adaptive precision floating-point arithmetic and fast robust
# geometric predicates", 1997): an expansion is a sum of non-overlapping float64 components,
# smallest first; its sign is the sign of its last (largest) component.
# ----------------------------------------------------------------------------------------------
@njit_inner
def _two_sum(a, b):
    x = a + b
    bv = x - a
    av = x - bv
    return x, (a - av) + (b - bv)


@njit_inner
def _fast_two_sum(a, b):
    x = a + b
    return x, b - (x - a)


@njit_inner
def _two_diff(a, b):
    x = a - b
    bv = a - x
    av = x + bv
    return x, (a - av) + (bv - b)


@njit_inner
def _split(a):
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


@njit_inner
def _two_product(a, b):
    x = a * b
    ahi, alo = _split(a)
    bhi, blo = _split(b)
    err = x - ahi * bhi - alo * bhi - ahi * blo
    return x, alo * blo - err


@njit_inner
def _two_two_diff(a1, a0, b1, b0, out):
    """out[0:4] ← (a1 + a0) − (b1 + b0) exactly (4 components, smallest first)."""
    i, x0 = _two_diff(a0, b0)
    j, z0 = _two_sum(a1, i)
    i, x1 = _two_diff(z0, b1)
    x3, x2 = _two_sum(j, i)
    out[0], out[1], out[2], out[3] = x0, x1, x2, x3


@njit_inner
def _expansion_sum(elen, e, flen, f, h):
    """h ← e + f (Shewchuk's fast_expansion_sum_zeroelim); returns the length of h (≥ 1)."""
    ei, fi, hi = 0, 0, 0
    enow, fnow = e[0], f[0]
    if (fnow > enow) == (fnow > -enow):
        q = enow
        ei += 1
        if ei < elen:
            enow = e[ei]
    else:
        q = fnow
        fi += 1
        if fi < flen:
            fnow = f[fi]
    if ei < elen and fi < flen:
        if (fnow > enow) == (fnow > -enow):
            q, hh = _fast_two_sum(enow, q)
            ei += 1
            if ei < elen:
                enow = e[ei]
        else:
            q, hh = _fast_two_sum(fnow, q)
            fi += 1
            if fi < flen:
                fnow = f[fi]
        if hh != 0.0:
            h[hi] = hh
            hi += 1
        while ei < elen and fi < flen:
            if (fnow > enow) == (fnow > -enow):
                q, hh = _two_sum(q, enow)
                ei += 1
                if ei < elen:
                    enow = e[ei]
            else:
                q, hh = _two_sum(q, fnow)
                fi += 1
                if fi < flen:
                    fnow = f[fi]
            if hh != 0.0:
                h[hi] = hh
                hi += 1
    while ei < elen:
        q, hh = _two_sum(q, enow)
        ei += 1
        if ei < elen:
            enow = e[ei]
        if hh != 0.0:
            h[hi] = hh
            hi += 1
    while fi < flen:
        q, hh = _two_sum(q, fnow)
        fi += 1
        if fi < flen:
            fnow = f[fi]
        if hh != 0.0:
            h[hi] = hh
            hi += 1
    if q != 0.0 or hi == 0:
        h[hi] = q
        hi += 1
    return hi


@njit_inner
def _expansion_scale(elen, e, b, h):
    """h ← e · b (Shewchuk's scale_expansion_zeroelim); returns the length of h (≥ 1)."""
    q, hh = _two_product(e[0], b)
    hi = 0
    if hh != 0.0:
        h[hi] = hh
        hi += 1
    for k in range(1, elen):
        p1, p0 = _two_product(e[k], b)
        s, hh = _two_sum(q, p0)
        if hh != 0.0:
            h[hi] = hh
            hi += 1
        q, hh = _fast_two_sum(p1, s)
        if hh != 0.0:
            h[hi] = hh
            hi += 1
    if q != 0.0 or hi == 0:
        h[hi] = q
        hi += 1
    return hi


@njit_inner
def _cross_terms(ax, ay, bx, by, out):
    """out[0:4] ← ax·by − bx·ay exactly."""
    p1, p0 = _two_product(ax, by)
    q1, q0 = _two_product(bx, ay)
    _two_two_diff(p1, p0, q1, q0, out)


@njit_inner
def _orient_exact(ax, ay, bx, by, cx, cy, w):
    """Exact sign of the orientation determinant (Shewchuk's orient2dexact); w: scratch ≥ 36."""
    _cross_terms(ax, ay, bx, by, w[0:4])
    _cross_terms(bx, by, cx, cy, w[4:8])
    _cross_terms(cx, cy, ax, ay, w[8:12])
    n = _expansion_sum(4, w[0:4], 4, w[4:8], w[12:20])
    n = _expansion_sum(n, w[12:20], 4, w[8:12], w[20:32])
    return w[20 + n - 1]


@njit_inner
def orient(ax, ay, bx, by, cx, cy, w):
    """> 0 if a, b, c turn counter-clockwise, < 0 clockwise, 0 if collinear (exact sign)."""
    left = (ax - cx) * (by - cy)
    right = (ay - cy) * (bx - cx)
    det = left - right
    bound = _CCW_BOUND * (abs(left) + abs(right))
    if det > bound or -det > bound:
        return det
    return _orient_exact(ax, ay, bx, by, cx, cy, w)


@njit_inner
def _lifted_term(sub, slen, px, py, sign, w, out):
    """out ← sign · (px² + py²) · sub, as px·(px·sub) + py·(py·sub); returns its length."""
    nx = _expansion_scale(slen, sub, px, w[0:24])
    nx = _expansion_scale(nx, w[0:24], sign * px, w[24:72])
    ny = _expansion_scale(slen, sub, py, w[72:96])
    ny = _expansion_scale(ny, w[72:96], sign * py, w[96:144])
    return _expansion_sum(nx, w[24:72], ny, w[96:144], out)


@njit_inner
def _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy, w):
    """Exact sign of the in-circle determinant (Shewchuk's incircleexact); w: scratch ≥ 1460."""
    ab, bc, cd, da, ac, bd = w[0:4], w[4:8], w[8:12], w[12:16], w[16:20], w[20:24]
    _cross_terms(ax, ay, bx, by, ab)
    _cross_terms(bx, by, cx, cy, bc)
    _cross_terms(cx, cy, dx, dy, cd)
    _cross_terms(dx, dy, ax, ay, da)
    _cross_terms(ax, ay, cx, cy, ac)
    _cross_terms(bx, by, dx, dy, bd)
    t8 = w[24:32]
    cda, dab, abc, bcd = w[32:44], w[44:56], w[56:68], w[68:80]
    n = _expansion_sum(4, cd, 4, da, t8)
    ncda = _expansion_sum(n, t8, 4, ac, cda)
    n = _expansion_sum(4, da, 4, ab, t8)
    ndab = _expansion_sum(n, t8, 4, bd, dab)
    for k in range(4):
        bd[k] = -bd[k]
        ac[k] = -ac[k]
    n = _expansion_sum(4, ab, 4, bc, t8)
    nabc = _expansion_sum(n, t8, 4, ac, abc)
    n = _expansion_sum(4, bc, 4, cd, t8)
    nbcd = _expansion_sum(n, t8, 4, bd, bcd)
    scratch = w[80:224]
    adet, bdet, cdet, ddet = w[224:320], w[320:416], w[416:512], w[512:608]
    na = _lifted_term(bcd, nbcd, ax, ay, 1.0, scratch, adet)
    nb = _lifted_term(cda, ncda, bx, by, -1.0, scratch, bdet)
    nc = _lifted_term(dab, ndab, cx, cy, 1.0, scratch, cdet)
    nd = _lifted_term(abc, nabc, dx, dy, -1.0, scratch, ddet)
    abdet, cddet, deter = w[608:800], w[800:992], w[992:1376]
    nab = _expansion_sum(na, adet, nb, bdet, abdet)
    ncd = _expansion_sum(nc, cdet, nd, ddet, cddet)
    n = _expansion_sum(nab, abdet, ncd, cddet, deter)
    return deter[n - 1]


@njit_inner
def incircle(ax, ay, bx, by, cx, cy, dx, dy, w):
    """> 0 if d is inside the circle through the counter-clockwise a, b, c; 0 on it (exact sign)."""
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    bc1, bc2 = bdx * cdy, cdx * bdy
    ca1, ca2 = cdx * ady, adx * cdy
    ab1, ab2 = adx * bdy, bdx * ady
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    det = alift * (bc1 - bc2) + blift * (ca1 - ca2) + clift * (ab1 - ab2)
    permanent = (abs(bc1) + abs(bc2)) * alift + (abs(ca1) + abs(ca2)) * blift + (abs(ab1) + abs(ab2)) * clift
    bound = _ICC_BOUND * permanent
    if det > bound or -det > bound:
        return det
    return _incircle_exact(ax, ay, bx, by, cx, cy, dx, dy, w)


@njit
def orient_many(a, b, c):
    """Exact orientation signs (-1, 0, 1) of the rows of (m, 2) arrays a, b, c (for tests)."""
    w = np.empty(_WORK)
    out = np.empty(a.shape[0], np.int64)
    for k in range(a.shape[0]):
        d = orient(a[k, 0], a[k, 1], b[k, 0], b[k, 1], c[k, 0], c[k, 1], w)
        out[k] = 1 if d > 0 else (-1 if d < 0 else 0)
    return out


@njit
def incircle_many(a, b, c, d):
    """Exact in-circle signs (-1, 0, 1) of the rows of (m, 2) arrays (for tests)."""
    w = np.empty(_WORK)
    out = np.empty(a.shape[0], np.int64)
    for k in range(a.shape[0]):
        s = incircle(a[k, 0], a[k, 1], b[k, 0], b[k, 1], c[k, 0], c[k, 1], d[k, 0], d[k, 1], w)
        out[k] = 1 if s > 0 else (-1 if s < 0 else 0)
    return out


# ----------------------------------------------------------------------------------------------
# the triangulation: tv[t] = 3 vertices (counter-clockwise; the ghost vertex is n), tn[t, i] =
# the triangle across the edge opposite tv[t, i]
# ----------------------------------------------------------------------------------------------
@njit_inner
def _strictly_between(pts, a, b, p):
    """p strictly inside segment ab, for p on the line ab."""
    k = 0 if pts[a, 0] != pts[b, 0] else 1
    lo, hi = min(pts[a, k], pts[b, k]), max(pts[a, k], pts[b, k])
    return lo < pts[p, k] < hi


@njit_inner
def _in_disk(pts, tv, t, p, ghost, w):
    """Is point p in the open circumdisk of triangle t (for a ghost: outer half-plane + edge)?"""
    a, b, c = tv[t, 0], tv[t, 1], tv[t, 2]
    if a == ghost or b == ghost or c == ghost:
        # the solid edge (x, y) follows the ghost vertex in counter-clockwise order
        if a == ghost:
            x, y = b, c
        elif b == ghost:
            x, y = c, a
        else:
            x, y = a, b
        s = orient(pts[x, 0], pts[x, 1], pts[y, 0], pts[y, 1], pts[p, 0], pts[p, 1], w)
        return s > 0 or (s == 0 and _strictly_between(pts, x, y, p))
    return incircle(pts[a, 0], pts[a, 1], pts[b, 0], pts[b, 1], pts[c, 0], pts[c, 1], pts[p, 0], pts[p, 1], w) > 0


@njit_inner
def _locate(pts, tv, tn, alive, n_slots, start, p, ghost, seed, w):
    """A triangle whose circumdisk contains p: visibility walk from the real triangle ``start``.

    Crossing an edge that has p strictly on its far side; stops in the triangle that contains p
    or in the ghost beyond the hull edge that p sees. The first edge tried rotates with a
    pseudo-random ``seed`` (returned updated). A walk longer than the number of slots scans.
    """
    t = start
    steps = 0
    while steps <= n_slots:
        if tv[t, 0] == ghost or tv[t, 1] == ghost or tv[t, 2] == ghost:
            return t, seed
        seed = (seed * 1103515245 + 12345) & 0x7FFFFFFF
        first = (seed >> 16) % 3
        moved = False
        for k in range(3):
            i = (first + k) % 3
            a, b = tv[t, (i + 1) % 3], tv[t, (i + 2) % 3]
            if orient(pts[a, 0], pts[a, 1], pts[b, 0], pts[b, 1], pts[p, 0], pts[p, 1], w) < 0:
                t = tn[t, i]
                moved = True
                break
        if not moved:
            return t, seed
        steps += 1
    for t in range(n_slots):
        if alive[t] and _in_disk(pts, tv, t, p, ghost, w):
            return t, seed
    return -1, seed


@njit_inner
def _dig_cavity(pts, tv, tn, t0, p, ghost, stamp, out_stamp, cavity, edges, w):
    """Flood the triangles whose circumdisk contains p from t0; returns (cavity size, boundary size).

    cavity[:m] gets the triangles; edges[:k] rows (u, v, outer triangle, its edge index) for
    each cavity boundary edge u → v (counter-clockwise as seen from p).
    """
    stamp[t0] = p
    cavity[0] = t0
    m, top, k = 1, 0, 0
    while top < m:
        t = cavity[top]
        top += 1
        for i in range(3):
            s = tn[t, i]
            if stamp[s] == p:
                continue
            if out_stamp[s] != p:
                if _in_disk(pts, tv, s, p, ghost, w):
                    stamp[s] = p
                    cavity[m] = s
                    m += 1
                    continue
                out_stamp[s] = p
            j = 0
            while tn[s, j] != t:
                j += 1
            edges[k, 0] = tv[t, (i + 1) % 3]
            edges[k, 1] = tv[t, (i + 2) % 3]
            edges[k, 2] = s
            edges[k, 3] = j
            k += 1
    return m, k


@njit_inner
def _fill_cavity(tv, tn, alive, free, n_free, cavity, m, edges, k, p, ghost, fan_u, fan_v):
    """Replace the m cavity triangles by the k triangles (u, v, p); returns (n_free, a real one)."""
    for c in range(m):
        alive[cavity[c]] = False
        free[n_free] = cavity[c]
        n_free += 1
    real = -1
    for e in range(k):
        n_free -= 1
        t = free[n_free]
        alive[t] = True
        u, v, s, j = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        tv[t, 0], tv[t, 1], tv[t, 2] = u, v, p
        tn[t, 2] = s
        tn[s, j] = t
        fan_u[u] = t
        fan_v[v] = t
        if u != ghost and v != ghost:
            real = t
    for e in range(k):
        t = tn[edges[e, 2], edges[e, 3]]
        tn[t, 0] = fan_u[tv[t, 1]]  # across (v, p): the new triangle that starts at v
        tn[t, 1] = fan_v[tv[t, 0]]  # across (p, u): the new triangle that ends at u
    return n_free, real


@njit_inner
def _first_triangle(pts, order, tv, tn, alive, ghost, w):
    """The first real triangle (order[0], order[1], first point off their line) and its 3 ghosts.

    Returns the position in ``order`` of the third point, or -1 if all points are collinear.
    """
    a, b = order[0], order[1]
    third = -1
    s = 0.0
    for q in range(2, order.shape[0]):
        c = order[q]
        s = orient(pts[a, 0], pts[a, 1], pts[b, 0], pts[b, 1], pts[c, 0], pts[c, 1], w)
        if s != 0:
            third = q
            break
    if third < 0:
        return -1
    c = order[third]
    if s < 0:
        a, b = b, a
    tv[0, 0], tv[0, 1], tv[0, 2] = a, b, c
    for i in range(3):  # ghost i is across the edge opposite tv[0, i]
        x, y = tv[0, (i + 1) % 3], tv[0, (i + 2) % 3]
        tv[1 + i, 0], tv[1 + i, 1], tv[1 + i, 2] = y, x, ghost
    for t in range(4):  # neighbours by matching reversed edges
        alive[t] = True
        for i in range(3):
            x, y = tv[t, (i + 1) % 3], tv[t, (i + 2) % 3]
            for s2 in range(4):
                for j in range(3):
                    if tv[s2, (j + 1) % 3] == y and tv[s2, (j + 2) % 3] == x:
                        tn[t, i] = s2
    return third


@njit
def _triangulate(pts, order, tv, tn, alive):
    """Insert the points in ``order``; returns (status, number of slots used)."""
    n = pts.shape[0]
    ghost = n
    n_slots = tv.shape[0]
    w = np.empty(_WORK)
    third = _first_triangle(pts, order, tv, tn, alive, ghost, w)
    if third < 0:
        return STATUS_COLLINEAR, 0
    free = np.empty(n_slots, np.int64)
    n_free = 0
    for t in range(n_slots - 1, 3, -1):  # lowest slots are used first
        free[n_free] = t
        n_free += 1
    stamp = np.full(n_slots, -1, np.int64)
    out_stamp = np.full(n_slots, -1, np.int64)
    cavity = np.empty(n_slots, np.int64)
    edges = np.empty((n_slots, 4), np.int64)
    fan_u = np.empty(n + 1, np.int64)
    fan_v = np.empty(n + 1, np.int64)
    last, seed = 0, 12345
    for q in range(2, order.shape[0]):
        if q == third:
            continue
        p = order[q]
        t0, seed = _locate(pts, tv, tn, alive, n_slots, last, p, ghost, seed, w)
        if t0 < 0:
            return STATUS_LOST, 0
        m, k = _dig_cavity(pts, tv, tn, t0, p, ghost, stamp, out_stamp, cavity, edges, w)
        n_free, last = _fill_cavity(tv, tn, alive, free, n_free, cavity, m, edges, k, p, ghost, fan_u, fan_v)
    return STATUS_OK, n_slots - n_free


def hilbert_order(points, bits=16):
    """Indices sorting (n, 2) points along a Hilbert curve over their bounding box (stable)."""
    p = np.asarray(points, np.float64)
    lo = p.min(axis=0)
    ext = p.max(axis=0) - lo
    scale = np.where(ext > 0, (2**bits - 1) / np.where(ext > 0, ext, 1.0), 0.0)
    q = np.floor((p - lo) * scale).astype(np.int64)
    x, y = q[:, 0].copy(), q[:, 1].copy()
    d = np.zeros(len(p), np.int64)
    full = 2**bits - 1
    s = 1 << (bits - 1)
    while s > 0:
        rx = (x & s) > 0
        ry = (y & s) > 0
        d += s * s * ((3 * rx) ^ ry)
        # rotate the quadrant so that the curve's sub-square starts at its origin
        flip = ~ry & rx
        x = np.where(flip, full - x, x)
        y = np.where(flip, full - y, y)
        swap = ~ry
        x, y = np.where(swap, y, x), np.where(swap, x, y)
        s >>= 1
    return np.argsort(d, kind="stable")


def nearly_collinear(points, rtol=1e-12):
    """True if every point is within rtol·L of the line through two extreme points (L: their
    distance): collinear up to the rounding of the coordinates."""
    p = np.asarray(points, np.float64)
    p = p - p.mean(axis=0)
    a = p[np.argmax(np.abs(p).sum(axis=1))]
    b = p[np.argmax(((p - a) ** 2).sum(axis=1))]
    d = b - a
    length = np.hypot(d[0], d[1])
    if length == 0:
        return True
    distance = np.abs(d[0] * (p[:, 1] - a[1]) - d[1] * (p[:, 0] - a[0])) / length
    return bool(distance.max() <= rtol * length)


def delaunay(points):
    """Delaunay triangles (m, 3) int64, counter-clockwise, of n distinct 2-D points (n, 2).

    The triangles cover the convex hull exactly (m = 2n − 2 − h, h = points on the hull
    boundary, including those inside hull edges); rows are rotated to start at their smallest
    index and sorted. Raises :class:`DelaunayError` for fewer than 3 points or collinear ones
    (exactly, or within 1e-12 of their extent: :func:`nearly_collinear`).
    Duplicate points are not allowed (merge them first, e.g. with np.unique).
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"delaunay: points must be (n, 2), got shape {pts.shape}")
    n = len(pts)
    if n < 3:
        raise DelaunayError(f"fewer than 3 distinct points ({n})")
    if not np.isfinite(pts).all():
        raise ValueError("delaunay: points must be finite")
    key = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    if (key[1:] == key[:-1]).all(axis=1).any():
        raise ValueError("delaunay: duplicate points (merge them first)")
    if nearly_collinear(pts):
        raise DelaunayError("all points are collinear")
    order = hilbert_order(pts)
    n_slots = 2 * n + 8
    tv = np.zeros((n_slots, 3), np.int64)
    tn = np.zeros((n_slots, 3), np.int64)
    alive = np.zeros(n_slots, np.bool_)
    status, _ = _triangulate(pts, order, tv, tn, alive)
    if status == STATUS_COLLINEAR:
        raise DelaunayError("all points are collinear")
    if status != STATUS_OK:
        raise RuntimeError(f"delaunay: internal error (status {status})")
    tris = tv[alive]
    tris = tris[(tris < n).all(axis=1)]
    shift = np.argmin(tris, axis=1)
    rows = np.arange(len(tris))[:, None]
    tris = tris[rows, (shift[:, None] + np.arange(3)) % 3]
    return np.ascontiguousarray(tris[np.lexsort((tris[:, 2], tris[:, 1], tris[:, 0]))])
