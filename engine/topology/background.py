"""The background triangulation of a metric field (P1 mesh, grid, graded grid for analytic fields) on which the topology is computed.

Part of :mod:`engine.topology` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, searchsorted_left
from ..eigen import anisotropy as tensor_anisotropy
from ..errors import ParameterError
from ..fields import INTERP_LOG, GridField, P1Field
from ..io import grid_triangles
from .common import DEFAULT_CELLS_PER_SIZE, MAX_BACKGROUND_CELLS_PER_AXIS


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
    """engine.eigen.anisotropy of rows (m11, m12, m22), 0 where the trace is not positive."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(0.5 * (m[:, 0] + m[:, 2]) > 0, tensor_anisotropy(m), 0.0)


def grid_neighbours(nx, ny):
    """Neighbours (T, 3) of :func:`engine.io.grid_triangles` ``(ny, nx)`` (opposite each corner;
    -1 on the boundary).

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


@njit
def _graded_nodes(lo, hi, sizes_at, coords, cells_per_size, max_step, max_nodes):
    """The marching of :func:`_graded_axis`: nodes from ``lo`` until ``hi`` is reached (or
    ``max_nodes`` + 1 of them), each step the smaller probe size around x / cells_per_size."""
    span = hi - lo
    out = np.empty(max_nodes + 2)
    out[0] = lo
    n = 1
    x = lo
    while x < hi:
        k = min(max(searchsorted_left(coords, x) - 1, 0), len(coords) - 2)
        h = min(sizes_at[k], sizes_at[k + 1])
        step = min(max_step, h / cells_per_size) if np.isfinite(h) and h > 0 else max_step
        step = max(step, span * 1e-6)
        x = x + step
        out[n] = min(x, hi)
        n += 1
        if n > max_nodes:
            break
    return out[:n].copy()


def _graded_axis(lo, hi, sizes_at, coords, cells_per_size, min_cells):
    """Nodes on [lo, hi] spaced by (local size along the axis) / cells_per_size.

    ``sizes_at`` (m,) are the smallest sizes along the axis over the probe lines at ``coords``;
    the step at x uses the smaller of the sizes of the two probes around x (conservative).
    """
    span = hi - lo
    xs = _graded_nodes(
        float(lo),
        float(hi),
        np.ascontiguousarray(sizes_at, np.float64),
        np.ascontiguousarray(coords, np.float64),
        float(cells_per_size),
        span / min_cells,
        10 * MAX_BACKGROUND_CELLS_PER_AXIS,
    )
    if len(xs) > 1 and xs[-1] - xs[-2] < 0.25 * (xs[-2] - xs[max(len(xs) - 3, 0)]):
        xs = np.delete(xs, len(xs) - 2)  # avoid a sliver cell at the end
    return xs


def graded_background(field, cells_per_size=DEFAULT_CELLS_PER_SIZE, min_cells=64, probes=129):
    """A rectilinear background grid over ``field.bbox`` graded by the local target sizes.

    The x spacing follows the size along x, 1/√m11 (for Eq. 13 exactly h1(x)), minimised over
    each probe column; the y spacing follows 1/√m22 the same way. ``cells_per_size`` cells per
    size, at least ``min_cells`` cells per axis, at most MAX_BACKGROUND_CELLS_PER_AXIS (the
    density is lowered to fit). Nodes outside the domain are dropped with their triangles.

    The sizes are those of the field at size scale 1: M/s² has the eigenvectors, degenerate
    points and curves of M, so the grid that finds them does not refine with the scale (at
    ``--size-scale 0.25`` it had 16 times the nodes, 1.25M for eq12, and the topology took half
    of the trace and 1 GB).
    """
    if not (cells_per_size > 0):
        raise ParameterError(f"cells per size must be positive, got {cells_per_size!r}")
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    px = np.linspace(x0, x1, probes)
    py = np.linspace(y0, y1, probes)
    X, Y = np.meshgrid(px, py)
    m = field.metric(np.stack([X.ravel(), Y.ravel()], axis=1)).reshape(probes, probes, 3)
    scale = float(getattr(field, "size_scale", 1.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        hx = 1.0 / (scale * np.sqrt(m[..., 0]))  # sizes at scale 1 (M is scaled by 1/s²)
        hy = 1.0 / (scale * np.sqrt(m[..., 2]))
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
    tris = grid_triangles(len(ys), len(xs))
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
        stored = fd.tens
        log = fd.iparams[1] == INTERP_LOG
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
            neighbours=fd.neigh,
        )
    if isinstance(field, GridField):
        ny, nx = field.shape
        x0, y0 = field.origin
        dx, dy = field.spacing
        X, Y = np.meshgrid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
        nodes = np.stack([X.ravel(), Y.ravel()], axis=1)
        log = field.data.iparams[1] == INTERP_LOG
        bg = Background(
            nodes,
            grid_triangles(ny, nx),
            field.data.tens,
            log=log,
            linear_deviator=False,
            anisotropy=_anisotropy_rows(field.tensors.reshape(-1, 3)),
            kind="grid",
            neighbours=grid_neighbours(nx, ny),
        )
        return bg
    return graded_background(field, cells_per_size=cells_per_size)
