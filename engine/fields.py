"""2-D Riemannian metric fields: analytic (paper Eqs. 11-13), P1 on triangle meshes, bilinear grids.

A field answers three questions, from Python and from numba kernels alike:
``inside(x, y)``, the tensor ``M(x, y)`` (Euclidean coordinates; M has units of 1/length², so
a vector d has metric length √(dᵀ M d)), and its bounding box.

Tensors are stored as rows (m11, m12, m22). Target sizes are h_i = λ_i^(-1/2) (Euclidean).
``size_scale`` s multiplies every target size by s, i.e. the field returns M / s².

Kernels see a field as one :class:`FieldData` namedtuple (:attr:`MetricField.data`)::

    (iparams int64 (4,)    [kind, interpolation, nx, ny],
     fparams float64 (8,)  [1/s², eps, x0, y0, dx, dy, 0, 0] (grid); P1: [1/s², 0, bounding box
                           xmin, ymin, xmax, ymax (padded), 1, 0]: outside it is outside,
     verts   float64 (N, 2)  mesh vertices (P1) — empty otherwise,
     tris    int64 (T, 3)    counter-clockwise triangles (P1),
     tens    float64 (N, 3)  tensors at vertices / grid nodes (log-tensors if interpolation=log),
     neigh   int64 (T, 3)    triangle across the edge opposite each corner, -1 on the boundary,
     vtri    int64 (N,)      one triangle incident to each vertex (-1 if unused),
     then the arrays of the vertices' spatial tree (engine.spatial), flattened:
     node_box, node_child, node_head, item_xy, item_next, counts)

Kernels read it by name (``fd.tens``, ``fd.iparams[0]``).

(Flat on purpose: passing a nested tuple of arrays into a non-inlined numba function costs
hundreds of nanoseconds per call, which is per integration stage here.)

The kernel entry point is :func:`metric_at` ``(fd, x, y, hint) -> (inside, m11, m12, m22)``;
``hint`` is a one-element int64 array holding the last triangle found (walk start). It is
inlined into its callers with the filled metric's blend (engine.crossfield_kernel.filled_at),
but only its dispatch on the kind: analytic fields then call the scalar :func:`analytic_at`,
P1 and grid fields :func:`interpolated_at` (one call per stage, small next to the point
location; inlining all of it cost seconds of compilation per site, and inlining
interpolated_at alone made the P1 peer trace 17 % slower, paired, though a loop of
evaluations ran 0.3 µs a point faster). A call that takes the whole field-data tuple costs
about 0.3 µs (13 arrays passed): the blend, inlined, calls only the line field's interpolation,
with the few arrays it reads.
"""

import json
import math
from collections import namedtuple

import numpy as np

from ._jit import borrowed, njit, njit_borrowing, njit_inline, njit_inner
from .barycentric import barycentric
from .crossfield_kernel import filled_at
from .errors import MetricError, ParameterError
from .spatial import SpatialIndex, nearest_in, new_tree

FieldData = namedtuple(
    "FieldData", "iparams fparams verts tris tens neigh vtri node_box node_child node_head item_xy item_next counts"
)

KIND_EQ11, KIND_EQ12, KIND_EQ13, KIND_P1, KIND_GRID = 0, 1, 2, 10, 11
INTERP_LINEAR, INTERP_LOG = 0, 1
INTERPOLATIONS = {"linear": INTERP_LINEAR, "log": INTERP_LOG}

ANALYTIC = {
    "eq11": (KIND_EQ11, "isotropic metric of paper Eq. 11 (h(y) piecewise, size 0.05 to 1)"),
    "eq12": (KIND_EQ12, "Eq. 11 made slightly anisotropic, paper Eq. 12 (--eps, default 0.01)"),
    "eq13": (KIND_EQ13, "anisotropic diagonal metric of paper Eq. 13 (h1(x), h2(y)); degenerate curves"),
}
ANALYTIC_BBOX = (0.0, 0.0, 7.0, 9.0)


# ----------------------------------------------------------------------------------------------
# analytic size functions (paper §4.1), Euclidean sizes
# ----------------------------------------------------------------------------------------------
@njit_inline
def h_eq11(y):
    """Target size h(y) of Eq. 11 on y in [0, 9]."""
    if y <= 2.0:
        return 1.0 - 19.0 * y / 40.0
    if y <= 4.5:
        return 20.0 ** ((2.0 * y - 9.0) / 5.0)
    if y <= 7.0:
        return 5.0 ** ((9.0 - 2.0 * y) / 5.0)
    return 0.2 + (y - 7.0) ** 4 / 20.0


@njit_inline
def h1_eq13(x):
    """Target size h1(x) of Eq. 13 on x in [0, 7]."""
    if x <= 2.0:
        return 1.0 - 19.0 * x / 40.0
    if x <= 3.5:
        return 20.0 ** ((2.0 * x - 7.0) / 3.0)
    if x <= 5.0:
        return 5.0 ** ((7.0 - 2.0 * x) / 3.0)
    return 0.2 + (x - 5.0) ** 4 / 20.0


@njit_inline
def h2_eq13(y):
    """Target size h2(y) of Eq. 13 (the same profile as Eq. 11's h)."""
    return h_eq11(y)


# ----------------------------------------------------------------------------------------------
# kernels
# ----------------------------------------------------------------------------------------------
@njit_inner
def sym_exp(a11, a12, a22):
    """exp of a symmetric 2×2 matrix, via its deviator: e^t (cosh r I + sinh(r)/r D)."""
    t = 0.5 * (a11 + a22)
    a = 0.5 * (a11 - a22)
    r = np.sqrt(a * a + a12 * a12)
    et = np.exp(t)
    c = np.cosh(r)
    s = np.sinh(r) / r if r > 1e-300 else 1.0
    return et * (c + s * a), et * s * a12, et * (c - s * a)


@njit_inner
def sym_log(m11, m12, m22):
    """log of a symmetric positive-definite 2×2 matrix (inverse of :func:`sym_exp`)."""
    t = 0.5 * (m11 + m22)
    a = 0.5 * (m11 - m22)
    r = np.sqrt(a * a + m12 * m12)
    l1 = np.log(t + r)
    l2 = np.log(t - r)
    mean = 0.5 * (l1 + l2)
    half = 0.5 * (l1 - l2)
    if r > 1e-300 * t:
        s = half / r
    else:
        s = 1.0 / t
    return mean + s * a, s * m12, mean - s * a


@njit_borrowing
def _walk(verts, tris, neigh, start, x, y, max_steps):
    """Visibility walk from triangle ``start`` towards (x, y).

    Returns (triangle, w0, w1, w2) with the triangle containing the point, or (-1, ...) if the
    walk left the mesh through a boundary edge or ran out of steps.
    """
    t = start
    eps = -1e-12
    for _ in range(max_steps):
        w0, w1, w2 = barycentric(verts, tris, t, x, y)
        if w0 >= eps and w1 >= eps and w2 >= eps:
            return t, w0, w1, w2
        k = 0
        wm = w0
        if w1 < wm:
            k = 1
            wm = w1
        if w2 < wm:
            k = 2
        nt = neigh[t, k]
        if nt < 0:
            # try the other negative edge before giving up (walk along a concave boundary)
            alt = -1
            for kk in range(3):
                if kk != k and neigh[t, kk] >= 0:
                    wk = w0 if kk == 0 else (w1 if kk == 1 else w2)
                    if wk < eps:
                        alt = neigh[t, kk]
            if alt < 0:
                return -1, 0.0, 0.0, 0.0
            nt = alt
        t = nt
    return -1, 0.0, 0.0, 0.0


# Walk lengths (triangles) of the point location; typed constants, one compiled _walk.
WALK_FROM_HINT = np.int64(16)  # from the last triangle found (when the point is near it)
WALK_FROM_LEAF = np.int64(16)  # from a triangle of a vertex in the point's quadtree leaf
WALK_FROM_NEAREST = np.int64(256)  # from a triangle of the nearest vertex
HINT_REACH = 6.0  # the hint is tried if the point is within this many of its edges


@njit_inline
def locate(fd, x, y, hint):
    """Triangle containing (x, y) in a P1 field and its barycentrics; (-1, ...) if outside.

    Walks from ``hint[0]`` (the last triangle found) when the point is near it, else (or if
    that fails) from a triangle of a vertex in the point's leaf of the vertex quadtree, then
    from a triangle of the nearest vertex; updates ``hint[0]`` on success.
    """
    return locate_in(
        fd.verts,
        fd.tris,
        fd.neigh,
        fd.vtri,
        fd.node_box,
        fd.node_child,
        fd.node_head,
        fd.item_xy,
        fd.item_next,
        fd.counts,
        x,
        y,
        hint,
    )


@njit_borrowing
def _leaf_vertex(node_box, node_child, node_head, x, y):
    """A vertex in the quadtree leaf holding (x, y) (-1 if that leaf is empty): one descent, no
    search; a walk from there is a few triangles long."""
    node = 0
    while node_child[node] >= 0:
        half = 0.5 * node_box[node, 2]
        q = 0
        if x >= node_box[node, 0] + half:
            q += 1
        if y >= node_box[node, 1] + half:
            q += 2
        node = node_child[node] + q
    return node_head[node]


@njit_borrowing
def locate_in(verts, tris, neigh, vtri, node_box, node_child, node_head, vitem_xy, vitem_next, vcounts, x, y, hint):
    """:func:`locate` on arrays passed one by one.

    Point location costs memory traffic (a walk step touches a triangle, its vertices and its
    neighbours): most calls are integration stages a fraction of a triangle from the last one,
    so the hint settles them in a step or two; a point far from the hint (a seed popped from
    the heap, a probe) goes through the vertex quadtree instead of a long walk."""
    ntri = tris.shape[0]
    if ntri == 0:
        return -1, 0.0, 0.0, 0.0
    h = hint[0]
    if h >= 0 and h < ntri:
        i0, i1 = tris[h, 0], tris[h, 1]
        ex, ey = verts[i1, 0] - verts[i0, 0], verts[i1, 1] - verts[i0, 1]
        px, py = x - verts[i0, 0], y - verts[i0, 1]
        if px * px + py * py <= (HINT_REACH * HINT_REACH) * (ex * ex + ey * ey):
            t, w0, w1, w2 = _walk(verts, tris, neigh, h, x, y, WALK_FROM_HINT)
            if t >= 0:
                hint[0] = t
                return t, w0, w1, w2
    if vcounts[1] == 0:
        return -1, 0.0, 0.0, 0.0
    v = _leaf_vertex(node_box, node_child, node_head, x, y)
    if v >= 0 and vtri[v] >= 0:
        t, w0, w1, w2 = _walk(verts, tris, neigh, vtri[v], x, y, WALK_FROM_LEAF)
        if t >= 0:
            hint[0] = t
            return t, w0, w1, w2
    v = nearest_in(node_box, node_child, node_head, vitem_xy, vitem_next, vcounts, x, y)
    if v < 0 or vtri[v] < 0:
        return -1, 0.0, 0.0, 0.0
    t, w0, w1, w2 = _walk(verts, tris, neigh, vtri[v], x, y, WALK_FROM_NEAREST)
    if t >= 0:
        hint[0] = t
    return t, w0, w1, w2


@njit_inline
def _grid_eval(fd, x, y):
    """Bilinear interpolation on a node grid; returns (inside, t11, t12, t22)."""
    ip, fp, tens = fd.iparams, fd.fparams, fd.tens
    nx, ny = ip[2], ip[3]
    x0, y0, dx, dy = fp[2], fp[3], fp[4], fp[5]
    u = (x - x0) / dx
    v = (y - y0) / dy
    if not (u >= 0.0 and v >= 0.0 and u <= nx - 1 and v <= ny - 1):
        return False, 0.0, 0.0, 0.0
    i = min(int(u), nx - 2)
    j = min(int(v), ny - 2)
    fu = u - i
    fv = v - j
    k00 = j * nx + i
    k10 = k00 + 1
    k01 = k00 + nx
    k11 = k01 + 1
    w00 = (1 - fu) * (1 - fv)
    w10 = fu * (1 - fv)
    w01 = (1 - fu) * fv
    w11 = fu * fv
    t11 = w00 * tens[k00, 0] + w10 * tens[k10, 0] + w01 * tens[k01, 0] + w11 * tens[k11, 0]
    t12 = w00 * tens[k00, 1] + w10 * tens[k10, 1] + w01 * tens[k01, 1] + w11 * tens[k11, 1]
    t22 = w00 * tens[k00, 2] + w10 * tens[k10, 2] + w01 * tens[k01, 2] + w11 * tens[k11, 2]
    return True, t11, t12, t22


@njit_inline
def metric_at(fd, x, y, hint):
    """(inside, m11, m12, m22) of the field at (x, y); M is scaled by 1/size_scale².

    Inlined where it is called per integration stage; only the dispatch on the kind is
    inlined, the analytic formulas and the interpolation are compiled once each."""
    kind = fd.iparams[0]
    if kind <= KIND_EQ13:
        ok, m11, m12, m22 = analytic_at(kind, fd.fparams[0], fd.fparams[1], x, y)
    else:
        ok, m11, m12, m22 = interpolated_at(fd, x, y, hint)
    if ok and fd.tens.shape[1] > 3:  # a filled field (engine.crossfield): M' below α₁
        return filled_at(fd, x, y, hint, m11, m12, m22)
    return ok, m11, m12, m22


@njit_inner
def analytic_at(kind, scale, eps, x, y):
    """(inside, m11, m12, m22) of the analytic metric ``kind`` (Eqs. 11-13) times ``scale``."""
    if not (x >= 0.0 and x <= 7.0 and y >= 0.0 and y <= 9.0):
        return False, 0.0, 0.0, 0.0
    if kind == KIND_EQ13:
        h1 = h1_eq13(x)
        h2 = h2_eq13(y)
        return True, scale / (h1 * h1), 0.0, scale / (h2 * h2)
    h = h_eq11(y)
    m = scale / (h * h)
    if kind == KIND_EQ11:
        return True, m, 0.0, m
    e = 1.0 + eps
    return True, m, 0.0, m / (e * e)


@njit_borrowing
def interpolated_at(fd, x, y, hint):
    """(inside, m11, m12, m22) of a P1 or grid field (linear, or log-Euclidean: exp of the
    interpolated log-tensors), scaled by 1/size_scale²."""
    ip, fp = fd.iparams, fd.fparams
    if ip[0] == KIND_P1:
        if fp[6] > 0.0 and not (x >= fp[2] and y >= fp[3] and x <= fp[4] and y <= fp[5]):
            return False, 0.0, 0.0, 0.0
        t, w0, w1, w2 = locate(fd, x, y, hint)
        if t < 0:
            return False, 0.0, 0.0, 0.0
        tris, tens = fd.tris, fd.tens
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        t11 = w0 * tens[a, 0] + w1 * tens[b, 0] + w2 * tens[c, 0]
        t12 = w0 * tens[a, 1] + w1 * tens[b, 1] + w2 * tens[c, 1]
        t22 = w0 * tens[a, 2] + w1 * tens[b, 2] + w2 * tens[c, 2]
    else:
        ok, t11, t12, t22 = _grid_eval(fd, x, y)
        if not ok:
            return False, 0.0, 0.0, 0.0
    if ip[1] == INTERP_LOG:
        t11, t12, t22 = sym_exp(t11, t12, t22)
    scale = fp[0]
    return True, scale * t11, scale * t12, scale * t22


@njit_borrowing
def metric_at_cold(fd, x, y, hint):
    """:func:`metric_at` as an ordinary (not inlined) function, for paths that are not per
    integration stage: one compiled copy instead of one per call site."""
    return metric_at(fd, x, y, hint)


@njit
def _metric_many(fd, xy, out, inside):
    fd = borrowed(fd)  # see engine._jit.borrowed
    hint = np.zeros(1, np.int64)
    for k in range(xy.shape[0]):
        ok, m11, m12, m22 = metric_at_cold(fd, xy[k, 0], xy[k, 1], hint)
        inside[k] = ok
        out[k, 0] = m11
        out[k, 1] = m12
        out[k, 2] = m22


@njit
def _locate_many(fd, xy, tri, w):
    """Triangle holding each point of ``xy`` (-1 outside) and its barycentrics (P1 fields)."""
    fd = borrowed(fd)  # see engine._jit.borrowed
    hint = np.zeros(1, np.int64)
    for k in range(xy.shape[0]):
        t, w0, w1, w2 = locate(fd, xy[k, 0], xy[k, 1], hint)
        tri[k] = t
        w[k, 0], w[k, 1], w[k, 2] = w0, w1, w2


@njit
def _log_rows(tens, out):
    for k in range(tens.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = sym_log(tens[k, 0], tens[k, 1], tens[k, 2])


# ----------------------------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------------------------
def spd_violations(tensors):
    """Boolean mask of rows (m11, m12, m22) that are NaN/inf or not positive-definite.

    Judged relative to each tensor's scale: a row is divided by the power of two nearest its
    largest entry (exact in floating point) before det > 1e-13·m11·m22 is tested, so that
    diag(1e300, 1e300) and diag(1e-300, 1e-300) are SPD (the products would overflow or
    underflow otherwise); for other tensors the test is bit for bit the unscaled one.
    """
    t = np.ascontiguousarray(tensors, dtype=np.float64).reshape(-1, 3)
    bad = np.empty(len(t), np.bool_)
    _spd_violations_kernel(t, bad)
    return bad


@njit
def _spd_violations_kernel(t, bad):
    """:func:`spd_violations` row by row (one pass, no temporaries: 1M rows in milliseconds)."""
    for i in range(t.shape[0]):
        a, b, c = t[i, 0], t[i, 1], t[i, 2]
        if not (np.isfinite(a) and np.isfinite(b) and np.isfinite(c)):
            bad[i] = True
            continue
        big = max(abs(a), abs(b), abs(c))
        s = math.ldexp(1.0, math.frexp(big if big > 0 else 1.0)[1])
        m11, m12, m22 = a / s, b / s, c / s
        det = m11 * m22 - m12 * m12
        bad[i] = not (m11 > 0) or not (m22 > 0) or not (det > 1e-13 * m11 * m22)


def sqrt_det(tensors):
    """√det of rows (m11, m12, m22), computed as √m11·√(m22 − m12²/m11) so that huge and tiny
    SPD tensors do not overflow or underflow; NaN where not positive-definite."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    with np.errstate(all="ignore"):
        m11 = t[:, 0]
        schur = t[:, 2] - (t[:, 1] / m11) * t[:, 1]
        out = np.sqrt(m11) * np.sqrt(schur)
    return np.where((m11 > 0) & (schur >= 0), out, np.nan)


def check_spd(tensors, where, positions=None, prefix=""):
    """Raise :class:`MetricError` naming how many tensors are bad and the first one.

    ``where(i)`` formats the location of row i (e.g. "vertex 12" or "grid node (3, 4)").
    """
    bad = spd_violations(tensors)
    n_bad = int(bad.sum())
    if n_bad:
        i = int(np.flatnonzero(bad)[0])
        t = np.asarray(tensors)[i]
        kind = "NaN or infinite" if not np.isfinite(t).all() else "not symmetric positive-definite"
        pos = ""
        if positions is not None:
            pos = " at (x, y) = (%.6g, %.6g)" % tuple(np.asarray(positions)[i][:2])
        raise MetricError(
            f"{prefix}{n_bad} of {len(bad)} metric tensors are NaN/infinite or not symmetric "
            f"positive-definite; the first is {where(i)}{pos}: (m11, m12, m22) = "
            f"({t[0]:.6g}, {t[1]:.6g}, {t[2]:.6g}) is {kind}"
        )


def sample_on_grid(field, cells_per_unit):
    """The field's metric at the nodes of a regular grid over its bounding box.

    ``cells_per_unit`` grid cells per Euclidean length unit (at least 1 cell per side).
    Returns (vertices (ny·nx, 2) row-major with x fastest, (ny, nx), tensors (ny·nx, 3)).
    """
    n = float(cells_per_unit)
    if not (np.isfinite(n) and n > 0):
        raise ParameterError(f"cells per unit must be a positive number, got {cells_per_unit!r}")
    xmin, ymin, xmax, ymax = (float(v) for v in field.bbox)
    nx = int(round((xmax - xmin) * n)) + 1
    ny = int(round((ymax - ymin) * n)) + 1
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, max(nx, 2)), np.linspace(ymin, ymax, max(ny, 2)))
    xy = np.stack([gx.ravel(), gy.ravel()], axis=1)
    return xy, gx.shape, field.metric(xy)


def _check_size_scale(size_scale):
    s = float(size_scale)
    if not (np.isfinite(s) and s > 0):
        raise ParameterError(f"size_scale must be a positive number, got {size_scale!r}")
    return s


_EMPTY_F2 = np.zeros((0, 2))
_EMPTY_F3 = np.zeros((0, 3))
_EMPTY_I3 = np.zeros((0, 3), np.int64)
_EMPTY_I1 = np.zeros(0, np.int64)


def _field_data(
    iparams, fparams, verts=_EMPTY_F2, tris=_EMPTY_I3, tens=_EMPTY_F3, neigh=_EMPTY_I3, vtri=_EMPTY_I1, tree=None
):
    """A :class:`FieldData`; ``tree`` is the vertices' quadtree (P1), an empty one otherwise."""
    if tree is None:
        tree = new_tree((0.0, 0.0, 1.0, 1.0), item_capacity=1, node_capacity=1)
    return FieldData(
        iparams,
        fparams,
        verts,
        tris,
        tens,
        neigh,
        vtri,
        tree.node_box,
        tree.node_child,
        tree.node_head,
        tree.item_xy,
        tree.item_next,
        tree.counts,
    )


# ----------------------------------------------------------------------------------------------
# Python classes
# ----------------------------------------------------------------------------------------------
class MetricField:
    """Base class. Subclasses fill :attr:`data` (the kernel tuple), :attr:`bbox` and :attr:`name`.

    Attributes
    ----------
    data : FieldData    the arrays numba kernels read (see module docstring)
    bbox : ndarray (4,) xmin, ymin, xmax, ymax (Euclidean)
    name : str          what the field is (built-in name or file)
    size_scale : float  target sizes are multiplied by this (M / s²)
    """

    kind = None
    name = "metric"
    size_scale = 1.0

    def metric(self, xy):
        """Tensors (n, 3) = (m11, m12, m22) at points (n, 2); NaN rows outside the domain."""
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.empty((len(xy), 3))
        inside = np.empty(len(xy), np.bool_)
        _metric_many(self.data, xy, out, inside)
        out[~inside] = np.nan
        return out

    def inside(self, xy):
        """Boolean (n,) — is each point (n, 2) inside the domain."""
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
        out = np.empty((len(xy), 3))
        inside = np.empty(len(xy), np.bool_)
        _metric_many(self.data, xy, out, inside)
        return inside

    def with_size_scale(self, size_scale):
        """The same field with every target size multiplied by ``size_scale`` (M / s²)."""
        s = _check_size_scale(size_scale)
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        fparams = self.data.fparams.copy()
        fparams[0] = 1.0 / (s * s)
        new.data = self.data._replace(fparams=fparams)
        new.size_scale = s
        return new

    def describe(self):
        """JSON-serialisable description (goes into the output's ``meta``)."""
        return {"name": self.name, "kind": type(self).__name__, "size_scale": self.size_scale}

    def unit_cells(self, samples=256):
        """About ∫ √det M over the domain (size scale included): the number of unit cells of the
        pseudo-mesh, and so a measure of the work of tracing it, known before any tracing.

        This base version samples the centres of a samples × samples grid over the bounding
        box; P1 and grid fields integrate over their own triangles / cells instead (exact for
        what they store, whatever their grading).
        """
        x0, y0, x1, y1 = (float(v) for v in self.bbox)
        dx, dy = (x1 - x0) / samples, (y1 - y0) / samples
        i = np.arange(samples) + 0.5
        gx, gy = np.meshgrid(x0 + dx * i, y0 + dy * i)
        m = self.metric(np.column_stack([gx.ravel(), gy.ravel()]))
        with np.errstate(all="ignore"):
            d = np.nan_to_num(sqrt_det(m), nan=0.0)
            return float(d.sum() * dx * dy)

    def __repr__(self):
        return f"<{type(self).__name__} {self.name!r} bbox={tuple(np.round(self.bbox, 6))}>"


class AnalyticField(MetricField):
    """Built-in analytic metrics of the paper, evaluated exactly on [0, 7] × [0, 9].

    ``eq11``: M = h(y)⁻² I (isotropic). ``eq12``: M = h⁻² diag(1, (1+eps)⁻²), so major lines are
    horizontal. ``eq13``: M = diag(h1(x)⁻², h2(y)⁻²).
    """

    def __init__(self, name, eps=0.01, size_scale=1.0):
        if name not in ANALYTIC:
            raise ParameterError(f"unknown analytic metric {name!r}; built-ins are: {', '.join(ANALYTIC)}")
        eps = float(eps)
        if not (np.isfinite(eps) and eps > -1.0):
            raise ParameterError(f"--eps must be a number > -1, got {eps!r}")
        s = _check_size_scale(size_scale)
        self.name = name
        self.eps = eps
        self.size_scale = s
        self.bbox = np.array(ANALYTIC_BBOX)
        ip = np.array([ANALYTIC[name][0], INTERP_LINEAR, 0, 0], np.int64)
        fp = np.zeros(8)
        fp[0] = 1.0 / (s * s)
        fp[1] = eps
        self.data = _field_data(ip, fp)

    def describe(self):
        d = super().describe()
        if self.name == "eq12":
            d["eps"] = self.eps
        return d


@njit
def _edge_neighbours(tris, n_vertices, neigh):
    """Fill ``neigh`` (T, 3) = the triangle across the edge opposite corner k (−1: boundary).

    Half-edges are bucketed by their lower vertex (a counting sort, O(T)); within a bucket
    (a vertex's few edges) the two half-edges of an edge are matched by their upper vertex.
    Returns (lo, hi) of the smallest edge shared by more than two triangles, or (−1, −1).
    """
    T = tris.shape[0]
    ptr = np.zeros(n_vertices + 1, np.int64)
    for t in range(T):
        for k in range(3):
            a, b = tris[t, (k + 1) % 3], tris[t, (k + 2) % 3]
            ptr[min(a, b) + 1] += 1
    for v in range(n_vertices):
        ptr[v + 1] += ptr[v]
    fill = ptr[:-1].copy()
    upper = np.empty(3 * T, np.int64)
    half = np.empty(3 * T, np.int64)  # 3·t + k
    for t in range(T):
        for k in range(3):
            a, b = tris[t, (k + 1) % 3], tris[t, (k + 2) % 3]
            lo = min(a, b)
            j = fill[lo]
            fill[lo] += 1
            upper[j] = max(a, b)
            half[j] = 3 * t + k
    bad_lo, bad_hi = -1, -1
    for v in range(n_vertices):
        for i in range(ptr[v], ptr[v + 1]):
            if half[i] < 0:
                continue
            count = 1
            for j in range(i + 1, ptr[v + 1]):
                if upper[j] == upper[i] and half[j] >= 0:
                    count += 1
                    if count == 2:
                        ti, ki, tj, kj = half[i] // 3, half[i] % 3, half[j] // 3, half[j] % 3
                        neigh[ti, ki] = tj
                        neigh[tj, kj] = ti
                        half[j] = -1
            if count > 2 and (bad_lo < 0 or upper[i] < bad_hi):
                bad_lo, bad_hi = v, upper[i]
        if bad_lo >= 0:
            break  # buckets come in increasing lower vertex: this one holds the smallest edge
    return bad_lo, bad_hi


def triangle_neighbours(tris, index_base=0):
    """(T, 3) array: the triangle across the edge opposite corner k, -1 on the boundary.

    Also raises :class:`MetricError` for non-manifold edges (shared by more than 2 triangles),
    naming the (smallest such) edge's vertices counted from ``index_base``.
    """
    tris = np.ascontiguousarray(tris, dtype=np.int64).reshape(-1, 3)
    T = len(tris)
    neigh = np.full((T, 3), -1, np.int64)
    if T == 0:
        return neigh
    lo, hi = _edge_neighbours(tris, int(tris.max()) + 1, neigh)
    if lo >= 0:
        raise MetricError(
            f"edge between vertices {lo + index_base} and {hi + index_base} is shared by more than "
            "two triangles (non-manifold mesh)"
        )
    return neigh


def regular_grid_of(vertices, triangles, rtol=1e-5):
    """((ny, nx), origin, spacing) if the P1 mesh is a node lattice, else None.

    A lattice: the vertices, in order, are origin + (i·dx, j·dy) for j < ny, i < nx (row-major,
    x fastest; ``dx``, ``dy`` > 0; to within ``rtol`` of the extent, which float32 coordinates
    keep), and there are 2·(nx − 1)·(ny − 1) triangles, each inside one lattice cell (the cells
    split in two). Such a mesh (an image or a grid imported into Blender) is then traced as a
    :class:`GridField` over the same nodes, as the command line traces the file: the same
    output, and a cross field solved on a subsampled grid (GRID_MAX_NODES).
    """
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    t = np.asarray(triangles).reshape(-1, 3)
    n = len(v)
    if n < 4:
        return None
    y0 = v[0, 1]
    ext = max(float(np.ptp(v[:, 0])), float(np.ptp(v[:, 1])), 1e-300)
    tol = rtol * ext
    row = np.flatnonzero(np.abs(v[:, 1] - y0) > tol)
    nx = int(row[0]) if len(row) else n
    if nx < 2 or n % nx or n // nx < 2:
        return None
    ny = n // nx
    if len(t) != 2 * (nx - 1) * (ny - 1):
        return None
    x0 = v[0, 0]
    dx = (v[nx - 1, 0] - x0) / (nx - 1)
    dy = (v[(ny - 1) * nx, 1] - y0) / (ny - 1)
    if not (dx > 0 and dy > 0):
        return None
    j, i = np.divmod(np.arange(n), nx)
    if np.abs(v[:, 0] - (x0 + i * dx)).max() > tol or np.abs(v[:, 1] - (y0 + j * dy)).max() > tol:
        return None
    ti, tj = t % nx, t // nx  # every triangle's corners within one cell
    if (np.ptp(ti, axis=1) > 1).any() or (np.ptp(tj, axis=1) > 1).any():
        return None
    return (ny, nx), (float(x0), float(y0)), (float(dx), float(dy))


class P1Field(MetricField):
    """Metric given at the vertices of a triangle mesh, interpolated linearly inside triangles.

    Parameters
    ----------
    vertices : (N, 2) float     Euclidean vertex positions
    triangles : (T, 3) int      vertex indices (any orientation; stored counter-clockwise)
    tensors : (N, 3) float      (m11, m12, m22) per vertex, symmetric positive-definite
    interpolation : "linear" (term by term, the paper's) or "log" (log-Euclidean)
    size_scale : float          target sizes × s (M / s²)
    name : str                  where the field came from (file name), for messages and meta
    index_base : int            how messages number vertices and triangles (0; files read
                                from a format that counts from 1, such as Medit, give 1)

    The domain is the union of the triangles, so holes (an airfoil) stay holes. Inputs are
    copied, never modified.
    """

    def __init__(self, vertices, triangles, tensors, interpolation="linear", size_scale=1.0, name="mesh", index_base=0):
        base = int(index_base)
        verts = np.array(vertices, dtype=np.float64)
        if verts.ndim != 2 or verts.shape[1] < 2:
            raise MetricError(f"{name}: vertices must be an (N, 2) array, got shape {verts.shape}")
        verts = np.ascontiguousarray(verts[:, :2])
        tris = np.array(triangles, dtype=np.int64).reshape(-1, 3)
        tens = np.array(tensors, dtype=np.float64)
        if tens.ndim != 2 or tens.shape != (len(verts), 3):
            raise MetricError(
                f"{name}: tensors must be an (N, 3) array of (m11, m12, m22) with N = {len(verts)} "
                f"vertices, got shape {tens.shape}"
            )
        if not np.isfinite(verts).all():
            i = int(np.flatnonzero(~np.isfinite(verts).all(axis=1))[0])
            raise MetricError(f"{name}: vertex {i + base} has a NaN or infinite coordinate")
        if len(tris) == 0:
            raise MetricError(f"{name}: the mesh has no triangles")
        if tris.min() < 0 or tris.max() >= len(verts):
            bad = int(np.flatnonzero((tris < 0).any(axis=1) | (tris >= len(verts)).any(axis=1))[0])
            raise MetricError(
                f"{name}: triangle {bad + base} references a vertex outside {base}..{len(verts) - 1 + base}"
            )
        if interpolation not in INTERPOLATIONS:
            raise ParameterError(f"interpolation must be one of {list(INTERPOLATIONS)}, got {interpolation!r}")
        used = np.zeros(len(verts), bool)
        used[tris.ravel()] = True
        check_spd(
            np.where(used[:, None], tens, 1.0 * np.array([1.0, 0.0, 1.0])),
            lambda i: f"at vertex {i + base}",
            verts,
            prefix=f"{name}: ",
        )
        s = _check_size_scale(size_scale)
        # orientation: counter-clockwise; drop zero-area triangles
        area2 = np.empty(len(tris))
        _signed_areas(verts, tris, area2)
        if not np.isfinite(area2).all():
            k = int(np.flatnonzero(~np.isfinite(area2))[0])
            raise MetricError(
                f"{name}: triangle {k + base} is too large for floating point (its area overflows; "
                f"coordinates up to {np.abs(verts[tris[k]]).max():.3g})"
            )
        _orient_ccw(tris, area2)
        keep = area2 != 0
        self.dropped_triangles = int((~keep).sum())
        if not keep.any():
            raise MetricError(
                f"{name}: all {len(tris)} triangles have zero area (their vertices are collinear "
                "or coincide); the mesh covers no domain"
            )
        tris = tris if self.dropped_triangles == 0 else np.ascontiguousarray(tris[keep])
        self.name = name
        self.size_scale = s
        self.interpolation = interpolation
        self.vertices = verts
        self.triangles = tris
        self.tensors = tens
        vu = verts if used.all() else verts[used]
        self.bbox = np.array([vu[:, 0].min(), vu[:, 1].min(), vu[:, 0].max(), vu[:, 1].max()])
        try:
            neigh = triangle_neighbours(tris, base)
        except MetricError as exc:
            raise MetricError(f"{name}: {exc}") from None
        vtri = np.full(len(verts), -1, np.int64)
        _vertex_triangles(tris, vtri)
        # unused vertices sit on a used one in the locator (item ids must equal vertex numbers)
        vtri[~used] = vtri[tris[0, 0]]
        # from 64 vertices on, the node capacity insert() would grow to (2N + 1), allocated once
        # instead of grown and copied (the same tree)
        n_nodes = 2 * len(verts) + 1 if len(verts) >= 64 else None
        index = SpatialIndex(self.bbox, item_capacity=len(verts) + 1, node_capacity=n_nodes)
        index.insert(verts if used.all() else np.where(used[:, None], verts, verts[tris[0, 0]]))
        stored = tens
        if interpolation == "log":
            stored = np.empty_like(tens)
            _log_rows(np.where(used[:, None], tens, np.array([1.0, 0.0, 1.0])), stored)
        ip = np.array([KIND_P1, INTERPOLATIONS[interpolation], 0, 0], np.int64)
        fp = np.zeros(8)
        fp[0] = 1.0 / (s * s)
        # the bounding box, a little wider than the vertices' (so the point location decides
        # every point it used to): points beyond it are outside without a walk (integration
        # stages and the boundary bisection at line ends ask about many)
        pad = 1e-9 * max(float(self.bbox[2] - self.bbox[0]), float(self.bbox[3] - self.bbox[1]), 1e-300)
        fp[2:7] = (self.bbox[0] - pad, self.bbox[1] - pad, self.bbox[2] + pad, self.bbox[3] + pad, 1.0)
        self.data = _field_data(ip, fp, verts, tris, np.ascontiguousarray(stored), neigh, vtri, index.tree)

    def describe(self):
        d = super().describe()
        d.update(vertices=len(self.vertices), triangles=len(self.triangles), interpolation=self.interpolation)
        return d

    def locate(self, xy):
        """(triangle (n,) int64, barycentrics (n, 3)) of points ``xy`` (n, 2), Euclidean: the
        triangle that holds each (-1 and zeros outside the domain), by the same point location
        as the metric's; so a quantity at the vertices q (N,) interpolates as
        ``(w * q[tris[tri]]).sum(1)``."""
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
        tri = np.empty(len(xy), np.int64)
        w = np.empty((len(xy), 3))
        _locate_many(self.data, xy, tri, w)
        w[tri < 0] = 0.0
        return tri, w

    def interpolate(self, values, xy):
        """A quantity given at the vertices, ``values`` (N,), linearly interpolated at ``xy``
        (n, 2): (n,), NaN outside the domain."""
        tri, w = self.locate(xy)
        q = np.asarray(values, np.float64)
        out = (w * q[self.triangles[np.maximum(tri, 0)]]).sum(axis=1)
        out[tri < 0] = np.nan
        return out

    def unit_cells(self, samples=None):
        """∫ √det M over the triangles: area × mean √det M of the corners, per triangle."""
        per = np.empty(len(self.triangles))
        _triangle_cells(self.vertices, self.triangles, sqrt_det(self.tensors), per)
        return float(per.sum() * self.data.fparams[0])


@njit
def _signed_areas(v, t, out):
    """Twice the signed area of each triangle (positive: counter-clockwise), Euclidean."""
    for k in range(t.shape[0]):
        i0, i1, i2 = t[k, 0], t[k, 1], t[k, 2]
        out[k] = (v[i1, 0] - v[i0, 0]) * (v[i2, 1] - v[i0, 1]) - (v[i2, 0] - v[i0, 0]) * (v[i1, 1] - v[i0, 1])


@njit
def _orient_ccw(t, area2):
    """Swap the last two corners of the clockwise triangles (area2 < 0), in place."""
    for k in range(t.shape[0]):
        if area2[k] < 0:
            t[k, 1], t[k, 2] = t[k, 2], t[k, 1]


@njit
def _vertex_triangles(t, vtri):
    """``vtri[v]`` = a triangle incident to vertex v: the last one found by corner 0, then 1, then
    2 (each corner in triangle order), as assigning ``vtri[t[:, c]] = arange(T)`` per corner."""
    for c in range(3):
        for k in range(t.shape[0]):
            vtri[t[k, c]] = k


@njit
def _triangle_cells(v, t, d, out):
    """Per triangle: area × the mean of √det M (``d``) at its corners (NaN propagates)."""
    for k in range(t.shape[0]):
        i0, i1, i2 = t[k, 0], t[k, 1], t[k, 2]
        area = 0.5 * abs((v[i1, 0] - v[i0, 0]) * (v[i2, 1] - v[i0, 1]) - (v[i2, 0] - v[i0, 0]) * (v[i1, 1] - v[i0, 1]))
        out[k] = area * ((d[i0] + d[i1] + d[i2]) / 3.0)


class GridField(MetricField):
    """Metric at the nodes of a regular grid, bilinear in each cell (images: 1 unit = 1 pixel).

    Parameters
    ----------
    tensors : (ny, nx, 3)   (m11, m12, m22) at node (i, j) = (x0 + i·dx, y0 + j·dy); row j is y
    origin : (x0, y0)       position of node (0, 0), Euclidean
    spacing : (dx, dy)      node spacing, Euclidean
    """

    def __init__(
        self, tensors, origin=(0.0, 0.0), spacing=(1.0, 1.0), interpolation="linear", size_scale=1.0, name="grid"
    ):
        tens = np.array(tensors, dtype=np.float64)
        if tens.ndim != 3 or tens.shape[2] != 3 or tens.shape[0] < 2 or tens.shape[1] < 2:
            raise MetricError(f"{name}: grid tensors must have shape (ny >= 2, nx >= 2, 3), got {tens.shape}")
        ny, nx = tens.shape[:2]
        x0, y0 = (float(v) for v in origin)
        dx, dy = (float(v) for v in spacing)
        if not (dx > 0 and dy > 0):
            raise ParameterError(f"{name}: grid spacing must be positive, got {spacing!r}")
        if interpolation not in INTERPOLATIONS:
            raise ParameterError(f"interpolation must be one of {list(INTERPOLATIONS)}, got {interpolation!r}")
        flat = tens.reshape(-1, 3)
        check_spd(flat, lambda k: f"at grid node (i, j) = ({k % nx}, {k // nx})", prefix=f"{name}: ")
        s = _check_size_scale(size_scale)
        self.name = name
        self.size_scale = s
        self.interpolation = interpolation
        self.shape = (ny, nx)
        self.origin = (x0, y0)
        self.spacing = (dx, dy)
        self.tensors = tens
        self.bbox = np.array([x0, y0, x0 + (nx - 1) * dx, y0 + (ny - 1) * dy])
        stored = np.ascontiguousarray(flat)
        if interpolation == "log":
            stored = np.empty_like(flat)
            _log_rows(flat, stored)
        ip = np.array([KIND_GRID, INTERPOLATIONS[interpolation], nx, ny], np.int64)
        fp = np.zeros(8)
        fp[0] = 1.0 / (s * s)
        fp[2:6] = (x0, y0, dx, dy)
        self.data = _field_data(ip, fp, tens=stored)

    def describe(self):
        d = super().describe()
        d.update(
            shape=list(self.shape),
            origin=list(self.origin),
            spacing=list(self.spacing),
            interpolation=self.interpolation,
        )
        return d

    def unit_cells(self, samples=None):
        """∫ √det M over the grid: the trapezoidal rule on the nodes."""
        ny, nx = self.shape
        wy = np.ones(ny)
        wx = np.ones(nx)
        wy[[0, -1]] = 0.5
        wx[[0, -1]] = 0.5
        with np.errstate(all="ignore"):
            d = sqrt_det(self.tensors.reshape(-1, 3)).reshape(ny, nx)
            return float(
                (wy[:, None] * wx[None, :] * d).sum() * self.spacing[0] * self.spacing[1] * self.data.fparams[0]
            )


def field_meta_json(field):
    """The field description as a JSON string."""
    return json.dumps(field.describe())
