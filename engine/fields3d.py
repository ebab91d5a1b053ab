"""3-D Riemannian metric fields: analytic spherical metrics and trilinear grids (issue 6).

A 3-D field answers, from Python (vectorised numpy): ``inside(xyz)``, the tensor ``M(xyz)`` and
its bounding box. Coordinates are Euclidean; M has units of 1/length², so a vector d has metric
length √(dᵀ M d); target sizes are h_i = λ_i^(-1/2) (Euclidean).

Tensors are stored as rows ``(m11, m12, m13, m22, m23, m33)`` (:data:`TENSOR_COMPONENTS`).
``size_scale`` s multiplies every target size by s, i.e. the field returns M / s².

Grid file format (``.npz``, written by :func:`save_grid3d`, read by :func:`load_grid3d`)::

    format        str   "metric-pseudomesh-grid3d"
    version       int   1
    tensors       float64 (nz, ny, nx, 6)  rows (m11, m12, m13, m22, m23, m33) at the nodes;
                                           node (k, j, i) sits at origin + (i dx, j dy, k dz);
                                           an all-NaN row marks a node outside the domain
    origin        float64 (3,)  position of node (0, 0, 0), Euclidean
    spacing       float64 (3,)  (dx, dy, dz) node spacing, Euclidean, > 0
    interpolation str   "linear" (component-wise) or "log" (log-Euclidean), optional
    name          str   optional
"""

import ast
import os

import numpy as np

from ._jit import njit
from .errors import MetricError, ParameterError, SourceError
from .io.npz import load_npz, save_npz

TENSOR_COMPONENTS = ("m11", "m12", "m13", "m22", "m23", "m33")
GRID_FORMAT = "metric-pseudomesh-grid3d"
GRID_VERSION = 1
INTERPOLATIONS_3D = ("linear", "log")
DEFAULT_BOX = (-1.0, -1.0, -1.0, 1.0, 1.0, 1.0)


# ----------------------------------------------------------------------------------------------
# 3×3 symmetric tensors as 6-rows
# ----------------------------------------------------------------------------------------------
def rows_to_matrices(rows):
    """(n, 6) rows (m11, m12, m13, m22, m23, m33) -> (n, 3, 3) symmetric matrices."""
    r = np.asarray(rows, dtype=np.float64).reshape(-1, 6)
    m = np.empty((len(r), 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = r[:, 0], r[:, 1], r[:, 2]
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = r[:, 1], r[:, 3], r[:, 4]
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = r[:, 2], r[:, 4], r[:, 5]
    return m


def matrices_to_rows(m):
    """(n, 3, 3) symmetric matrices -> (n, 6) rows (upper triangle, symmetrised)."""
    m = np.asarray(m, dtype=np.float64)
    return np.stack(
        [
            m[:, 0, 0],
            0.5 * (m[:, 0, 1] + m[:, 1, 0]),
            0.5 * (m[:, 0, 2] + m[:, 2, 0]),
            m[:, 1, 1],
            0.5 * (m[:, 1, 2] + m[:, 2, 1]),
            m[:, 2, 2],
        ],
        axis=1,
    )


def frame_to_rows(sizes, frame):
    """Rows of M = Σ_k h_k⁻² e_k e_kᵀ for sizes (n, 3) (Euclidean) and unit vectors frame (n, 3, 3).

    ``frame[:, :, k]`` is e_k (a column), as returned by ``numpy.linalg.eigh``.
    """
    lam = 1.0 / np.asarray(sizes, dtype=np.float64) ** 2
    return _spectral_rows(np.asarray(frame, dtype=np.float64), lam)


def _spectral_rows(vec, lam):
    """Rows of Σ_k lam_k v_k v_kᵀ (vec[:, :, k] = v_k), summed in a fixed order.

    Written with element-wise products rather than einsum/BLAS so that the result does not depend
    on memory alignment (bit-for-bit reproducible runs).
    """
    out = np.zeros((len(lam), 6))
    for c, (i, j) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        for k in range(3):
            out[:, c] += lam[:, k] * vec[:, i, k] * vec[:, j, k]
    return out


@njit
def _jacobi3(rows, lam, vec):
    """Cyclic Jacobi eigen-decomposition of symmetric 3×3 rows (n, 6), eigenvalues descending.

    Accurate to a few ulps (relative to the largest eigenvalue), deterministic, and much cheaper
    per matrix than a LAPACK call. NaN rows give NaN results.
    """
    a = np.empty((3, 3))
    v = np.empty((3, 3))
    for n in range(rows.shape[0]):
        r = rows[n]
        a[0, 0], a[0, 1], a[0, 2] = r[0], r[1], r[2]
        a[1, 0], a[1, 1], a[1, 2] = r[1], r[3], r[4]
        a[2, 0], a[2, 1], a[2, 2] = r[2], r[4], r[5]
        finite = True
        for i in range(6):
            if not np.isfinite(r[i]):
                finite = False
        if not finite:
            for i in range(3):
                lam[n, i] = np.nan
                for j in range(3):
                    vec[n, i, j] = np.nan
            continue
        for i in range(3):
            for j in range(3):
                v[i, j] = 1.0 if i == j else 0.0
        for _sweep in range(50):
            off = a[0, 1] * a[0, 1] + a[0, 2] * a[0, 2] + a[1, 2] * a[1, 2]
            diag = a[0, 0] * a[0, 0] + a[1, 1] * a[1, 1] + a[2, 2] * a[2, 2]
            if off <= 1e-36 * diag or off == 0.0:
                break
            for pq in range(3):
                p = 0 if pq < 2 else 1
                q = 1 if pq == 0 else 2
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                if abs(theta) > 1e150:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(3):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(3):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
        # sort descending
        o0, o1, o2 = 0, 1, 2
        d0, d1, d2 = a[0, 0], a[1, 1], a[2, 2]
        if d0 < d1:
            o0, o1, d0, d1 = o1, o0, d1, d0
        if d1 < d2:
            o1, o2, d1, d2 = o2, o1, d2, d1
        if d0 < d1:
            o0, o1, d0, d1 = o1, o0, d1, d0
        lam[n, 0], lam[n, 1], lam[n, 2] = d0, d1, d2
        for k in range(3):
            vec[n, k, 0] = v[k, o0]
            vec[n, k, 1] = v[k, o1]
            vec[n, k, 2] = v[k, o2]


def eigen3(rows):
    """Eigen-decomposition of SPD rows (n, 6): (λ (n, 3) descending, vectors (n, 3, 3) columns).

    λ descending means column 0 is the direction of the smallest target size h = λ^(-1/2)
    (the 2-D convention: family 0 = major). NaN rows give NaN results. Cyclic Jacobi in numba
    (agrees with ``numpy.linalg.eigh`` to rounding; deterministic bit for bit).
    """
    r = np.ascontiguousarray(np.asarray(rows, dtype=np.float64).reshape(-1, 6))
    lam = np.empty((len(r), 3))
    vec = np.empty((len(r), 3, 3))
    _jacobi3(r, lam, vec)
    return lam, vec


def spd_check_3d(rows, where, labels=None):
    """Raise :class:`MetricError` at the first row that is not finite symmetric positive-definite.

    ``labels(i)`` names row i (e.g. its grid node and position) in the message.
    """
    r = np.asarray(rows, dtype=np.float64).reshape(-1, 6)
    finite = np.isfinite(r).all(axis=1)
    lam_min = np.full(len(r), -np.inf)
    if finite.any():
        lam_min[finite] = np.linalg.eigvalsh(rows_to_matrices(r[finite]))[:, 0]
    bad = np.flatnonzero(~(lam_min > 0))
    if len(bad):
        i = int(bad[0])
        what = "is not finite" if not finite[i] else f"is not positive-definite (smallest eigenvalue {lam_min[i]:.6g})"
        name = labels(i) if labels else f"row {i}"
        raise MetricError(
            f"{where}: tensor at {name} {what}: {tuple(np.round(r[i], 6))} ({len(bad)} bad tensors in all)"
        )


def _check_size_scale(size_scale):
    s = float(size_scale)
    if not (np.isfinite(s) and s > 0):
        raise ParameterError(f"size_scale must be a positive number, got {size_scale!r}")
    return s


def _check_box(bbox, what="bbox"):
    b = np.asarray(bbox, dtype=np.float64).reshape(-1)
    if b.shape != (6,) or not np.isfinite(b).all() or not (b[3:] > b[:3]).all():
        raise ParameterError(
            f"{what} must be 6 finite numbers xmin ymin zmin xmax ymax zmax with max > min, got {bbox!r}"
        )
    return b


# ----------------------------------------------------------------------------------------------
# safe size expressions: h_r(r)
# ----------------------------------------------------------------------------------------------
_MATH_OPS = {"exp": 0, "log": 1, "sin": 2, "cos": 3, "tan": 4, "tanh": 5}


@njit
def _math_kernel(x, out, op):
    for i in range(x.size):
        v = x[i]
        if op == 0:
            out[i] = np.exp(v)
        elif op == 1:
            out[i] = np.log(v) if v > 0 else (-np.inf if v == 0 else np.nan)
        elif op == 2:
            out[i] = np.sin(v)
        elif op == 3:
            out[i] = np.cos(v)
        elif op == 4:
            out[i] = np.tan(v)
        else:
            out[i] = np.tanh(v)


def _math(name):
    """Element-wise transcendental function evaluated by scalar libm calls in a numba loop.

    numpy's vectorised loops may round the last bit differently depending on memory layout;
    this keeps field evaluation reproducible bit for bit.
    """
    op = _MATH_OPS[name]

    def apply(values):
        a = np.ascontiguousarray(values, dtype=np.float64)
        out = np.empty_like(a)
        _math_kernel(a.reshape(-1), out.reshape(-1), op)
        return out

    apply.__name__ = name
    return apply


exact_exp, exact_log = _math("exp"), _math("log")

_EXPR_FUNCS = {name: _math(name) for name in _MATH_OPS}
_EXPR_FUNCS.update(
    {
        "sqrt": np.sqrt,
        "abs": np.abs,
        "min": np.minimum,
        "max": np.maximum,
        "minimum": np.minimum,
        "maximum": np.maximum,
        "where": np.where,
    }
)
_EXPR_CONSTS = {"pi": np.pi, "e": np.e}
_EXPR_NODES = (
    ast.Expression,
    ast.BinOp,
    ast.UnaryOp,
    ast.Call,
    ast.Name,
    ast.Load,
    ast.Constant,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Pow,
    ast.USub,
    ast.UAdd,
    ast.Mod,
    ast.Compare,
    ast.Lt,
    ast.LtE,
    ast.Gt,
    ast.GtE,
)


class SizeExpression:
    """A target size written as an expression of one variable (default ``r``), e.g. ``0.05+0.1*r``.

    Allowed: numbers, ``+ - * / ** %``, comparisons, ``pi``, ``e`` and the functions
    exp log sqrt sin cos tan tanh abs min max where. Evaluated vectorised with numpy.
    """

    def __init__(self, text, variable="r", what="--hr"):
        self.text = str(text)
        self.variable = variable
        self.what = what
        try:
            tree = ast.parse(self.text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ParameterError(f"{what} {self.text!r}: not an expression ({exc.msg})") from None
        for node in ast.walk(tree):
            if not isinstance(node, _EXPR_NODES):
                raise ParameterError(f"{what} {self.text!r}: {type(node).__name__} is not allowed in a size expression")
            if (
                isinstance(node, ast.Name)
                and node.id not in _EXPR_FUNCS
                and node.id not in _EXPR_CONSTS
                and node.id != variable
            ):
                raise ParameterError(f"{what} {self.text!r}: unknown name {node.id!r} (the variable is {variable!r})")
            if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _EXPR_FUNCS):
                raise ParameterError(f"{what} {self.text!r}: only the functions {', '.join(_EXPR_FUNCS)} may be called")
        self._code = compile(tree, f"<{what}>", "eval")

    def __call__(self, values):
        v = np.asarray(values, dtype=np.float64)
        env = dict(_EXPR_FUNCS)
        env.update(_EXPR_CONSTS)
        env[self.variable] = v
        with np.errstate(all="ignore"):
            out = eval(self._code, {"__builtins__": {}}, env)  # names checked in __init__
        return np.broadcast_to(np.asarray(out, dtype=np.float64), v.shape).copy()

    def __repr__(self):
        return f"SizeExpression({self.text!r})"


# ----------------------------------------------------------------------------------------------
# fields
# ----------------------------------------------------------------------------------------------
class MetricField3D:
    """Base class of 3-D metric fields.

    Attributes
    ----------
    bbox : ndarray (6,)  xmin, ymin, zmin, xmax, ymax, zmax (Euclidean)
    name : str
    size_scale : float   target sizes are multiplied by this (M / s²)
    """

    name = "metric3d"
    size_scale = 1.0
    bbox = np.array(DEFAULT_BOX)

    def _rows(self, xyz):
        """Tensors (n, 6) at points inside the domain (size_scale not applied)."""
        raise NotImplementedError

    def in_box(self, xyz):
        """Boolean (n,): is each point (n, 3) inside the (closed) bounding box."""
        p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        lo, hi = self.bbox[:3], self.bbox[3:]
        tol = 1e-12 * np.maximum(1.0, np.abs(self.bbox).max())
        return np.all((p >= lo - tol) & (p <= hi + tol), axis=1)

    def inside(self, xyz):
        """Boolean (n,): is each point (n, 3) inside the domain (has a metric)."""
        return np.isfinite(self.metric(xyz)).all(axis=1)

    def metric(self, xyz):
        """Tensors (n, 6) = (m11, m12, m13, m22, m23, m33) at points (n, 3); NaN rows outside."""
        p = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(p), 6), np.nan)
        ins = self.in_box(p)
        if ins.any():
            out[ins] = self._rows(p[ins]) / (self.size_scale**2)
        return out

    def with_size_scale(self, size_scale):
        """The same field with every target size multiplied by ``size_scale`` (M / s²)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.size_scale = _check_size_scale(size_scale)
        return new

    def describe(self):
        """JSON-serialisable description."""
        return {
            "name": self.name,
            "kind": type(self).__name__,
            "size_scale": self.size_scale,
            "bbox": [float(v) for v in self.bbox],
        }

    def __repr__(self):
        return f"<{type(self).__name__} {self.name!r} bbox={tuple(np.round(self.bbox, 6))}>"


class SphericalField(MetricField3D):
    """Spherical metric M = R diag(h_r⁻², h_θ⁻², h_φ⁻²) Rᵀ about ``center`` (paper §5, Fig. 13).

    R = (e_r, e_θ, e_φ) is the spherical frame about the centre with polar axis +z
    (θ polar angle from +z, φ azimuth from +x). Target sizes (Euclidean):

    - h_r = hr(r), an expression of the distance r to the centre (:class:`SizeExpression`);
    - h_θ = Δθ · max(r, r_core) (arc length of Δθ along a meridian),
    - h_φ = Δφ · max(ρ, r_core) with ρ = r sin θ the distance to the polar axis (arc length of Δφ
      along a parallel); the angular sizes Δθ ≠ Δφ are given in degrees and r_core (Euclidean)
      keeps the metric bounded at the centre and on the axis.

    This is the metric of a uniform spherical-coordinate hex mesh: the radial family's surfaces
    are spheres with ∫ dr / h_r = 1 between neighbours, the θ family's cones Δθ apart and the
    φ family's half-planes Δφ apart — all three exactly integrable (outside the r_core tube).
    """

    def __init__(
        self,
        center=(0.0, 0.0, 0.0),
        hr="0.08+0.06*r",
        h_theta=15.0,
        h_phi=24.0,
        bbox=DEFAULT_BOX,
        r_core=0.05,
        size_scale=1.0,
    ):
        c = np.asarray(center, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.isfinite(c).all():
            raise ParameterError(f"--center must be 3 finite numbers X Y Z, got {center!r}")
        self.center = c
        self.hr = hr if isinstance(hr, SizeExpression) else SizeExpression(hr, "r", "--hr")
        self.h_theta = float(h_theta)
        self.h_phi = float(h_phi)
        for opt, v in (("--h-theta", self.h_theta), ("--h-phi", self.h_phi)):
            if not (np.isfinite(v) and 0 < v <= 180):
                raise ParameterError(f"{opt} must be an angle in degrees in (0, 180], got {v!r}")
        self.r_core = float(r_core)
        if not (np.isfinite(self.r_core) and self.r_core > 0):
            raise ParameterError(f"r_core must be a positive length, got {r_core!r}")
        self.bbox = _check_box(bbox, "--bbox")
        self.size_scale = _check_size_scale(size_scale)
        self.name = "spherical"
        # h_r must be positive over the whole range of r in the box
        corners = np.array([[x, y, z] for x in self.bbox[[0, 3]] for y in self.bbox[[1, 4]] for z in self.bbox[[2, 5]]])
        r_max = np.linalg.norm(corners - c, axis=1).max()
        r_probe = np.linspace(0.0, r_max, 2001)
        h = self.hr(r_probe)
        bad = np.flatnonzero(~(np.isfinite(h) & (h > 0)))
        if len(bad):
            raise ParameterError(
                f"--hr {self.hr.text!r} must be a positive size for r in [0, {r_max:.4g}], "
                f"but gives {h[bad[0]]!r} at r = {r_probe[bad[0]]:.4g}"
            )

    def spherical_frame(self, xyz):
        """(r (n,), frame (n, 3, 3)) with columns e_r, e_θ, e_φ at points (n, 3).

        At the centre and on the polar axis the frame is not unique; the θ = 0 resp. φ = 0 limit
        is returned there. Only correctly rounded arithmetic is used (no trigonometry), so the
        result does not depend on how numpy vectorises a call (reproducible bit for bit).
        """
        d = np.asarray(xyz, dtype=np.float64).reshape(-1, 3) - self.center
        x, y, z = d[:, 0].copy(), d[:, 1].copy(), d[:, 2].copy()
        rho = np.sqrt(x * x + y * y)
        r = np.sqrt(rho * rho + z * z)
        on_axis = rho == 0.0
        at_centre = r == 0.0
        safe_rho = np.where(on_axis, 1.0, rho)
        safe_r = np.where(at_centre, 1.0, r)
        cp = np.where(on_axis, 1.0, x / safe_rho)
        sp = np.where(on_axis, 0.0, y / safe_rho)
        ct = np.where(at_centre, 1.0, z / safe_r)
        st = np.where(at_centre, 0.0, rho / safe_r)
        frame = np.empty((len(d), 3, 3))
        frame[:, 0, 0], frame[:, 1, 0], frame[:, 2, 0] = st * cp, st * sp, ct
        frame[:, 0, 1], frame[:, 1, 1], frame[:, 2, 1] = ct * cp, ct * sp, -st
        frame[:, 0, 2], frame[:, 1, 2], frame[:, 2, 2] = -sp, cp, 0.0
        return r, frame

    def sizes(self, xyz):
        """Target sizes (n, 3) = (h_r, h_θ, h_φ), Euclidean, size_scale applied."""
        d = np.asarray(xyz, dtype=np.float64).reshape(-1, 3) - self.center
        rho = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
        r = np.sqrt(rho * rho + d[:, 2] * d[:, 2])
        h = np.stack(
            [
                self.hr(r),
                np.radians(self.h_theta) * np.maximum(r, self.r_core),
                np.radians(self.h_phi) * np.maximum(rho, self.r_core),
            ],
            axis=1,
        )
        return h * self.size_scale

    def _rows(self, xyz):
        r, frame = self.spherical_frame(xyz)
        return frame_to_rows(self.sizes(xyz) / self.size_scale, frame)

    def metric_distance_radial(self, r0, r1, n=4001):
        """∫ dr / h_r from r0 to r1 (metric length of a radial segment; trapezoidal, n samples)."""
        r = np.linspace(r0, r1, n)
        return float(np.trapz(1.0 / (self.hr(r) * self.size_scale), r))

    def describe(self):
        d = super().describe()
        d.update(
            center=[float(v) for v in self.center],
            hr=self.hr.text,
            h_theta_deg=self.h_theta,
            h_phi_deg=self.h_phi,
            r_core=self.r_core,
        )
        return d


class GridField3D(MetricField3D):
    """Tensors at the nodes of a regular 3-D grid, trilinearly interpolated.

    Parameters
    ----------
    tensors : (nz, ny, nx, 6)  rows (m11, m12, m13, m22, m23, m33) at node (k, j, i)
    origin : (x0, y0, z0)      position of node (0, 0, 0), Euclidean
    spacing : (dx, dy, dz)     node spacing, Euclidean
    interpolation : "linear" (component-wise) or "log" (log-Euclidean: interpolate log M)

    A node whose 6 components are all NaN is outside the domain: points whose interpolation
    uses it get NaN tensors (outside), so the domain need not be the whole box. Any other
    non-finite or non-positive-definite tensor is an error naming its node.
    """

    def __init__(
        self,
        tensors,
        origin=(0.0, 0.0, 0.0),
        spacing=(1.0, 1.0, 1.0),
        interpolation="linear",
        size_scale=1.0,
        name="grid3d",
    ):
        tens = np.array(tensors, dtype=np.float64)
        if tens.ndim != 4 or tens.shape[3] != 6 or min(tens.shape[:3]) < 2:
            raise MetricError(f"{name}: grid tensors must have shape (nz >= 2, ny >= 2, nx >= 2, 6), got {tens.shape}")
        o = np.asarray(origin, dtype=np.float64).reshape(-1)
        h = np.asarray(spacing, dtype=np.float64).reshape(-1)
        if o.shape != (3,) or not np.isfinite(o).all():
            raise SourceError(f"{name}: origin must be 3 finite numbers, got {origin!r}")
        if h.shape != (3,) or not (np.isfinite(h).all() and (h > 0).all()):
            raise SourceError(f"{name}: spacing must be 3 positive numbers, got {spacing!r}")
        if interpolation not in INTERPOLATIONS_3D:
            raise ParameterError(
                f"{name}: interpolation must be one of {', '.join(INTERPOLATIONS_3D)}, got {interpolation!r}"
            )
        nz, ny, nx = tens.shape[:3]
        flat = tens.reshape(-1, 6)

        def label(i):
            k, rem = divmod(i, nx * ny)
            j, ii = divmod(rem, nx)
            pos = o + h * (ii, j, k)
            return f"node (i={ii}, j={j}, k={k}) at ({pos[0]:.6g}, {pos[1]:.6g}, {pos[2]:.6g})"

        outside = np.isnan(flat).all(axis=1)  # all-NaN rows: nodes outside the domain
        if outside.all():
            raise MetricError(f"{name}: every grid tensor is NaN (no node inside the domain)")
        kept = np.flatnonzero(~outside)
        spd_check_3d(flat[kept], name, lambda i: label(int(kept[i])))
        self.tensors = tens
        self.tensors.setflags(write=False)
        self.shape = (nz, ny, nx)
        self.origin = o
        self.spacing = h
        self.interpolation = interpolation
        self.size_scale = _check_size_scale(size_scale)
        self.name = name
        self.bbox = np.concatenate([o, o + h * (nx - 1, ny - 1, nz - 1)])
        self._values = _sym_log_rows(flat) if interpolation == "log" else flat

    def _rows(self, xyz):
        nz, ny, nx = self.shape
        u = (xyz - self.origin) / self.spacing
        u = np.clip(u, 0.0, [nx - 1, ny - 1, nz - 1])
        i0 = np.minimum(u.astype(np.int64), [nx - 2, ny - 2, nz - 2])
        f = u - i0
        out = np.zeros((len(xyz), 6))
        for dk in (0, 1):
            wz = f[:, 2] if dk else 1.0 - f[:, 2]
            for dj in (0, 1):
                wy = f[:, 1] if dj else 1.0 - f[:, 1]
                for di in (0, 1):
                    wx = f[:, 0] if di else 1.0 - f[:, 0]
                    node = ((i0[:, 2] + dk) * ny + (i0[:, 1] + dj)) * nx + (i0[:, 0] + di)
                    out += (wx * wy * wz)[:, None] * self._values[node]
        if self.interpolation == "log":
            out = _sym_exp_rows(out)
        return out

    def node_positions(self):
        """(nz, ny, nx, 3) Euclidean positions of the nodes."""
        nz, ny, nx = self.shape
        zz, yy, xx = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
        return self.origin + self.spacing * np.stack([xx, yy, zz], axis=-1)

    def describe(self):
        d = super().describe()
        d.update(
            shape=list(self.shape),
            origin=[float(v) for v in self.origin],
            spacing=[float(v) for v in self.spacing],
            interpolation=self.interpolation,
        )
        return d


def _sym_log_rows(rows):
    lam, vec = eigen3(rows)
    return _spectral_rows(vec, exact_log(lam))


def _sym_exp_rows(rows):
    lam, vec = eigen3(rows)
    return _spectral_rows(vec, exact_exp(lam))


def grid_nodes(bbox, shape):
    """Node positions (nz, ny, nx, 3) of a regular grid of ``shape`` = (nx, ny, nz) spanning bbox."""
    b = _check_box(bbox)
    nx, ny, nz = (int(v) for v in shape)
    axes = [np.linspace(b[d], b[d + 3], n) for d, n in enumerate((nx, ny, nz))]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.stack([xx, yy, zz], axis=-1)


def sample_grid3d(field, shape, bbox=None, interpolation="linear"):
    """A :class:`GridField3D` holding ``field`` sampled at the nodes of a (nx, ny, nz) grid over bbox."""
    b = field.bbox if bbox is None else _check_box(bbox)
    nx, ny, nz = (int(v) for v in shape)
    if min(nx, ny, nz) < 2:
        raise ParameterError(f"grid shape must be at least 2 nodes per axis, got {shape!r}")
    nodes = grid_nodes(b, (nx, ny, nz))
    rows = field.metric(nodes.reshape(-1, 3))
    spacing = (b[3:] - b[:3]) / (np.array([nx, ny, nz]) - 1)
    return GridField3D(
        rows.reshape(nz, ny, nx, 6),
        origin=b[:3],
        spacing=spacing,
        interpolation=interpolation,
        name=f"{field.name} sampled {nx}x{ny}x{nz}",
    )


# ----------------------------------------------------------------------------------------------
# grid file reader / writer
# ----------------------------------------------------------------------------------------------
def save_grid3d(path, field):
    """Write a :class:`GridField3D` as ``.npz`` (format in the module docstring), atomically."""
    if not isinstance(field, GridField3D):
        raise ParameterError(f"{path}: only grid fields can be saved as grid files, got {type(field).__name__}")
    tens = np.asarray(field.tensors) / field.size_scale**2
    save_npz(
        path,
        {
            "format": np.array(GRID_FORMAT),
            "version": np.array(GRID_VERSION),
            "tensors": tens,
            "origin": field.origin,
            "spacing": field.spacing,
            "interpolation": np.array(field.interpolation),
            "name": np.array(field.name),
        },
    )


def load_grid3d(path, interpolation=None, size_scale=1.0):
    """Read a grid file written by :func:`save_grid3d` (or by hand with the documented arrays)."""
    path = os.fspath(path)
    arrays = load_npz(path, "3-D grid", error=SourceError)
    fmt = str(arrays.get("format", GRID_FORMAT))
    if fmt != GRID_FORMAT:
        raise SourceError(f"{path}: format is {fmt!r}, expected {GRID_FORMAT!r}")
    version = int(arrays.get("version", GRID_VERSION))
    if version > GRID_VERSION:
        raise SourceError(f"{path}: grid file version {version} is newer than this reader ({GRID_VERSION})")
    for key in ("tensors", "origin", "spacing"):
        if key not in arrays:
            raise SourceError(f"{path}: missing array {key!r} (a 3-D grid file has tensors, origin, spacing)")
    tens = arrays["tensors"]
    if tens.dtype.kind not in "fiu":
        raise SourceError(f"{path}: array 'tensors' must be numeric, got dtype {tens.dtype}")
    if tens.ndim != 4 or tens.shape[3] != 6:
        raise SourceError(f"{path}: array 'tensors' must have shape (nz, ny, nx, 6), got {tens.shape}")
    interp = interpolation or str(arrays.get("interpolation", "linear"))
    name = os.path.basename(path)
    try:
        return GridField3D(
            tens, arrays["origin"], arrays["spacing"], interpolation=interp, size_scale=size_scale, name=name
        )
    except MetricError as exc:
        raise MetricError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------------------------
# sources
# ----------------------------------------------------------------------------------------------
SOURCES_3D = {"spherical": "spherical metric about --center: h_r = --hr(r), h_θ = r·--h-theta°, h_φ = r sinθ·--h-phi°"}


def load_field3d(
    source, center=(0.0, 0.0, 0.0), hr="0.08+0.06*r", h_theta=15.0, h_phi=24.0, bbox=DEFAULT_BOX, size_scale=1.0
):
    """A 3-D field from 'spherical' (with its options) or a grid file path."""
    if source == "spherical":
        return SphericalField(center=center, hr=hr, h_theta=h_theta, h_phi=h_phi, bbox=bbox, size_scale=size_scale)
    if os.path.exists(source):
        return load_grid3d(source, size_scale=size_scale)
    raise SourceError(f"unknown 3-D source {source!r}: not 'spherical' nor an existing grid file")
