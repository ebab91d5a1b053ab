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

import json
import time

import numpy as np

from ._jit import njit, njit_inner
from .eigen import anisotropy
from .errors import ParameterError
from .fields import INTERP_LOG, GridField, P1Field
from .pseudomesh import ENGINE_VERSION, write_atomic
from .spatial import SpatialIndex, query_box_into

DEFAULT_MIN_ANISOTROPY = 1e-3  # τ: isotropic where (λ1 − λ2)/(λ1 + λ2) < τ
DEFAULT_UNSTABLE_TOL = 1e-3  # |normalised δ| below this flags a degenerate point unstable
DEFAULT_CELLS_PER_SIZE = 4.0  # background cells per local target size (analytic fields)
MAX_BACKGROUND_CELLS_PER_AXIS = 4096
SEED_OFFSET = 1e-3  # separatrix seeds start this many background cells along their ray
DEFAULT_CANCEL_DISTANCE = 1.0  # metric: wedge/trisector pairs closer than this cancel (seeding)
WEDGE, TRISECTOR = 0, 1
KIND_NAMES = {WEDGE: "wedge", TRISECTOR: "trisector"}


# ==============================================================================================
# background triangulation
# ==============================================================================================
class Background:
    """Exact samples of a field on a triangulation.

    Attributes
    ----------
    nodes : (n, 2) float64      Euclidean node positions
    triangles : (T, 3) int64    counter-clockwise triangles over the domain
    dev : (n, 2) float64        deviator (a, b) of the interpolated quantity at the nodes (of M for
                                linear interpolation, of log M for log-Euclidean), so that it is
                                linear in each triangle when ``linear_deviator``
    dev_scale : (n,) float64    what makes ``dev`` dimensionless (t for M, 1 for log M)
    anisotropy : (n,) float64   r/t of the metric at the nodes
    tensors : (n, 3) float64    the interpolated quantity at the nodes (m11, m12, m22) or log of it
    log : bool                  tensors are log-tensors
    linear_deviator : bool      the field is exactly linear per triangle (P1): no refinement needed
    cell_size : (T,) float64    √(2·area) of each triangle, a local length scale
    kind : str                  "p1", "grid" or "graded"
    neighbours : (T, 3) int64   triangle across the edge opposite each corner, -1 on the boundary
    """

    def __init__(self, nodes, triangles, tensors, log, linear_deviator, anisotropy, kind, neighbours):
        self.nodes = np.ascontiguousarray(nodes, dtype=np.float64)
        self.triangles = np.ascontiguousarray(triangles, dtype=np.int64)
        self.neighbours = np.ascontiguousarray(neighbours, dtype=np.int64)
        self.tensors = np.ascontiguousarray(tensors, dtype=np.float64)
        self.log = bool(log)
        self.linear_deviator = bool(linear_deviator)
        self.kind = kind
        t = 0.5 * (self.tensors[:, 0] + self.tensors[:, 2])
        self.dev = np.ascontiguousarray(
            np.stack([0.5 * (self.tensors[:, 0] - self.tensors[:, 2]), self.tensors[:, 1]], axis=1)
        )
        self.dev_scale = np.ones(len(t)) if self.log else np.where(t > 0, t, 1.0)
        self.anisotropy = np.ascontiguousarray(anisotropy, dtype=np.float64)
        area2 = np.empty(len(self.triangles))
        _twice_areas(self.nodes, self.triangles, area2)
        self.cell_size = np.sqrt(area2)
        self.area = 0.5 * float(area2.sum())

    def __repr__(self):
        return f"<Background {self.kind}: {len(self.nodes)} nodes, {len(self.triangles)} triangles>"


@njit
def _twice_areas(nodes, tris, out):
    for t in range(tris.shape[0]):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        out[t] = abs(
            (nodes[i1, 0] - nodes[i0, 0]) * (nodes[i2, 1] - nodes[i0, 1])
            - (nodes[i2, 0] - nodes[i0, 0]) * (nodes[i1, 1] - nodes[i0, 1])
        )


def _anisotropy_rows(m):
    t = 0.5 * (m[:, 0] + m[:, 2])
    r = np.hypot(0.5 * (m[:, 0] - m[:, 2]), m[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(t > 0, r / t, 0.0)


def grid_triangles(nx, ny):
    """Counter-clockwise triangles (2 per cell) of an nx × ny node grid numbered k = j·nx + i."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    k00 = (j * nx + i).ravel()
    k10, k01, k11 = k00 + 1, k00 + nx, k00 + nx + 1
    lower = np.stack([k00, k10, k11], axis=1)
    upper = np.stack([k00, k11, k01], axis=1)
    return np.ascontiguousarray(np.concatenate([lower, upper]).astype(np.int64))


def grid_neighbours(nx, ny):
    """Neighbours (T, 3) of :func:`grid_triangles` (opposite each corner; -1 on the boundary).

    Cell c = j·(nx−1) + i has its lower triangle L = c (k00, k10, k11) and its upper triangle
    U = C + c (k00, k11, k01), C the number of cells.
    """
    cx, cy = nx - 1, ny - 1
    C = cx * cy
    i, j = np.meshgrid(np.arange(cx), np.arange(cy))
    i, j = i.ravel(), j.ravel()
    c = j * cx + i
    low = np.empty((C, 3), np.int64)
    up = np.empty((C, 3), np.int64)
    low[:, 0] = np.where(i + 1 < cx, C + c + 1, -1)  # right edge -> U of cell (i+1, j)
    low[:, 1] = C + c  # diagonal -> U of the same cell
    low[:, 2] = np.where(j > 0, C + c - cx, -1)  # bottom edge -> U of cell (i, j-1)
    up[:, 0] = np.where(j + 1 < cy, c + cx, -1)  # top edge -> L of cell (i, j+1)
    up[:, 1] = np.where(i > 0, c - 1, -1)  # left edge -> L of cell (i-1, j)
    up[:, 2] = c  # diagonal -> L of the same cell
    return np.concatenate([low, up])


def _graded_axis(lo, hi, sizes_at, coords, cells_per_size, min_cells):
    """Nodes on [lo, hi] spaced by (local size along the axis) / cells_per_size.

    ``sizes_at`` (m,) are the smallest sizes along the axis over the probe lines at ``coords``;
    the step at x uses the smaller of the sizes of the two probes around x (conservative).
    """
    span = hi - lo
    max_step = span / min_cells
    xs = [lo]
    x = lo
    while x < hi:
        k = int(np.clip(np.searchsorted(coords, x) - 1, 0, len(coords) - 2))
        h = min(sizes_at[k], sizes_at[k + 1])
        step = min(max_step, h / cells_per_size) if np.isfinite(h) and h > 0 else max_step
        step = max(step, span * 1e-6)
        x = x + step
        xs.append(min(x, hi))
        if len(xs) > 10 * MAX_BACKGROUND_CELLS_PER_AXIS:
            break
    xs = np.array(xs)
    if len(xs) > 1 and xs[-1] - xs[-2] < 0.25 * (xs[-2] - xs[max(len(xs) - 3, 0)]):
        xs = np.delete(xs, len(xs) - 2)  # avoid a sliver cell at the end
    return xs


def graded_background(field, cells_per_size=DEFAULT_CELLS_PER_SIZE, min_cells=64, probes=129):
    """A rectilinear background grid over ``field.bbox`` graded by the local target sizes.

    The x spacing follows the size along x, 1/√m11 (for Eq. 13 exactly h1(x)), minimised over
    each probe column; the y spacing follows 1/√m22 the same way. ``cells_per_size`` cells per
    size, at least ``min_cells`` cells per axis, at most MAX_BACKGROUND_CELLS_PER_AXIS (the
    density is lowered to fit). Nodes outside the domain are dropped with their triangles.
    """
    if not (cells_per_size > 0):
        raise ParameterError(f"cells per size must be positive, got {cells_per_size!r}")
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    px = np.linspace(x0, x1, probes)
    py = np.linspace(y0, y1, probes)
    X, Y = np.meshgrid(px, py)
    m = field.metric(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(probes, probes, 3)
    with np.errstate(invalid="ignore", divide="ignore"):
        hx = 1.0 / np.sqrt(m[..., 0])
        hy = 1.0 / np.sqrt(m[..., 2])
    hx[~np.isfinite(hx)] = np.inf
    hy[~np.isfinite(hy)] = np.inf
    col = hx.min(axis=0)  # over y, per x probe
    row = hy.min(axis=1)  # over x, per y probe
    cps = float(cells_per_size)
    while True:
        xs = _graded_axis(x0, x1, col, px, cps, min_cells)
        ys = _graded_axis(y0, y1, row, py, cps, min_cells)
        if max(len(xs), len(ys)) <= MAX_BACKGROUND_CELLS_PER_AXIS + 1:
            break
        cps *= 0.5
    XX, YY = np.meshgrid(xs, ys)
    nodes = np.stack([XX.ravel(), YY.ravel()], axis=1)
    tens = field.metric(nodes)
    tris = grid_triangles(len(xs), len(ys))
    neigh = grid_neighbours(len(xs), len(ys))
    ok = np.isfinite(tens).all(axis=1)
    keep = ok[tris].all(axis=1)
    if not keep.all():
        new_id = np.full(len(tris) + 1, -1, np.int64)  # entry -1 maps -1 to -1
        new_id[:-1][keep] = np.arange(int(keep.sum()))
        tris, neigh = tris[keep], new_id[neigh[keep]]
    tens = np.where(ok[:, None], tens, np.array([1.0, 0.0, 1.0]))
    bg = Background(
        nodes,
        tris,
        tens,
        log=False,
        linear_deviator=False,
        anisotropy=_anisotropy_rows(tens),
        kind="graded",
        neighbours=neigh,
    )
    bg.axes = (xs, ys)
    return bg


def background_for(field, cells_per_size=DEFAULT_CELLS_PER_SIZE):
    """The natural background of a field: its mesh (P1), its grid (grid) or a graded grid."""
    if isinstance(field, P1Field):
        fd = field.data
        stored = fd[4]
        log = fd[0][1] == INTERP_LOG
        used = np.zeros(len(field.vertices), bool)
        used[field.triangles.ravel()] = True
        tens = np.where(used[:, None], field.tensors, np.array([1.0, 0.0, 1.0]))
        return Background(
            field.vertices,
            field.triangles,
            stored,
            log=log,
            linear_deviator=True,
            anisotropy=_anisotropy_rows(tens),
            kind="p1",
            neighbours=fd[5],
        )
    if isinstance(field, GridField):
        ny, nx = field.shape
        x0, y0 = field.origin
        dx, dy = field.spacing
        X, Y = np.meshgrid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
        nodes = np.stack([X.ravel(), Y.ravel()], axis=1)
        log = field.data[0][1] == INTERP_LOG
        bg = Background(
            nodes,
            grid_triangles(nx, ny),
            field.data[4],
            log=log,
            linear_deviator=False,
            anisotropy=_anisotropy_rows(field.tensors.reshape(-1, 3)),
            kind="grid",
            neighbours=grid_neighbours(nx, ny),
        )
        return bg
    return graded_background(field, cells_per_size=cells_per_size)


# ==============================================================================================
# degenerate points: location
# ==============================================================================================
@njit
def _triangle_zeros(nodes, tris, dev, out_xy, out_grad, out_tri):
    """Zeros of the linear deviator in each triangle (paper §3.1, notes §4).

    Solves [[a1−a0, a2−a0], [b1−b0, b2−b0]]·[l1, l2] = −[a0, b0] for the barycentrics; keeps the
    zeros with all barycentrics ≥ −1e-10. Writes position, gradient (a_x, a_y, b_x, b_y) and
    triangle; returns how many. Triangles whose 2×2 system is singular (b ≡ 0, isotropic) are
    skipped: they hold degenerate curves or regions, not isolated points.
    """
    n = 0
    eps = 1e-10
    for t in range(tris.shape[0]):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        a0, a1, a2 = dev[i0, 0], dev[i1, 0], dev[i2, 0]
        b0, b1, b2 = dev[i0, 1], dev[i1, 1], dev[i2, 1]
        # quick rejection: a or b keeps one strict sign over the triangle
        if (a0 > 0 and a1 > 0 and a2 > 0) or (a0 < 0 and a1 < 0 and a2 < 0):
            continue
        if (b0 > 0 and b1 > 0 and b2 > 0) or (b0 < 0 and b1 < 0 and b2 < 0):
            continue
        A1, A2 = a1 - a0, a2 - a0
        B1, B2 = b1 - b0, b2 - b0
        det = A1 * B2 - A2 * B1
        scale = max(abs(A1), abs(A2)) * max(abs(B1), abs(B2))
        if scale == 0.0 or abs(det) <= 1e-13 * scale:
            continue
        l1 = (-a0 * B2 + b0 * A2) / det
        l2 = (-b0 * A1 + a0 * B1) / det
        l0 = 1.0 - l1 - l2
        if l0 < -eps or l1 < -eps or l2 < -eps:
            continue
        x0, y0 = nodes[i0, 0], nodes[i0, 1]
        ex1, ey1 = nodes[i1, 0] - x0, nodes[i1, 1] - y0
        ex2, ey2 = nodes[i2, 0] - x0, nodes[i2, 1] - y0
        g = ex1 * ey2 - ex2 * ey1
        out_xy[n, 0] = x0 + l1 * ex1 + l2 * ex2
        out_xy[n, 1] = y0 + l1 * ey1 + l2 * ey2
        out_grad[n, 0] = (ey2 * A1 - ey1 * A2) / g
        out_grad[n, 1] = (-ex2 * A1 + ex1 * A2) / g
        out_grad[n, 2] = (ey2 * B1 - ey1 * B2) / g
        out_grad[n, 3] = (-ex2 * B1 + ex1 * B2) / g
        out_tri[n] = t
        n += 1
    return n


@njit_inner
def _bilinear_eval(c, u, v):
    return c[0] + c[1] * u + c[2] * v + c[3] * u * v


@njit
def _grid_cell_zeros(dev, nx, ny, x0, y0, dx, dy, out_xy, out_grad, out_tri):
    """Exact zeros of the bilinear deviator in each grid cell.

    In cell (i, j) with local (u, v) ∈ [0, 1]²: a = A0 + A1 u + A2 v + A3 uv, b likewise.
    B3·a − A3·b is linear in (u, v); solving it for one variable turns a = 0 into a quadratic.
    Roots are polished by two Newton steps on the bilinear pair. ``out_tri`` receives the cell
    number j·(nx−1) + i.
    """
    n = 0
    eps = 1e-10
    A = np.empty(4)
    B = np.empty(4)
    cu = np.empty(2)
    cv = np.empty(2)
    for j in range(ny - 1):
        for i in range(nx - 1):
            k00 = j * nx + i
            k10, k01, k11 = k00 + 1, k00 + nx, k00 + nx + 1
            a00, a10, a01, a11 = dev[k00, 0], dev[k10, 0], dev[k01, 0], dev[k11, 0]
            b00, b10, b01, b11 = dev[k00, 1], dev[k10, 1], dev[k01, 1], dev[k11, 1]
            if (a00 > 0 and a10 > 0 and a01 > 0 and a11 > 0) or (a00 < 0 and a10 < 0 and a01 < 0 and a11 < 0):
                continue
            if (b00 > 0 and b10 > 0 and b01 > 0 and b11 > 0) or (b00 < 0 and b10 < 0 and b01 < 0 and b11 < 0):
                continue
            A[0], A[1], A[2], A[3] = a00, a10 - a00, a01 - a00, a11 - a10 - a01 + a00
            B[0], B[1], B[2], B[3] = b00, b10 - b00, b01 - b00, b11 - b10 - b01 + b00
            sa = max(abs(A[1]), abs(A[2]), abs(A[3]))
            sb = max(abs(B[1]), abs(B[2]), abs(B[3]))
            if sa == 0.0 or sb == 0.0:
                continue
            # L(u, v) = B3·a − A3·b = c0 + c1 u + c2 v
            c0 = B[3] * A[0] - A[3] * B[0]
            c1 = B[3] * A[1] - A[3] * B[1]
            c2 = B[3] * A[2] - A[3] * B[2]
            # candidates (u, v), at most 2
            nc = 0
            lin = abs(A[3]) <= 1e-14 * sa and abs(B[3]) <= 1e-14 * sb
            if lin:
                det = A[1] * B[2] - A[2] * B[1]
                if abs(det) <= 1e-13 * max(abs(A[1]), abs(A[2])) * max(abs(B[1]), abs(B[2])):
                    continue
                cu[0] = (-A[0] * B[2] + B[0] * A[2]) / det
                cv[0] = (-B[0] * A[1] + A[0] * B[1]) / det
                nc = 1
            else:
                swap = abs(c2) < abs(c1)
                # parametrise: w (the free variable) and z = −(c0 + cw·w)/cz
                if not swap:
                    cw, cz = c1, c2
                else:
                    cw, cz = c2, c1
                if cz == 0.0:
                    continue
                # a = A0 + Aw w + Az z + A3 w z with z = p + q w
                p = -c0 / cz
                q = -cw / cz
                if not swap:
                    Aw, Az = A[1], A[2]
                else:
                    Aw, Az = A[2], A[1]
                # use whichever of a, b has the larger bilinear part for the quadratic
                Cw, Cz, C0, C3 = Aw, Az, A[0], A[3]
                if abs(B[3]) > abs(A[3]):
                    if not swap:
                        Cw, Cz = B[1], B[2]
                    else:
                        Cw, Cz = B[2], B[1]
                    C0, C3 = B[0], B[3]
                qa = C3 * q
                qb = Cw + Cz * q + C3 * p
                qc = C0 + Cz * p
                if abs(qa) <= 1e-14 * (abs(qb) + abs(qc)):
                    if qb == 0.0:
                        continue
                    ws = -qc / qb
                    zs = p + q * ws
                    if not swap:
                        cu[0], cv[0] = ws, zs
                    else:
                        cu[0], cv[0] = zs, ws
                    nc = 1
                else:
                    disc = qb * qb - 4.0 * qa * qc
                    if disc < 0.0:
                        continue
                    sq = np.sqrt(disc)
                    qq = -0.5 * (qb + sq if qb >= 0 else qb - sq)
                    r1 = qq / qa
                    r2 = qc / qq if qq != 0.0 else r1
                    for w in (r1, r2):
                        z = p + q * w
                        if not swap:
                            cu[nc], cv[nc] = w, z
                        else:
                            cu[nc], cv[nc] = z, w
                        nc += 1
                    if nc == 2 and abs(cu[0] - cu[1]) + abs(cv[0] - cv[1]) < 1e-14:
                        nc = 1
            for c in range(nc):
                u, v = cu[c], cv[c]
                if not (u >= -0.01 and u <= 1.01 and v >= -0.01 and v <= 1.01):
                    continue
                for _ in range(3):  # Newton polish on the bilinear pair
                    fa = _bilinear_eval(A, u, v)
                    fb = _bilinear_eval(B, u, v)
                    jau, jav = A[1] + A[3] * v, A[2] + A[3] * u
                    jbu, jbv = B[1] + B[3] * v, B[2] + B[3] * u
                    d = jau * jbv - jav * jbu
                    if d == 0.0:
                        break
                    u -= (fa * jbv - fb * jav) / d
                    v -= (jau * fb - jbu * fa) / d
                if not (u >= -eps and u <= 1 + eps and v >= -eps and v <= 1 + eps):
                    continue
                fa = _bilinear_eval(A, u, v)
                fb = _bilinear_eval(B, u, v)
                if abs(fa) > 1e-9 * sa or abs(fb) > 1e-9 * sb:
                    continue
                out_xy[n, 0] = x0 + (i + u) * dx
                out_xy[n, 1] = y0 + (j + v) * dy
                out_grad[n, 0] = (A[1] + A[3] * v) / dx
                out_grad[n, 1] = (A[2] + A[3] * u) / dy
                out_grad[n, 2] = (B[1] + B[3] * v) / dx
                out_grad[n, 3] = (B[2] + B[3] * u) / dy
                out_tri[n] = j * (nx - 1) + i
                n += 1
    return n


@njit
def _duplicates(xy, tol):
    """Mask of points that repeat an earlier point (within tol[i] in x and y); O(K log K)."""
    k = xy.shape[0]
    order = np.argsort(xy[:, 0])
    dup = np.zeros(k, np.bool_)
    for ii in range(k):
        i = order[ii]
        if dup[i]:
            continue
        for jj in range(ii + 1, k):
            j = order[jj]
            if xy[j, 0] - xy[i, 0] > tol[i]:
                break
            if not dup[j] and abs(xy[j, 1] - xy[i, 1]) <= max(tol[i], tol[j]):
                # keep the earlier one in input order (deterministic)
                if j > i:
                    dup[j] = True
                else:
                    dup[i] = True
                    break
    return dup


def _deviator_and_jacobian(field, xy, h):
    """Deviator (n, 2) of the exact field and its Jacobian (n, 4) (a_x, a_y, b_x, b_y) by central
    differences with steps h (n,); also the half-trace t (n,)."""
    n = len(xy)
    stencil = np.empty((5, n, 2))
    stencil[0] = xy
    stencil[1] = xy + np.stack([h, 0 * h], 1)
    stencil[2] = xy - np.stack([h, 0 * h], 1)
    stencil[3] = xy + np.stack([0 * h, h], 1)
    stencil[4] = xy - np.stack([0 * h, h], 1)
    m = field.metric(stencil.reshape(-1, 2)).reshape(5, n, 3)
    a = 0.5 * (m[..., 0] - m[..., 2])
    b = m[..., 1]
    t = 0.5 * (m[0, :, 0] + m[0, :, 2])
    jac = np.stack(
        [(a[1] - a[2]) / (2 * h), (a[3] - a[4]) / (2 * h), (b[1] - b[2]) / (2 * h), (b[3] - b[4]) / (2 * h)], axis=1
    )
    return np.stack([a[0], b[0]], 1), jac, t


def refine_newton(field, xy, cell_size, iterations=40):
    """Newton refinement of approximate deviator zeros on the exact field.

    Returns (xy (n, 2), jacobian (n, 4), converged (n,) bool). A point converges when its step
    falls below 1e-13·cell_size and |deviator|/t below 1e-10; it must stay within 2·cell_size of
    its start (else it belongs to another cell's zero) and inside the domain.
    """
    start = np.array(xy, dtype=np.float64)
    p = start.copy()
    cs = np.asarray(cell_size, dtype=np.float64)
    h = 1e-6 * cs
    active = np.ones(len(p), bool)
    done = np.zeros(len(p), bool)
    jac = np.zeros((len(p), 4))
    for _ in range(iterations):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        d, J, t = _deviator_and_jacobian(field, p[idx], h[idx])
        jac[idx] = J
        det = J[:, 0] * J[:, 3] - J[:, 1] * J[:, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            sx = (d[:, 0] * J[:, 3] - d[:, 1] * J[:, 1]) / det
            sy = (J[:, 0] * d[:, 1] - J[:, 2] * d[:, 0]) / det
        bad = ~np.isfinite(sx) | ~np.isfinite(sy) | ~np.isfinite(t)
        p[idx, 0] -= np.where(bad, 0.0, sx)
        p[idx, 1] -= np.where(bad, 0.0, sy)
        step = np.hypot(sx, sy)
        small = ~bad & (step <= 1e-13 * cs[idx] + 1e-15 * np.abs(p[idx]).max(axis=1))
        far = np.hypot(*(p[idx] - start[idx]).T) > 2.0 * cs[idx]
        done[idx[small]] = True
        active[idx[small | bad | far]] = False
    d, J, t = _deviator_and_jacobian(field, p, h)
    with np.errstate(invalid="ignore", divide="ignore"):
        resid = np.hypot(d[:, 0], d[:, 1]) / np.abs(t)
    ok = (done | (resid <= 1e-10)) & (resid <= 1e-8) & np.isfinite(J).all(axis=1)
    ok &= np.hypot(*(p - start).T) <= 2.0 * cs
    ok &= field.inside(p)
    return p, J, ok


def locate_degenerate_points(field, background=None):
    """Isolated zeros of the deviator: (points (K, 2), gradients (K, 4), cell (K,)).

    Gradients are (a_x, a_y, b_x, b_y) of the (log-)deviator, Euclidean. P1 fields: exact per
    triangle; grid fields: exact per bilinear cell; other fields: background candidates refined
    by Newton on the exact field. Duplicates (zeros on shared edges/vertices) are removed.
    """
    bg = background if background is not None else background_for(field)
    if bg.kind == "grid":
        ny, nx = field.shape
        x0, y0 = field.origin
        dx, dy = field.spacing
        cap = max(16, (nx - 1) * (ny - 1) * 2)
        xy = np.empty((cap, 2))
        grad = np.empty((cap, 4))
        cell = np.empty(cap, np.int64)
        k = _grid_cell_zeros(bg.dev, nx, ny, x0, y0, dx, dy, xy, grad, cell)
        xy, grad, cell = xy[:k], grad[:k], cell[:k]
        tol = np.full(k, 1e-9 * max(dx, dy))
    else:
        cap = max(16, len(bg.triangles))
        xy = np.empty((cap, 2))
        grad = np.empty((cap, 4))
        cell = np.empty(cap, np.int64)
        k = _triangle_zeros(bg.nodes, bg.triangles, bg.dev, xy, grad, cell)
        xy, grad, cell = xy[:k].copy(), grad[:k].copy(), cell[:k].copy()
        if not bg.linear_deviator and k:
            xy, grad, ok = refine_newton(field, xy, bg.cell_size[cell])
            xy, grad, cell = xy[ok], grad[ok], cell[ok]
        tol = 1e-9 * bg.cell_size[cell] if bg.linear_deviator else 1e-7 * bg.cell_size[cell]
    if len(xy) > 1:
        keep = ~_duplicates(np.ascontiguousarray(xy), np.ascontiguousarray(tol))
        xy, grad, cell = xy[keep], grad[keep], cell[keep]
    return np.ascontiguousarray(xy), np.ascontiguousarray(grad), cell


# ==============================================================================================
# degenerate points: classification and separatrices
# ==============================================================================================
def classify(gradients, unstable_tol=DEFAULT_UNSTABLE_TOL):
    """(kind int8 (K,), normalised δ (K,), unstable int8 (K,)) from gradients (a_x, a_y, b_x, b_y).

    δ = a_x b_y − a_y b_x; wedge (0) if δ > 0, trisector (1) if δ < 0. Normalised δ is
    δ / ½(|∇a|² + |∇b|²) ∈ [−1, 1] (±1 for the most symmetric points); a point is unstable when
    its |normalised δ| < unstable_tol.
    """
    g = np.asarray(gradients, dtype=np.float64).reshape(-1, 4)
    delta = g[:, 0] * g[:, 3] - g[:, 1] * g[:, 2]
    norm = 0.5 * (g**2).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nd = np.where(norm > 0, delta / norm, 0.0)
    kind = np.where(delta < 0, TRISECTOR, WEDGE).astype(np.int8)
    unstable = (np.abs(nd) < unstable_tol).astype(np.int8)
    return kind, nd, unstable


@njit_inner
def _sep_f_df(C1, S1, C3, S3, th):
    """f(θ) and f'(θ) in harmonic form (cos 3θ, sin 3θ from the triple-angle formulas)."""
    c, s = np.cos(th), np.sin(th)
    c3 = (4.0 * c * c - 3.0) * c
    s3 = (3.0 - 4.0 * s * s) * s
    f = 0.5 * (C1 * c + S1 * s + C3 * c3 + S3 * s3)
    df = 0.5 * (-C1 * s + S1 * c - 3.0 * C3 * s3 + 3.0 * S3 * c3)
    return f, df


@njit_inner
def _polish_poly(c3, c2, c1, c0, u):
    for _ in range(3):
        p = ((c3 * u + c2) * u + c1) * u + c0
        dp = (3.0 * c3 * u + 2.0 * c2) * u + c1
        if dp == 0.0:
            break
        u -= p / dp
    return u


@njit_inner
def _real_cubic_roots(c3, c2, c1, c0, out):
    """Real roots of c3 u³ + c2 u² + c1 u + c0 (degree drops when leading terms vanish relative
    to the largest coefficient: the lost roots are then near infinity). Returns their number."""
    m = max(abs(c3), abs(c2), abs(c1), abs(c0))
    if m == 0.0:
        return 0
    n = 0
    if abs(c3) <= 1e-10 * m:
        if abs(c2) <= 1e-10 * m:
            if c1 != 0.0:
                out[0] = -c0 / c1
                return 1
            return 0
        disc = c1 * c1 - 4.0 * c2 * c0
        if disc < 0.0:
            return 0
        sq = np.sqrt(disc)
        q = -0.5 * (c1 + sq if c1 >= 0.0 else c1 - sq)
        out[0] = q / c2
        n = 1
        if q != 0.0:
            out[1] = c0 / q
            n = 2
        for k in range(n):
            out[k] = _polish_poly(c3, c2, c1, c0, out[k])
        return n
    a = c2 / c3
    b = c1 / c3
    c = c0 / c3
    Q = (a * a - 3.0 * b) / 9.0
    R = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0
    if Q > 0.0 and R * R < Q * Q * Q:
        sQ = np.sqrt(Q)
        phi = np.arccos(min(1.0, max(-1.0, R / (sQ * Q))))
        out[0] = -2.0 * sQ * np.cos(phi / 3.0) - a / 3.0
        out[1] = -2.0 * sQ * np.cos((phi + 2.0 * np.pi) / 3.0) - a / 3.0
        out[2] = -2.0 * sQ * np.cos((phi - 2.0 * np.pi) / 3.0) - a / 3.0
        n = 3
    else:
        A = -np.sign(R) * np.cbrt(abs(R) + np.sqrt(max(R * R - Q * Q * Q, 0.0)))
        if R == 0.0:
            A = -np.cbrt(np.sqrt(max(-Q * Q * Q, 0.0)))
        B = Q / A if A != 0.0 else 0.0
        out[0] = A + B - a / 3.0
        n = 1
    for k in range(n):
        out[k] = _polish_poly(c3, c2, c1, c0, out[k])
    return n


@njit
def _separatrix_angles_gradients(ax, ay, bx, by, out):
    """Roots θ ∈ [0, π) of f(θ) = b̂ cos 2θ − â sin 2θ, in closed form.

    With u = tan θ, f = cos³θ·(−b_y u³ − (b_x + 2a_y) u² + (b_y − 2a_x) u + b_x): its roots
    with |u| ≤ 1 give θ ∈ [−45°, 45°]. With v = cot θ, f = sin³θ·(b_x v³ + (b_y − 2a_x) v²
    − (b_x + 2a_y) v − b_y): roots with |v| < 1 give θ ∈ (45°, 135°). Each parametrisation is
    only used where it is well conditioned, so no root is lost when b_y ≈ 0 (θ = 90°) or
    b_x ≈ 0 (θ = 0°). Roots are polished by Newton on f(θ) and sorted.
    """
    C1, S1, C3, S3 = bx - ay, -by - ax, bx + ay, by - ax
    scale = abs(C1) + abs(S1) + abs(C3) + abs(S3)
    if scale == 0.0:
        return 0
    r = np.empty(3)
    cand = np.empty(6)
    nc = 0
    m = _real_cubic_roots(-by, -(bx + 2.0 * ay), by - 2.0 * ax, bx, r)
    for k in range(m):
        if abs(r[k]) <= 1.0:
            cand[nc] = np.arctan(r[k])
            nc += 1
    m = _real_cubic_roots(bx, by - 2.0 * ax, -(bx + 2.0 * ay), -by, r)
    for k in range(m):
        if abs(r[k]) < 1.0:
            cand[nc] = 0.5 * np.pi - np.arctan(r[k])
            nc += 1
    n = 0
    for k in range(nc):
        th = cand[k]
        for _ in range(2):
            f, df = _sep_f_df(C1, S1, C3, S3, th)
            if df == 0.0:
                break
            th -= f / df
        th = th % np.pi
        dup = False
        for j in range(n):
            d = abs(th - out[j])
            if d < 1e-9 or np.pi - d < 1e-9:
                dup = True
        if not dup and n < 3:
            out[n] = th
            n += 1
    # sort (n <= 3)
    for i in range(n):
        for j in range(i + 1, n):
            if out[j] < out[i]:
                out[i], out[j] = out[j], out[i]
    return n


def separatrix_angles(ax, ay, bx, by, out):
    """Roots θ ∈ [0, π) of f(θ) = b̂(θ) cos 2θ − â(θ) sin 2θ (at most 3) into ``out``; their number.

    â(θ) = a_x cos θ + a_y sin θ and b̂ likewise: the deviator along the ray θ from the point.
    Two cubics, in tan θ for |θ| ≤ 45° and in cot θ for 45° < θ < 135°, each used where it is
    well conditioned, keep the θ = 90° root that the cubic in tan θ alone loses when b_y ≈ 0
    (see :func:`_separatrix_angles_gradients`). A near-double root (at a wedge/trisector
    transition: an unstable point) may be missed in pairs.
    """
    return _separatrix_angles_gradients(float(ax), float(ay), float(bx), float(by), out)


@njit
def _separatrix_rows(xy, grad, rows, owner):
    """Seed rows (x, y, family, dx, dy) for every root of every point; returns the row count.

    Each root θ gives the ray θ in one family and the opposite ray θ + π in the other: θ is major
    iff â cos 2θ + b̂ sin 2θ > 0 (the deviator along the ray points like (cos 2θ, sin 2θ)).
    """
    n = 0
    th = np.empty(3)
    key = np.empty(6)
    for k in range(xy.shape[0]):
        ax, ay, bx, by = grad[k, 0], grad[k, 1], grad[k, 2], grad[k, 3]
        m = _separatrix_angles_gradients(ax, ay, bx, by, th)
        for r in range(m):
            t = th[r]
            c, s = np.cos(t), np.sin(t)
            g = (ax * c + ay * s) * np.cos(2 * t) + (bx * c + by * s) * np.sin(2 * t)
            fam_ray = 0 if g > 0 else 1
            for side in range(2):
                fam = fam_ray if side == 0 else 1 - fam_ray
                sign = 1.0 if side == 0 else -1.0
                rows[n, 0] = xy[k, 0]
                rows[n, 1] = xy[k, 1]
                rows[n, 2] = fam
                rows[n, 3] = sign * c
                rows[n, 4] = sign * s
                owner[n] = k
                n += 1
        # order this point's rows by (family, angle of the ray in [0, 2π))
        first = n - 2 * m
        for i in range(first, n):
            key[i - first] = rows[i, 2] * 10.0 + np.arctan2(rows[i, 4], rows[i, 3]) % (2.0 * np.pi)
        for i in range(first + 1, n):
            j = i
            while j > first and key[j - 1 - first] > key[j - first]:
                key[j - 1 - first], key[j - first] = key[j - first], key[j - 1 - first]
                for c in range(5):
                    rows[j - 1, c], rows[j, c] = rows[j, c], rows[j - 1, c]
                j -= 1
    return n


def separatrices(points, gradients):
    """Separatrix half-lines of degenerate points: (rows (S, 5), point index (S,) int64).

    Rows are (x, y, family, dx, dy) with (dx, dy) the unit direction leaving the point; each
    point gives one major and one minor ray per root of :func:`separatrix_angles` (a trisector 3
    + 3, a wedge 1 + 1 or 3 + 3). Sorted by point, then by family, then by angle of the ray.
    """
    xy = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    g = np.ascontiguousarray(gradients, dtype=np.float64).reshape(-1, 4)
    if len(xy) == 0:  # (no kernel call: nothing to compile on a first run either)
        return np.zeros((0, 5)), np.zeros(0, np.int64)
    rows = np.empty((6 * len(xy), 5))
    owner = np.empty(6 * len(xy), np.int64)
    n = _separatrix_rows(xy, g, rows, owner)
    return np.ascontiguousarray(rows[:n]), owner[:n].copy()


@njit
def _poincare(dev, tris, out):
    for t in range(tris.shape[0]):
        total = 0.0
        for e in range(3):
            i = tris[t, e]
            j = tris[t, (e + 1) % 3]
            a0, b0 = dev[i, 0], dev[i, 1]
            a1, b1 = dev[j, 0], dev[j, 1]
            total += np.arctan2(a0 * b1 - b0 * a1, a0 * a1 + b0 * b1)
        out[t] = 0.5 * np.round(total / (2.0 * np.pi))


def poincare_index(background):
    """Poincaré index (T,) of the eigenvector field around each background triangle.

    Half the winding number of the (piecewise linear) deviator (a, b) along the triangle's
    boundary: +½ around a wedge, −½ around a trisector, 0 without a degenerate point.
    """
    out = np.empty(len(background.triangles))
    _poincare(background.dev, background.triangles, out)
    return out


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
    tri = bg.triangles[tris_mask]
    ids = np.flatnonzero(tris_mask)
    neg = values[tri] < 0
    cnt = neg.sum(axis=1)
    mixed = (cnt == 1) | (cnt == 2)
    tri, ids, neg = tri[mixed], ids[mixed], neg[mixed]
    # edge e goes from corner e to corner e+1 (CCW); it is crossed when the signs differ
    enter = np.zeros((len(tri), 3), bool)  # positive -> negative along the CCW walk
    leave = np.zeros((len(tri), 3), bool)
    for e in range(3):
        n0, n1 = neg[:, e], neg[:, (e + 1) % 3]
        enter[:, e] = ~n0 & n1
        leave[:, e] = n0 & ~n1
    e_in = np.argmax(enter, axis=1)
    e_out = np.argmax(leave, axis=1)
    r = np.arange(len(tri))
    pairs = np.empty((len(tri), 2, 2), np.int64)
    pairs[:, 0, 0] = tri[r, e_in]
    pairs[:, 0, 1] = tri[r, (e_in + 1) % 3]
    pairs[:, 1, 0] = tri[r, e_out]
    pairs[:, 1, 1] = tri[r, (e_out + 1) % 3]
    return ids, pairs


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
    reach = 1.5 * adj
    cell = max(float(reach.max()), 1e-300)
    key = np.floor(pts / cell).astype(np.int64)
    buckets = {}
    for i, k in enumerate(map(tuple, key)):
        buckets.setdefault(k, []).append(i)
    best = {}
    for (kx, ky), members in buckets.items():
        near = np.array([j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in buckets.get((kx + dx, ky + dy), ())])
        for i in members:
            d = np.hypot(*(pts[near] - pts[i]).T)
            ok = (
                (near > i)
                & (d > 0)
                & (d < np.minimum(reach[i], reach[near]))
                & ~((line[near] == line[i]) & (np.abs(near - i) <= 3))
            )
            for j, dj in zip(near[ok], d[ok]):
                best[(i, int(j))] = float(dj)
    if not best:
        return pts
    out = pts.copy()
    moved = set()
    joined = []
    for (i, j), dij in sorted(best.items(), key=lambda kv: kv[1]):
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


@njit
def _isolation_kernel(tree, xy, h, reach, out):
    """Euclidean distance to the nearest other point, divided by h, capped at ``reach``.

    A first query of half-side min(reach, 1)·h settles almost every point of a dense set (the
    nearest point inside a box closer than its half-side is the true nearest); the others are
    queried again with the full reach."""
    buf = np.empty(64, np.int64)
    first = min(reach, 1.0)
    for k in range(xy.shape[0]):
        best, buf = _nearest_in_box(tree, xy, h, k, first * h[k], buf)
        if best > first:
            best, buf = _nearest_in_box(tree, xy, h, k, reach * h[k], buf)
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
    _isolation_kernel(_point_index(xy).tree, xy, _point_sizes(field, xy), float(reach), out)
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
                pi2 = np.empty(cap, np.int64)
                pj2 = np.empty(cap, np.int64)
                pd2 = np.empty(cap)
                pi2[:m] = pi[:m]
                pj2[:m] = pj[:m]
                pd2[:m] = pd[:m]
                pi, pj, pd = pi2, pj2, pd2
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
    arrays["meta"] = np.array(json.dumps(meta))
    write_atomic(path, lambda f: np.savez_compressed(f, **arrays))
    return meta
