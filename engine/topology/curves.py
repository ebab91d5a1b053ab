"""Contouring on the background, and degenerate curves (where the deviator vanishes along a curve).

Part of :mod:`engine.topology` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import grown, njit, searchsorted_left
from .background import background_for


# ==============================================================================================
# contouring on the background
# ==============================================================================================
def _edge_key(i, j, n):
    lo = np.minimum(i, j)
    hi = np.maximum(i, j)
    return lo.astype(np.int64) * n + hi


def _linear_crossing(v0, v1):
    """Parameter s ∈ [0, 1] where the linear interpolation of v0 (< 0) and v1 (≥ 0) vanishes."""
    with np.errstate(invalid="ignore", divide="ignore"):
        s = v0 / (v0 - v1)
    return np.clip(np.where(np.isfinite(s), s, 0.5), 0.0, 1.0)


def _bisect_edges(func, p0, p1, s_lo, s_hi, iterations=60):
    """Refine the zero of func(points) (n,) on segments p0→p1 between parameters s_lo, s_hi.

    The sign of func at s_lo is taken as the "low" sign; returns the final parameters.
    """
    lo = np.array(s_lo, dtype=np.float64)
    hi = np.array(s_hi, dtype=np.float64)
    flo = func(p0 + lo[:, None] * (p1 - p0))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        fm = func(p0 + mid[:, None] * (p1 - p0))
        same = (fm < 0) == (flo < 0)
        lo = np.where(same, mid, lo)
        flo = np.where(same, fm, flo)
        hi = np.where(same, hi, mid)
        if np.all(hi - lo <= 1e-15):
            break
    return 0.5 * (lo + hi)


@njit
def _chain_undirected(seg_a, seg_b, n_keys, out_order, out_offsets, out_closed):
    """Chain segments (key a, key b) into polylines; every key joins at most 2 segments.

    Writes the key sequence of each polyline to ``out_order`` and its bounds to ``out_offsets``;
    open chains first start at keys of degree 1. Returns (number of chains, number of keys written).
    """
    m = seg_a.shape[0]
    deg = np.zeros(n_keys, np.int64)
    inc = np.full((n_keys, 2), -1, np.int64)
    for s in range(m):
        for k in (seg_a[s], seg_b[s]):
            if deg[k] < 2:
                inc[k, deg[k]] = s
            deg[k] += 1
    used = np.zeros(m, np.bool_)
    nchain = 0
    w = 0
    out_offsets[0] = 0
    for phase in range(2):
        for start in range(n_keys):
            if phase == 0 and deg[start] != 1:
                continue
            if deg[start] == 0:
                continue
            # any unused segment at this key?
            s0 = -1
            for q in range(2):
                s = inc[start, q]
                if s >= 0 and not used[s]:
                    s0 = s
                    break
            if s0 < 0:
                continue
            key = start
            out_order[w] = key
            w += 1
            s = s0
            while s >= 0:
                used[s] = True
                key = seg_b[s] if seg_a[s] == key else seg_a[s]
                out_order[w] = key
                w += 1
                nxt = -1
                for q in range(2):
                    c = inc[key, q]
                    if c >= 0 and not used[c]:
                        nxt = c
                        break
                s = nxt
            out_closed[nchain] = key == start
            nchain += 1
            out_offsets[nchain] = w
    return nchain, w


@njit
def _chain_directed(seg_a, seg_b, n_keys, out_order, out_offsets):
    """Chain directed segments a→b into closed rings (each key starts exactly one segment)."""
    m = seg_a.shape[0]
    start_of = np.full(n_keys, -1, np.int64)
    for s in range(m):
        start_of[seg_a[s]] = s
    used = np.zeros(m, np.bool_)
    nring = 0
    w = 0
    out_offsets[0] = 0
    for s0 in range(m):
        if used[s0]:
            continue
        s = s0
        first = seg_a[s0]
        out_order[w] = first
        w += 1
        while s >= 0 and not used[s]:
            used[s] = True
            out_order[w] = seg_b[s]
            w += 1
            if seg_b[s] == first:
                break
            s = start_of[seg_b[s]]
        nring += 1
        out_offsets[nring] = w
    return nring, w


def _crossings(bg, tris_mask, values):
    """Triangles of ``tris_mask`` with a sign change of node ``values`` (negative = value < 0).

    Returns (triangle ids, (m, 2, 2) node pairs of the two crossed edges, oriented so that the
    first edge is where the CCW boundary walk enters the negative part and the second where it
    leaves it).
    """
    tri = np.ascontiguousarray(bg.triangles, np.int64)
    ids = np.empty(len(tri), np.int64)
    pairs = np.empty((len(tri), 2, 2), np.int64)
    m = _crossings_kernel(tri, np.ascontiguousarray(tris_mask, np.bool_), np.ascontiguousarray(values), ids, pairs)
    return ids[:m].copy(), pairs[:m].copy()


@njit
def _crossings_kernel(tri, mask, values, ids, pairs):
    """:func:`_crossings` triangle by triangle: edge e goes from corner e to corner e + 1 (CCW);
    the entering edge is the first with a positive start and a negative end, the leaving edge
    the first with a negative start and a positive end. Returns the number of triangles."""
    m = 0
    for t in range(tri.shape[0]):
        if not mask[t]:
            continue
        n0, n1, n2 = values[tri[t, 0]] < 0, values[tri[t, 1]] < 0, values[tri[t, 2]] < 0
        cnt = int(n0) + int(n1) + int(n2)
        if cnt != 1 and cnt != 2:
            continue
        neg = (n0, n1, n2)
        e_in = -1
        e_out = -1
        for e in range(3):
            a, b = neg[e], neg[(e + 1) % 3]
            if e_in < 0 and not a and b:
                e_in = e
            if e_out < 0 and a and not b:
                e_out = e
        ids[m] = t
        pairs[m, 0, 0] = tri[t, e_in]
        pairs[m, 0, 1] = tri[t, (e_in + 1) % 3]
        pairs[m, 1, 0] = tri[t, e_out]
        pairs[m, 1, 1] = tri[t, (e_out + 1) % 3]
        m += 1
    return m


def _unique_edges(pairs_flat, n_nodes):
    """Unique undirected edges among node pairs (k, 2): (edge index per row, (E, 2) lo/hi nodes)."""
    key = _edge_key(pairs_flat[:, 0], pairs_flat[:, 1], n_nodes)
    uk, inv = np.unique(key, return_inverse=True)
    lo, hi = uk // n_nodes, uk % n_nodes
    return inv, np.stack([lo, hi], axis=1)


# ----------------------------------------------------------------------------------------------
# degenerate curves
# ----------------------------------------------------------------------------------------------
def _canonical_direction(u):
    """Unit directions (n, 2) with the sign fixed (u_x > 0, or u_x = 0 and u_y > 0), so that the
    sign of a projection, and so the side a zero node counts on, is the same in every triangle."""
    flip = (u[:, 0] < 0) | ((u[:, 0] == 0) & (u[:, 1] < 0))
    return np.where(flip[:, None], -u, u)


@njit
def _line_degenerate_kernel(nd, tris, neigh, collinear_tol, min_dev, mask, u):
    """Per triangle: are its three dimensionless deviators ``nd`` on one line through 0?

    Writes ``mask`` and the canonical unit direction ``u`` of that line (from the largest node
    deviator). A triangle with two isotropic nodes is trivially "collinear"; its isotropic edge
    is part of a curve (Eq. 13's diagonal) only if the triangle across it has non-zero deviators
    on the same line (otherwise it is the rim of an isotropic *area*, reported by
    isotropic_regions, or an isotropic stretch of the domain boundary).
    """
    T = tris.shape[0]
    for t in range(T):
        mask[t] = False
        u[t, 0] = 0.0
        u[t, 1] = 0.0
        best = -1.0
        kb = 0
        nzero = 0
        kn = 0
        for k in range(3):
            i = tris[t, k]
            r = np.sqrt(nd[i, 0] * nd[i, 0] + nd[i, 1] * nd[i, 1])
            if r > best:
                best = r
                kb = k
            if r <= min_dev:
                nzero += 1
            else:
                kn = k
        if best <= min_dev:
            continue
        ib = tris[t, kb]
        ux, uy = nd[ib, 0] / best, nd[ib, 1] / best
        if ux < 0.0 or (ux == 0.0 and uy < 0.0):
            ux, uy = -ux, -uy
        ok = True
        for k in range(3):
            i = tris[t, k]
            if abs(-uy * nd[i, 0] + ux * nd[i, 1]) > collinear_tol * best:
                ok = False
        if not ok:
            continue
        if nzero == 2:
            nb = neigh[t, kn]  # across the edge opposite the non-zero corner
            if nb < 0:
                continue  # an isotropic stretch of the domain boundary
            else:
                # the deviator must keep the same line on the other side too (a curve), else
                # the isotropic edge is the rim of an isotropic area or a sliver of one
                other = False
                for k in range(3):
                    i = tris[nb, k]
                    r = np.sqrt(nd[i, 0] * nd[i, 0] + nd[i, 1] * nd[i, 1])
                    if r > min_dev:
                        if abs(-uy * nd[i, 0] + ux * nd[i, 1]) > collinear_tol * r:
                            ok = False
                        other = True
                if not (ok and other):
                    continue
        mask[t] = True
        u[t, 0] = ux
        u[t, 1] = uy


def _line_degenerate_triangles(bg, collinear_tol=1e-9, min_dev=1e-12):
    """Triangles whose three (dimensionless) deviators lie on one line through 0 (b ≡ 0-like).

    Returns (mask (T,), projection direction (T, 2) unit). Such triangles hold no isolated zero
    (the 2×2 system is singular) but the deviator may vanish along a curve across them.
    """
    nd = np.ascontiguousarray(bg.dev / bg.dev_scale[:, None])
    mask = np.empty(len(bg.triangles), np.bool_)
    u = np.empty((len(bg.triangles), 2))
    _line_degenerate_kernel(nd, bg.triangles, bg.neighbours, collinear_tol, min_dev, mask, u)
    return mask, u


def degenerate_curves(field, background=None, refine=True):
    """Polylines where the deviator vanishes along a curve: (points (Q, 2), offsets (C+1,)).

    On line-degenerate triangles (see :func:`_line_degenerate_triangles`) the projection
    s = (a, b)·u changes sign across the curve; its zero is contoured triangle by triangle, the
    segments joined through shared edges, and every vertex refined by bisection on the exact
    field along its background edge (exact already for P1 fields, where s is linear on edges).
    """
    bg = background if background is not None else background_for(field)
    mask, u = _line_degenerate_triangles(bg)
    if not mask.any():
        return np.zeros((0, 2)), np.zeros(1, np.int64)
    # projections at nodes, per triangle (the sign convention may differ between triangles; the
    # zero on a shared edge does not depend on it)
    n_nodes = len(bg.nodes)
    tri = bg.triangles[mask]
    s = (bg.dev[tri] * u[mask][:, None, :]).sum(axis=2) / bg.dev_scale[tri]
    neg = s < 0
    cnt = neg.sum(axis=1)
    mixed = (cnt == 1) | (cnt == 2)
    tri, s, neg = tri[mixed], s[mixed], neg[mixed]
    if len(tri) == 0:
        return np.zeros((0, 2)), np.zeros(1, np.int64)
    crossed = np.stack([neg[:, e] != neg[:, (e + 1) % 3] for e in range(3)], axis=1)  # (m, 3)
    ea = np.argmax(crossed, axis=1)
    eb = 2 - np.argmax(crossed[:, ::-1], axis=1)
    r = np.arange(len(tri))
    pairs = np.concatenate(
        [np.stack([tri[r, ea], tri[r, (ea + 1) % 3]], 1), np.stack([tri[r, eb], tri[r, (eb + 1) % 3]], 1)]
    )
    edge_id, edges = _unique_edges(pairs, n_nodes)
    seg_a, seg_b = edge_id[: len(tri)], edge_id[len(tri) :]
    # crossing position on each unique edge, from node projections along the edge's own direction
    i0, i1 = edges[:, 0], edges[:, 1]
    nd = bg.dev / bg.dev_scale[:, None]
    ref = np.where((np.hypot(*nd[i0].T) >= np.hypot(*nd[i1].T))[:, None], nd[i0], nd[i1])
    ue = _canonical_direction(ref / np.hypot(*ref.T)[:, None])
    v0 = (bg.dev[i0] * ue).sum(1)  # the raw deviator is linear along the edge (P1)
    v1 = (bg.dev[i1] * ue).sum(1)
    flip = v0 >= 0  # orient each edge from its negative end
    a_node = np.where(flip, i1, i0)
    b_node = np.where(flip, i0, i1)
    va = np.where(flip, v1, v0)
    vb = np.where(flip, v0, v1)
    sp = _linear_crossing(va, vb)
    p0, p1 = bg.nodes[a_node], bg.nodes[b_node]
    if refine and not bg.linear_deviator:

        def proj(pts, ue=ue):
            m = field.metric(pts)
            return 0.5 * (m[:, 0] - m[:, 2]) * ue[:, 0] + m[:, 1] * ue[:, 1]

        sp = _bisect_edges(proj, p0, p1, np.zeros(len(sp)), np.ones(len(sp)))
    pts = p0 + sp[:, None] * (p1 - p0)
    order = np.empty(2 * len(seg_a) + 2, np.int64)
    offsets = np.empty(len(seg_a) + 2, np.int64)
    closed = np.empty(len(seg_a) + 1, np.bool_)
    nch, w = _chain_undirected(
        np.ascontiguousarray(seg_a), np.ascontiguousarray(seg_b), len(edges), order, offsets, closed
    )
    pts, offs = _drop_repeats(pts[order[:w]], offsets[: nch + 1])
    if refine and not bg.linear_deviator and not bg.log:
        pts = _join_crossings(field, pts, offs)
    return pts, offs


MAX_JOIN_POINTS = 200_000
TURN_COS = 0.866  # cos 30°: a branch whose arms are within 30° of straight does not turn back


def _join_crossings(field, pts, offsets):
    """Join two degenerate curves where they cross (Eq. 13 at (3.5, 4.5)).

    Contouring a saddle of s (the deviator projected on its line) triangle by triangle cuts an
    X into two branches that turn back before the crossing: a V over a ^ with a gap of up to a
    background cell. Candidates are pairs of curve vertices on different branches (not within
    3 vertices of each other along a chain) closer than 1.5 × their adjacent segments; where
    :func:`_saddle` finds that the branches' arms meet at a point X near them where s vanishes,
    the branches cross there, and both vertices move to X. Returns the new points.
    """
    n = len(pts)
    if n < 4 or n > MAX_JOIN_POINTS:
        return pts
    line = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    seg = np.hypot(*np.diff(pts, axis=0).T)
    seg = np.where(line[1:] == line[:-1], seg, 0.0)
    adj = np.zeros(n)
    adj[1:] = seg
    adj[:-1] = np.maximum(adj[:-1], seg)
    best = _close_pairs(pts, line, 1.5 * adj)
    if not best:
        return pts
    out = pts.copy()
    moved = set()
    joined = []
    for i, j, dij in best:
        if i in moved or j in moved:
            continue
        mid = 0.5 * (pts[i] + pts[j])
        if any(np.hypot(*(mid - x)) <= 3.0 * r for x, r in joined):
            continue  # the same crossing, seen from another pair
        p = _saddle(field, pts, offsets, line, i, j, dij)
        if p is not None:
            out[i] = p
            out[j] = p
            for k in (i, j):  # and its neighbours stay: one join per crossing
                moved.update(
                    range(offsets[line[k]], offsets[line[k] + 1])[
                        max(0, k - offsets[line[k]] - 2) : k - offsets[line[k]] + 3
                    ]
                )
            joined.append((p, dij))
    return out


def _close_pairs(pts, line, reach):
    """Candidate pairs of :func:`_join_crossings`: vertices i < j with 0 < |p_i − p_j| <
    min(reach_i, reach_j), not within 3 vertices of each other on one chain. A list of
    (i, j, distance), nearest first; ties in the order of a scan of square cells of side
    max(reach) (cells by first vertex, then i, then the 3 × 3 neighbour cells, then j)."""
    cell = max(float(reach.max()), 1e-300)
    key2 = np.floor(pts / cell).astype(np.int64)
    k0 = key2.min(axis=0) - 1
    width = int(key2[:, 1].max() - k0[1] + 2)
    keys = (key2[:, 0] - k0[0]) * width + (key2[:, 1] - k0[1])
    order = np.argsort(keys, kind="stable")
    cells, start = np.unique(keys[order], return_index=True)
    start = np.append(start, len(pts)).astype(np.int64)
    pi, pj, po, pd = _close_pairs_kernel(pts, line, reach, keys, order, cells, start, width)
    _, first = np.unique(keys, return_index=True)  # each cell's first vertex
    rank = np.empty(len(cells), np.int64)
    rank[np.argsort(first)] = np.arange(len(cells))
    scan = rank[np.searchsorted(cells, keys)]  # the cell's place in the scan, per vertex
    srt = np.lexsort((pj, po, pi, scan[pi], pd))
    return [(int(pi[k]), int(pj[k]), float(pd[k])) for k in srt]


@njit
def _close_pairs_kernel(pts, line, reach, keys, order, cells, start, width):
    """(i, j, neighbour-cell number 0..8, distance) of the pairs :func:`_close_pairs` keeps;
    vertices sorted by cell in ``order``, cell keys ``cells`` (sorted) starting at ``start``."""
    cap = 64
    pi = np.empty(cap, np.int64)
    pj = np.empty(cap, np.int64)
    po = np.empty(cap, np.int64)
    pd = np.empty(cap)
    m = 0
    for i in range(pts.shape[0]):
        o = -1
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                o += 1
                nk = keys[i] + dx * width + dy
                c = searchsorted_left(cells, nk)
                if c == cells.shape[0] or cells[c] != nk:
                    continue
                for q in range(start[c], start[c + 1]):
                    j = order[q]
                    if j <= i or (line[j] == line[i] and j - i <= 3):
                        continue
                    d = np.hypot(pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1])
                    if not (d > 0.0 and d < min(reach[i], reach[j])):
                        continue
                    if m == cap:
                        cap *= 2
                        pi, pj, po, pd = grown(pi, m, cap), grown(pj, m, cap), grown(po, m, cap), grown(pd, m, cap)
                    pi[m], pj[m], po[m], pd[m] = i, j, o, d
                    m += 1
    return pi[:m], pj[:m], po[:m], pd[:m]


def _arm_lines(pts, lo, hi, i, dij):
    """The two arms of a curve at its vertex i (chain pts[lo:hi]) as lines (point, unit
    direction): through the vertices first 1 and 3 × dij away along the chain on each side."""
    arms = []
    for step in (-1, 1):
        got = []
        k = i
        while lo <= k + step < hi and len(got) < 2:
            k += step
            d = np.hypot(*(pts[k] - pts[i]))
            if d >= (1.0 if not got else 3.0) * dij:
                got.append(pts[k])
        if len(got) == 2 and np.hypot(*(got[1] - got[0])) > 0:
            arms.append((got[0], (got[1] - got[0]) / np.hypot(*(got[1] - got[0]))))
    return arms


def _saddle(field, pts, offsets, line, i, j, dij, tol=0.02, ring=32):
    """Where the branches through vertices i and j of the curves cross, or None.

    The four arms (two per branch, :func:`_arm_lines`) are extended as straight lines; X is the
    point nearest to all four (least squares). The branches cross there if X is within 1.5 dij
    of the two vertices' midpoint, and s (the deviator projected on its line) vanishes at X:
    |s(X)| ≤ tol × the largest |s| on a circle of radius dij around X. (Two branches that turn
    back with a real gap between them have the same asymptotes, but s at their centre does not
    vanish.) No derivatives: Eq. 13's curves cross at kinks of h1 and h2.
    """
    arms = []
    for k in (i, j):
        c = line[k]
        two = _arm_lines(pts, offsets[c], offsets[c + 1], k, dij)
        if len(two) != 2 or two[0][1] @ two[1][1] < -TURN_COS:
            return None  # a branch that does not turn back here (or ends)
        arms += two
    A = np.zeros((2, 2))
    rhs = np.zeros(2)
    for p, d in arms:
        nrm = np.array([-d[1], d[0]])
        A += np.outer(nrm, nrm)
        rhs += nrm * (nrm @ p)
    if abs(np.linalg.det(A)) < 0.1:  # of 4 unit normals: the arms are not all parallel
        return None
    x = np.linalg.solve(A, rhs)
    mid = 0.5 * (pts[i] + pts[j])
    resid = [abs(np.array([-d[1], d[0]]) @ (x - p)) for p, d in arms]
    if not (np.hypot(*(x - mid)) <= 1.5 * dij and max(resid) <= 0.5 * dij):
        return None  # the four arms do not meet near the two vertices
    ang = 2 * np.pi * np.arange(ring) / ring
    q = np.concatenate([x[None], x + dij * np.stack([np.cos(ang), np.sin(ang)], axis=1)])
    m = field.metric(q)
    a, b = 0.5 * (m[:, 0] - m[:, 2]), m[:, 1]
    k = int(np.argmax(np.hypot(a[1:], b[1:]))) + 1
    r = np.hypot(a[k], b[k])
    if not (np.isfinite(r) and r > 0):
        return None
    s = (a * a[k] + b * b[k]) / r
    if not (np.isfinite(s).all() and abs(s[0]) <= tol * np.abs(s[1:]).max()):
        return None
    return x


def _drop_repeats(pts, offsets):
    """Remove consecutive repeated points inside each polyline (crossings at a node that is exactly
    on the curve appear once per edge of the node)."""
    if len(pts) < 2:
        return np.ascontiguousarray(pts), np.asarray(offsets, np.int64).copy()
    same = np.zeros(len(pts), bool)
    same[1:] = (pts[1:] == pts[:-1]).all(axis=1)
    same[offsets[:-1]] = False  # a chain's first point is never a repeat
    line = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    keep = ~same
    counts = np.bincount(line[keep], minlength=len(offsets) - 1)
    new_off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return np.ascontiguousarray(pts[keep]), new_off
