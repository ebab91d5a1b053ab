"""Isotropic regions: closed rings bounding the region where the anisotropy r/t < τ.

Part of :mod:`engine.topology` (see its docstring for the conventions and the products)."""

import numpy as np

from ..eigen import anisotropy
from ..errors import ParameterError
from .background import background_for
from .common import DEFAULT_MIN_ANISOTROPY
from .curves import _bisect_edges, _chain_directed, _crossings, _linear_crossing, _unique_edges


# ----------------------------------------------------------------------------------------------
# isotropic regions
# ----------------------------------------------------------------------------------------------
def _aniso_crossing_exact(t0, t1, tau, log):
    """Parameter s where the anisotropy of the linear interpolation of tensors t0→t1 is τ.

    With linear interpolation r/t = τ ⟺ a² + b² − τ² t² = 0 (a quadratic in s); with log-Euclidean
    interpolation of log-tensors, r/t = tanh(r_L) so a_L² + b_L² − atanh(τ)² = 0. The node at
    s = 0 is the isotropic one (q < 0).
    """

    def abt(t):
        return 0.5 * (t[:, 0] - t[:, 2]), t[:, 1], 0.5 * (t[:, 0] + t[:, 2])

    a0, b0, c0 = abt(t0)
    a1, b1, c1 = abt(t1)
    da, db, dc = a1 - a0, b1 - b0, c1 - c0
    if log:
        k2 = np.arctanh(min(tau, 1 - 1e-15)) ** 2
        A = da * da + db * db
        B = 2 * (a0 * da + b0 * db)
        C = a0 * a0 + b0 * b0 - k2
    else:
        k2 = tau * tau
        A = da * da + db * db - k2 * dc * dc
        B = 2 * (a0 * da + b0 * db - k2 * c0 * dc)
        C = a0 * a0 + b0 * b0 - k2 * c0 * c0
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(np.maximum(B * B - 4 * A * C, 0.0))
        q = -0.5 * (B + np.where(B >= 0, disc, -disc))
        r1 = q / A
        r2 = C / q
    lin = np.abs(A) <= 1e-14 * (np.abs(B) + np.abs(C))
    with np.errstate(invalid="ignore", divide="ignore"):
        rl = -C / B
    cand = np.stack([r1, r2], 1)
    inside = (cand >= -1e-12) & (cand <= 1 + 1e-12) & np.isfinite(cand)
    pick = np.where(inside[:, 0], cand[:, 0], np.where(inside[:, 1], cand[:, 1], np.nan))
    s = np.where(lin, rl, pick)
    fallback = ~np.isfinite(s)
    return np.clip(np.where(fallback, 0.5, s), 0.0, 1.0)


def _drop_collinear(pts, offsets):
    """Remove the straight-through vertices of closed rings (last = first), e.g. along the domain
    boundary; returns new (pts, offsets)."""
    out_pts = []
    out_off = [0]
    for g in range(len(offsets) - 1):
        ring = pts[offsets[g] : offsets[g + 1]]
        core = ring[:-1]
        if len(core) > 3:
            prev = np.roll(core, 1, axis=0)
            nxt = np.roll(core, -1, axis=0)
            d1 = core - prev
            d2 = nxt - core
            cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
            dot = (d1 * d2).sum(1)
            straight = (np.abs(cross) <= 1e-12 * np.hypot(*d1.T) * np.hypot(*d2.T)) & (dot > 0)
            if straight.all():
                straight[0] = False
            core = core[~straight]
        ring = np.concatenate([core, core[:1]])
        out_pts.append(ring)
        out_off.append(out_off[-1] + len(ring))
    if not out_pts:
        return np.zeros((0, 2)), np.zeros(1, np.int64)
    return np.concatenate(out_pts), np.array(out_off, np.int64)


def ring_areas(points, offsets):
    """Signed areas (G,) of closed rings, last point = first (shoelace; counter-clockwise > 0)."""
    p = np.asarray(points, dtype=np.float64)
    off = np.asarray(offsets, dtype=np.int64)
    if len(off) < 2:
        return np.zeros(0)
    cross = np.zeros(len(p))
    if len(p) > 1:
        cross[:-1] = p[:-1, 0] * p[1:, 1] - p[1:, 0] * p[:-1, 1]
    cross[off[1:] - 1] = 0.0  # no term from a ring's last point to the next ring
    csum = np.concatenate([[0.0], np.cumsum(cross)])
    return 0.5 * (csum[off[1:]] - csum[off[:-1]])


def _boundary_edges(bg):
    """Directed boundary edges (k, 2) (CCW, domain on the left): edges without a neighbour."""
    t, k = np.nonzero(bg.neighbours < 0)
    tri = bg.triangles
    return np.stack([tri[t, (k + 1) % 3], tri[t, (k + 2) % 3]], axis=1)


def isotropic_regions(field, tau=DEFAULT_MIN_ANISOTROPY, background=None, refine=True):
    """Polygons of the region where (λ1 − λ2)/(λ1 + λ2) < τ: (points, offsets, area share).

    Background triangles are clipped by the node anisotropies (strictly below τ is inside); the
    region's boundary is made of iso-segments and of the inside parts of the domain boundary,
    chained into closed rings (outer counter-clockwise, holes clockwise). Iso-crossings are
    exact for piecewise-linear tensors (P1 and grid edges) and refined by bisection on the field
    otherwise. The area share is Σ signed ring areas / domain area.
    """
    tau = float(tau)
    if not (0.0 < tau < 1.0):
        raise ParameterError(f"min_anisotropy (τ) must lie in (0, 1), got {tau!r}")
    bg = background if background is not None else background_for(field)
    n_nodes = len(bg.nodes)
    f = bg.anisotropy - tau
    neg = f < 0
    if not neg.any():
        return np.zeros((0, 2)), np.zeros(1, np.int64), 0.0
    ids, pairs = _crossings(bg, np.ones(len(bg.triangles), bool), f)
    bnd = _boundary_edges(bg)
    bneg0, bneg1 = neg[bnd[:, 0]], neg[bnd[:, 1]]
    # keys: nodes 0..n-1, crossed edges n + edge index
    m = len(ids)
    bmix = bneg0 != bneg1
    allp = np.concatenate([pairs[:, 0], pairs[:, 1], bnd[bmix]])
    edge_id, edges = _unique_edges(allp, n_nodes) if len(allp) else (np.zeros(0, np.int64), np.zeros((0, 2), np.int64))
    e_in, e_out = edge_id[:m], edge_id[m : 2 * m]
    e_b = edge_id[2 * m :]
    # iso-segments go from the leaving crossing to the entering one (region on the left)
    seg_a = [n_nodes + e_out]
    seg_b = [n_nodes + e_in]
    both = bneg0 & bneg1
    seg_a.append(bnd[both, 0])
    seg_b.append(bnd[both, 1])
    bm = bnd[bmix]
    into = neg[bm[:, 0]]  # negative start: node -> crossing; else crossing -> node
    seg_a.append(np.where(into, bm[:, 0], n_nodes + e_b))
    seg_b.append(np.where(into, n_nodes + e_b, bm[:, 1]))
    seg_a = np.ascontiguousarray(np.concatenate(seg_a).astype(np.int64))
    seg_b = np.ascontiguousarray(np.concatenate(seg_b).astype(np.int64))
    # positions of keys
    key_xy = np.zeros((n_nodes + len(edges), 2))
    key_xy[:n_nodes] = bg.nodes
    if len(edges):
        i0, i1 = edges[:, 0], edges[:, 1]
        flip = ~neg[i0]  # orient from the isotropic (negative) end
        a_node = np.where(flip, i1, i0)
        b_node = np.where(flip, i0, i1)
        p0, p1 = bg.nodes[a_node], bg.nodes[b_node]
        if bg.kind in ("p1", "grid"):
            sp = _aniso_crossing_exact(bg.tensors[a_node], bg.tensors[b_node], tau, bg.log)
        else:
            sp = _linear_crossing(f[a_node], f[b_node])
            if refine:

                def g(pts):
                    return anisotropy(field.metric(pts)) - tau

                sp = _bisect_edges(g, p0, p1, np.zeros(len(sp)), np.ones(len(sp)), iterations=50)
        key_xy[n_nodes:] = p0 + sp[:, None] * (p1 - p0)
    order = np.empty(2 * len(seg_a) + 2, np.int64)
    offsets = np.empty(len(seg_a) + 2, np.int64)
    nr, w = _chain_directed(seg_a, seg_b, len(key_xy), order, offsets)
    keys = order[:w]
    offsets = offsets[: nr + 1].copy()
    pts = key_xy[keys]
    pts, offsets = _drop_collinear(pts, offsets)
    share = float(ring_areas(pts, offsets).sum() / bg.area) if bg.area > 0 else 0.0
    return np.ascontiguousarray(pts), offsets, min(max(share, 0.0), 1.0)
