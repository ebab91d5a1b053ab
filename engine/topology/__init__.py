"""Topology of a 2-D metric: degenerate points and separatrices, degenerate curves, isotropic regions.

Everything is computed on the metric's *deviator* (paper Eqs. 6-8): for M = [[m11, m12], [m12, m22]],
t = (m11 + m22)/2, a = (m11 − m22)/2, b = m12. The metric is isotropic (degenerate) where
a = b = 0; its anisotropy is r/t = (λ1 − λ2)/(λ1 + λ2) with r = √(a² + b²). All positions and
lengths here are Euclidean; angles are radians unless a name says degrees.

The work is done on a *background triangulation* (:class:`Background`) whose node values are
exact samples of the field:

- P1 fields: the field's own mesh (the deviator is linear in every triangle, so the location of a
  degenerate point is an exact 2×2 linear solve; with log-Euclidean interpolation the deviator of
  log M is linear instead, with the same zeros and eigenvectors);
- grid fields: the grid nodes, each cell split in two triangles for contouring; degenerate points
  are the exact zeros of the bilinear deviator in each cell (a quadratic solve);
- analytic fields (and any other :class:`~engine.fields.MetricField`): a rectilinear grid graded
  by the local sizes along x and y (:func:`graded_background`), whose triangle candidates are
  refined by Newton's method on the exact field.

Products (the ``.npz`` arrays of issue 4 §3, see :func:`compute_topology`):

- ``degenerate_points`` float64 (K, 2), ``degenerate_kind`` int8 (K,) 0 = wedge (δ > 0, Poincaré
  index +½), 1 = trisector (δ < 0, index −½), where δ = a_x b_y − a_y b_x;
  ``degenerate_delta`` float64 (K,) δ normalised to [−1, 1] (δ / ½(|∇a|² + |∇b|²)),
  ``degenerate_unstable`` int8 (K,) 1 where |normalised δ| < ``unstable_tol`` (near a
  higher-order point: a slight perturbation can create or remove points);
  ``degenerate_isolation`` float64 (K,) metric distance to the nearest other degenerate point
  (capped at 4; ≪ 1 in the clusters of noise); ``degenerate_in_isotropic`` int8 (K,) 1 when
  the point's whole background cell is isotropic; ``degenerate_partner`` int64 (K,) the point
  a wedge/trisector cancels with (closer than ``cancel_distance`` metric units, greedy, closest
  pairs first; −1: none): such pairs are invisible at the pseudo-mesh's scale and not seeded;
- ``separatrix_seeds`` float64 (S, 5) rows (x, y, family, dx, dy): one half-line per
  (degenerate point, separatrix ray), leaving the point along the unit direction (dx, dy);
  family 0 = major (tangent to the eigenvector of λ1), 1 = minor; (x, y) is the point moved
  SEED_OFFSET background cells (a 1000th of the local sampling size) along the ray, because the
  eigenvectors are undefined at the point itself; ``separatrix_point`` int64 (S,) its point;
- ``degenerate_curves_points`` (Q, 2) + ``degenerate_curves_offsets`` (C+1,): polylines where
  the deviator vanishes along a curve (fields whose deviator keeps one direction, such as the
  diagonal b ≡ 0 of Eq. 13, where h1(x) = h2(y)); closed curves repeat their first point;
- ``isotropic_regions_points`` (R, 2) + ``isotropic_regions_offsets`` (G+1,): closed rings
  (last point = first) bounding the region where r/t < τ; outer rings counter-clockwise, holes
  clockwise, so the signed ring areas add up to the region's area;
  ``isotropic_area_share`` float64 () the region's share of the domain area.
"""

import time

import numpy as np

from .._jit import grown, njit, njit_inner
from ..errors import ParameterError
from ..io.npz import save_npz
from ..pseudomesh import ENGINE_VERSION
from ..spatial import SpatialIndex, query_box_into
from .background import (  # noqa: F401
    Background,
    _anisotropy_rows,
    _graded_axis,
    _twice_areas,
    background_for,
    graded_background,
    grid_neighbours,
)

# the whole package's names, as when it was one module (engine.topology.X)
from .common import (  # noqa: F401
    DEFAULT_CANCEL_DISTANCE,
    DEFAULT_CELLS_PER_SIZE,
    DEFAULT_MIN_ANISOTROPY,
    DEFAULT_UNSTABLE_TOL,
    KIND_NAMES,
    MAX_BACKGROUND_CELLS_PER_AXIS,
    SEED_OFFSET,
    TRISECTOR,
    WEDGE,
)
from .curves import (  # noqa: F401
    MAX_JOIN_POINTS,
    TURN_COS,
    _arm_lines,
    _bisect_edges,
    _canonical_direction,
    _chain_directed,
    _chain_undirected,
    _crossings,
    _drop_repeats,
    _edge_key,
    _join_crossings,
    _line_degenerate_kernel,
    _line_degenerate_triangles,
    _linear_crossing,
    _saddle,
    _unique_edges,
    degenerate_curves,
)
from .isotropic import _aniso_crossing_exact, _boundary_edges, _drop_collinear, isotropic_regions, ring_areas  # noqa: F401
from .points import (  # noqa: F401
    _bilinear_eval,
    _deviator_and_jacobian,
    _duplicates,
    _grid_cell_zeros,
    _triangle_zeros,
    locate_degenerate_points,
    refine_newton,
)
from .separatrices import (  # noqa: F401
    _poincare,
    _polish_poly,
    _real_cubic_roots,
    _sep_f_df,
    _separatrix_angles_gradients,
    _separatrix_rows,
    classify,
    poincare_index,
    separatrices,
    separatrix_angles,
)


# ==============================================================================================
# the whole topology
# ==============================================================================================
@njit_inner
def _nearest_in_box(tree, xy, h, k, r, buf):
    """(Euclidean distance / h[k] to the nearest other point within the box of half-side r about
    point k, or inf; the buffer, grown if it was too small)."""
    x, y = xy[k, 0], xy[k, 1]
    n, buf = query_box_into(tree, x - r, y - r, x + r, y + r, buf)
    best = np.inf
    for q in range(n):
        j = buf[q]
        if j != k:
            d = np.sqrt((xy[j, 0] - x) ** 2 + (xy[j, 1] - y) ** 2)
            if d < best:
                best = d
    return best / h[k], buf


#: Half-sides of the boxes :func:`_isolation_kernel` tries before the full reach, in units of
#: the point's size h: the nearest point inside a box closer than its half-side is the true
#: nearest, and noise clusters are dense (the portrait's 115k degenerate points: median
#: isolation 0.033 units). One box of 1 h first, as before 2026-12-25: 0.35 s there; these: 0.09 s.
ISOLATION_BOXES = np.array([0.125, 0.5])


@njit
def _isolation_kernel(tree, xy, h, reach, boxes, out):
    """Euclidean distance to the nearest other point, divided by h, capped at ``reach``.

    Boxes of half-side ``boxes``·h (ascending, then ``reach``·h) are queried in turn until one
    settles the point: its nearest point inside is closer than its half-side, hence the true
    nearest. Small boxes first settle the points of dense sets cheaply."""
    buf = np.empty(64, np.int64)
    for k in range(xy.shape[0]):
        best = np.inf
        for b in range(boxes.shape[0] + 1):
            r = min(boxes[b], reach) if b < boxes.shape[0] else reach
            best, buf = _nearest_in_box(tree, xy, h, k, r * h[k], buf)
            if best <= r:
                break
        out[k] = min(best, reach)


def _point_sizes(field, xy):
    """h = 1/√t (Euclidean) of the metric at each point (isotropic there), finite and > 0."""
    m = field.metric(xy)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = 1.0 / np.sqrt(0.5 * (m[:, 0] + m[:, 2]))
    ok = np.isfinite(h) & (h > 0)
    return np.ascontiguousarray(np.where(ok, h, np.max(h[ok]) if ok.any() else 1.0))


def _point_index(xy):
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    index = SpatialIndex((lo[0], lo[1], hi[0], hi[1]), item_capacity=len(xy) + 1)
    index.insert(xy)
    return index


def point_isolation(field, points, reach=4.0):
    """Metric distance from each degenerate point to the nearest other one (capped at ``reach``).

    Measured in units of the point's own target size h = 1/√t (the metric is isotropic there, so
    this is the metric distance to first order). Points closer than about one unit form clusters
    below the resolution of the pseudo-mesh (the noise of an image metric: a wedge and a trisector
    a fraction of a cell apart, whose indices cancel), and their separatrices are mostly clutter.
    Uses the engine's spatial index.
    """
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return np.zeros(0)
    out = np.empty(len(xy))
    _isolation_kernel(_point_index(xy).tree, xy, _point_sizes(field, xy), float(reach), ISOLATION_BOXES, out)
    return out


CANCEL_BANDS = 8  # distance bands of the pair cancellation (memory: the pairs of one band)


@njit
def _opposite_pairs(tree, xy, h, kind, lo, hi, partner):
    """Pairs (i < j) of opposite kinds, both still free (``partner`` < 0), whose mean metric
    distance d = ½|x_i − x_j|(1/h_i + 1/h_j) lies in [lo, hi), and those distances. Such a pair
    has |x_i − x_j| < 2·hi·h_i h_j/(h_i + h_j) ≤ hi·max(h_i, h_j), so each pair is found once,
    from the end with the larger h, in its box of half-side hi·h."""
    n = xy.shape[0]
    cap = 1024
    pi = np.empty(cap, np.int64)
    pj = np.empty(cap, np.int64)
    pd = np.empty(cap)
    m = 0
    buf = np.empty(64, np.int64)
    for i in range(n):
        if partner[i] >= 0:
            continue
        r = hi * h[i]
        x, y = xy[i, 0], xy[i, 1]
        cnt, buf = query_box_into(tree, x - r, y - r, x + r, y + r, buf)
        for q in range(cnt):
            j = buf[q]
            if kind[j] == kind[i] or partner[j] >= 0 or h[j] > h[i] or (h[j] == h[i] and j <= i):
                continue
            d = 0.5 * np.sqrt((xy[j, 0] - x) ** 2 + (xy[j, 1] - y) ** 2) * (1.0 / h[i] + 1.0 / h[j])
            if d < lo or d >= hi:
                continue
            if m >= cap:
                cap *= 2
                pi, pj, pd = grown(pi, m, cap), grown(pj, m, cap), grown(pd, m, cap)
            pi[m] = min(i, j)
            pj[m] = max(i, j)
            pd[m] = d
            m += 1
    return pi[:m].copy(), pj[:m].copy(), pd[:m].copy()


@njit
def _greedy_match(pi, pj, order, partner):
    """Match pairs in ``order`` (closest first) whose two points are both still free."""
    for q in order:
        i, j = pi[q], pj[q]
        if partner[i] < 0 and partner[j] < 0:
            partner[i] = j
            partner[j] = i


def cancel_pairs(field, points, kinds, distance=DEFAULT_CANCEL_DISTANCE):
    """Topological simplification at the scale of the pseudo-mesh: partner (K,) int64 of each
    degenerate point, −1 for points that are not cancelled.

    A wedge (index +½) and a trisector (index −½) closer than ``distance`` metric units (mean of
    the two points' metric distances, h = 1/√t at each) cancel: seen from one metric unit away,
    where the pseudo-mesh's lines are, the pair has index 0 and the field around it is regular.
    Pairs are matched greedily, closest first (ties in a fixed order), so each point cancels at
    most once; two points of the same kind never cancel (their indices add up). ``distance`` 0
    cancels nothing (the paper's seeding). Deterministic.
    """
    if not (np.isfinite(distance) and distance >= 0):
        raise ParameterError(f"cancel distance must be a number >= 0 (metric units), got {distance!r}")
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    partner = np.full(len(xy), -1, np.int64)
    if len(xy) < 2 or distance == 0:
        return partner
    kinds = np.ascontiguousarray(kinds, dtype=np.int64)
    tree, h = _point_index(xy).tree, _point_sizes(field, xy)
    # Greedy over distance bands, closest band first: every pair of a band is closer than every
    # pair of the next, so this is the greedy over all pairs at once, but it holds one band's
    # pairs at a time, and points matched in a band are not looked at again (in a cluster of
    # noise most are matched in the first, cheapest band: its boxes are the smallest).
    bands = np.linspace(0.0, float(distance), CANCEL_BANDS + 1)
    for lo, hi in zip(bands[:-1], bands[1:]):
        pi, pj, pd = _opposite_pairs(tree, xy, h, kinds, lo, hi, partner)
        order = np.argsort(pd, kind="stable")  # ties keep the (deterministic) order of generation
        _greedy_match(pi, pj, order, partner)
    return partner


def _point_in_isotropic_cell(bg, cell, tau):
    """Per point: every node of its background triangle (or grid cell) is below τ."""
    if len(cell) == 0:
        return np.zeros(0, bool)
    if bg.kind == "grid":
        # cell c = j·(nx−1) + i  -> the two triangles 2 per cell are c and c + ncells
        nc = len(bg.triangles) // 2
        tri = np.concatenate([bg.triangles[cell], bg.triangles[cell + nc]], axis=1)
    else:
        tri = bg.triangles[cell]
    return (bg.anisotropy[tri] < tau).all(axis=1)


def compute_topology(
    field,
    min_anisotropy=DEFAULT_MIN_ANISOTROPY,
    unstable_tol=DEFAULT_UNSTABLE_TOL,
    cells_per_size=DEFAULT_CELLS_PER_SIZE,
    background=None,
    cancel_distance=DEFAULT_CANCEL_DISTANCE,
):
    """All topology products of a field as a dict of npz-ready arrays (see module docstring).

    ``cancel_distance`` (metric units) sets ``degenerate_partner``: see :func:`cancel_pairs`.

    Also returns timings (seconds) under the key ``"timings"`` as a Python dict (not an array);
    :func:`topology_arrays` drops it.
    """
    tau = float(min_anisotropy)
    if not (0.0 < tau < 1.0):
        raise ParameterError(f"min_anisotropy (τ) must lie in (0, 1), got {min_anisotropy!r}")
    if not (unstable_tol >= 0):
        raise ParameterError(f"unstable_tol must be >= 0, got {unstable_tol!r}")
    timings = {}
    t0 = time.perf_counter()
    bg = background if background is not None else background_for(field, cells_per_size)
    timings["background"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    xy, grad, cell = locate_degenerate_points(field, bg)
    timings["locate_points"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    kind, nd, unstable = classify(grad, unstable_tol)
    rows, owner = separatrices(xy, grad)
    if len(rows):
        # start a hair's breadth along the ray: at the point itself the direction is undefined
        rows[:, :2] += (SEED_OFFSET * bg.cell_size[cell[owner]])[:, None] * rows[:, 3:5]
    timings["classify_separatrices"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cpts, coff = degenerate_curves(field, bg)
    timings["degenerate_curves"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ipts, ioff, share = isotropic_regions(field, tau, bg)
    timings["isotropic_regions"] = time.perf_counter() - t0
    in_iso = _point_in_isotropic_cell(bg, cell, tau).astype(np.int8)
    t0 = time.perf_counter()
    isolation = point_isolation(field, xy).astype(np.float64)
    partner = cancel_pairs(field, xy, kind, cancel_distance)
    timings["isolation_and_cancellation"] = time.perf_counter() - t0
    topo = {
        "degenerate_points": xy.astype(np.float64),
        "degenerate_kind": kind.astype(np.int8),
        "degenerate_delta": nd.astype(np.float64),
        "degenerate_unstable": unstable.astype(np.int8),
        "degenerate_in_isotropic": in_iso,
        "degenerate_isolation": isolation,
        "degenerate_partner": partner,
        "cancel_distance": np.array(float(cancel_distance), np.float64),
        "separatrix_seeds": rows.astype(np.float64),
        "separatrix_point": owner.astype(np.int64),
        "degenerate_curves_points": cpts.astype(np.float64),
        "degenerate_curves_offsets": coff.astype(np.int64),
        "isotropic_regions_points": ipts.astype(np.float64),
        "isotropic_regions_offsets": ioff.astype(np.int64),
        "isotropic_area_share": np.array(share, np.float64),
        "isotropic_threshold": np.array(tau, np.float64),
        "timings": timings,
    }
    return topo


def topology_arrays(topo):
    """The npz arrays of a topology dict (drops the Python-only ``timings``)."""
    return {k: v for k, v in topo.items() if isinstance(v, np.ndarray)}


def separatrix_seeds(
    field,
    min_anisotropy=DEFAULT_MIN_ANISOTROPY,
    include_unstable=False,
    unstable_tol=DEFAULT_UNSTABLE_TOL,
    min_isolation=0.0,
    topo=None,
    cancel_distance=DEFAULT_CANCEL_DISTANCE,
):
    """Seeds for the placement: (seed_lines (S, 5) rows (x, y, family, dx, dy), topo arrays dict).

    Every row starts one half-line at a degenerate point along a separatrix direction (unit
    (dx, dy); family 0 major, 1 minor), from SEED_OFFSET background cells along the ray.
    Left out: points flagged unstable (|normalised δ| < unstable_tol) unless
    ``include_unstable``; points whose whole background cell is isotropic (r/t < τ at every
    node: lines cannot leave them); points closer than ``min_isolation`` metric units to another
    degenerate point (see :func:`point_isolation`; 0 keeps them all, as the paper does; 1 drops
    the sub-cell clusters of noise); points cancelled by a partner of the opposite kind closer
    than ``cancel_distance`` metric units (:func:`cancel_pairs`; ``degenerate_partner`` >= 0;
    0 keeps them, as the paper does). ``topo`` is the npz-ready dict of :func:`compute_topology`
    (pass one to reuse it; its own ``cancel_distance`` then applies); the same inputs give the
    same rows, in point order.
    """
    if not (min_isolation >= 0):
        raise ParameterError(f"min_isolation must be >= 0, got {min_isolation!r}")
    if topo is None:
        topo = compute_topology(
            field, min_anisotropy=min_anisotropy, unstable_tol=unstable_tol, cancel_distance=cancel_distance
        )
    rows = topo["separatrix_seeds"]
    owner = topo["separatrix_point"]
    keep = topo["degenerate_in_isotropic"][owner] == 0
    if "degenerate_partner" in topo:
        keep &= topo["degenerate_partner"][owner] < 0
    if not include_unstable:
        keep &= topo["degenerate_unstable"][owner] == 0
    if min_isolation > 0:
        keep &= topo["degenerate_isolation"][owner] >= min_isolation
    return np.ascontiguousarray(rows[keep]), topology_arrays(topo)


def isotropy_message(topo, threshold_share=0.02):
    """A message for the user about isotropic regions, or None when they are negligible.

    Isotropic everywhere (share ≥ 99.9%): tensor lines cannot be drawn; point to ``--eps``
    (the paper's Eq. 12 trick) and smoothing. Otherwise, above ``threshold_share``, say how much
    of the domain is blank and why.
    """
    share = float(np.asarray(topo["isotropic_area_share"]))
    tau = float(np.asarray(topo.get("isotropic_threshold", DEFAULT_MIN_ANISOTROPY)))
    if share >= 0.999:
        return (
            f"the metric is isotropic everywhere (anisotropy (λ1-λ2)/(λ1+λ2) < {tau:g} on "
            f"{100 * share:.1f}% of the domain): tensor lines have no direction there, so the "
            f"pseudo-mesh is empty. Make the metric slightly anisotropic (the paper's Eq. 12: "
            f"`eq12 --eps 0.01`, i.e. a 1% size difference), smooth it, or lower --min-anisotropy."
        )
    if share >= threshold_share:
        g = len(topo["isotropic_regions_offsets"]) - 1
        return (
            f"isotropic regions (anisotropy < {tau:g}) cover {100 * share:.1f}% of the domain "
            f"({g} boundary rings): lines stop there and those areas stay blank. Where a "
            f"Hessian metric is clamped at h_max (a flat solution) that is the metric itself; "
            f"isolated spots are noise that a little smoothing (about 10 iterations, "
            f"relaxation 0.1) removes."
        )
    return None


def topology_summary(topo):
    """A short JSON-serialisable summary (counts, area share)."""
    kind = topo["degenerate_kind"]
    return {
        "degenerate_points": int(len(kind)),
        "wedges": int((kind == WEDGE).sum()),
        "trisectors": int((kind == TRISECTOR).sum()),
        "unstable": int(topo["degenerate_unstable"].sum()),
        "cancelled_pairs": int((topo["degenerate_partner"] >= 0).sum() // 2) if "degenerate_partner" in topo else 0,
        "separatrix_seeds": int(len(topo["separatrix_seeds"])),
        "degenerate_curves": int(len(topo["degenerate_curves_offsets"]) - 1),
        "isotropic_rings": int(len(topo["isotropic_regions_offsets"]) - 1),
        "isotropic_area_share": float(topo["isotropic_area_share"]),
    }


def save_topology(path, topo, field, params):
    """Write the topology arrays and a JSON ``meta`` to ``path`` (.npz) atomically."""
    msg = isotropy_message(topo)
    meta = {
        "engine_version": ENGINE_VERSION,
        "source": field.describe(),
        "params": params,
        "timings": topo.get("timings", {}),
        "counts": topology_summary(topo),
        "messages": [msg] if msg else [],
    }
    arrays = topology_arrays(topo)
    arrays["bbox"] = np.asarray(field.bbox, np.float64)
    arrays["meta"] = meta
    save_npz(path, arrays)
    return meta
