"""Eigen-analysis of 2×2 metric tensors by the deviator (paper Eqs. 6-8, 10).

For M = [[m11, m12], [m12, m22]]: t = (m11 + m22)/2, a = (m11 − m22)/2, b = m12,
r = √(a² + b²). Eigenvalues λ1 = t + r ≥ λ2 = t − r (units 1/length²); target sizes
h_i = λ_i^(-1/2) (Euclidean). The *major* eigenvector e1 = (cos φ, sin φ), φ = ½ atan2(b, a),
belongs to λ1, so it points along the *smallest* size h1; the minor one is e2 = (−sin φ, cos φ).
Anisotropy r/t = (λ1 − λ2)/(λ1 + λ2) ∈ [0, 1); the paper's normalised speed (Eq. 10) is its
square (r/t is what the engine tests). Family 0 = major (tangent e1), 1 = minor (tangent e2).

The one home of this maths: kernels call :func:`deviator`, :func:`major_cos_sin`,
:func:`eigen_sym2`, :func:`family_direction`, :func:`metric_norm`; Python code the vectorised :func:`major_angle`,
:func:`eigen_decompose`, :func:`anisotropy`, :func:`anisotropy_and_sizes`, :func:`sizes`.
"""

import numpy as np

from ._jit import njit, njit_inner


@njit_inner
def deviator(m11, m12, m22):
    """(t, a, b, r): half-trace, deviator entries α = a, β = b, and r = √(a² + b²)."""
    t = 0.5 * (m11 + m22)
    a = 0.5 * (m11 - m22)
    return t, a, m12, np.sqrt(a * a + m12 * m12)


@njit_inner
def major_cos_sin(a, b, r):
    """(cos φ, sin φ), φ = ½ atan2(b, a) ∈ (−π/2, π/2]: the unit major eigenvector, from the
    deviator (a, b) and r = √(a² + b²), by the half-angle formulas (cos 2φ = a/r, sin 2φ = b/r)
    with square roots only, as :func:`eigen_decompose` (so the kernels and the vectorised code
    agree bit for bit, and a square root costs less than atan2, cos and sin); (1, 0) when r = 0
    (isotropic), NaN for NaN."""
    if r == 0.0:
        return 1.0, 0.0
    aa = abs(a)
    big = np.sqrt((r + aa) / (2.0 * r))  # |cos φ| where a ≥ 0 (φ within ±π/4), else |sin φ|
    small = abs(b) / np.sqrt(2.0 * r * (r + aa))  # the other one
    if a >= 0.0:
        return big, np.copysign(small, b)
    return small, np.copysign(big, b)


@njit
def eigen_sym2(m11, m12, m22):
    """(λ1, λ2, e1x, e1y) with λ1 ≥ λ2 and e1 the unit major eigenvector."""
    t, a, b, r = deviator(m11, m12, m22)
    c, s = major_cos_sin(a, b, r)
    return t + r, t - r, c, s


@njit_inner
def family_direction(m11, m12, m22, family):
    """Unit tangent (x, y) of the given family (0 major e1, 1 minor e2) and the anisotropy r/t."""
    t, a, b, r = deviator(m11, m12, m22)
    c, s = major_cos_sin(a, b, r)
    aniso = r / t if t > 0 else 0.0
    if family == 0:
        return c, s, aniso
    return -s, c, aniso


@njit_inner
def metric_norm(m11, m12, m22, dx, dy):
    """Metric length √(dᵀ M d) of the Euclidean vector d = (dx, dy)."""
    q = m11 * dx * dx + 2.0 * m12 * dx * dy + m22 * dy * dy
    return np.sqrt(q) if q > 0 else 0.0


def deviator_norm(a, b):
    """r = √(a² + b²) elementwise, as the kernels' :func:`deviator` computes it: with correctly
    rounded operations only, so the same in every numpy loop (numpy's own hypot differs from
    libm's in the last bit on some inputs)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return np.sqrt(a * a + b * b)


def angle_of(x, y):
    """atan2(y, x) elementwise (radians), the same whatever the arrays' memory layout.

    numpy's float64 arctan2 has a SIMD loop and a scalar (libm) loop that differ in the last
    bit, and which one a strided input (a column of an (n, 3) array) gets depends on the state
    of the process: the same metric came out 1 ulp apart in a process that had just compiled
    the engine's kernels and in one that loaded them from the cache, and so did every line
    traced from it. Contiguous inputs took the same loop in every run measured (every
    alignment, before and after numba's import; tests/test_same_output_every_process.py)."""
    return np.arctan2(np.ascontiguousarray(y, dtype=np.float64), np.ascontiguousarray(x, dtype=np.float64))


def major_angle(tensors):
    """φ = ½ atan2(b, a) (radians, in (−π/2, π/2]) of rows (m11, m12, m22): the major
    eigenvector is (cos φ, sin φ). Rows need not be positive-definite."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    return 0.5 * angle_of(0.5 * (t[:, 0] - t[:, 2]), t[:, 1])


def eigen_decompose(tensors):
    """Vectorised version for arrays: returns (lam1, lam2, e1 (n, 2)) for rows (m11, m12, m22)
    (λ1 ≥ λ2; rows need not be positive-definite).

    e1 = (cos φ, sin φ), φ = ½ atan2(b, a), by the half-angle formulas (cos 2φ = a/r,
    sin 2φ = b/r), with square roots only: each branch is free of cancellation, and a square
    root is correctly rounded in every numpy loop, so the result does not depend on the
    arrays' memory layout as numpy's trigonometric loops do (:func:`angle_of`). e1 = (1, 0)
    for an isotropic row (r = 0)."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    tr = 0.5 * (t[:, 0] + t[:, 2])
    a = 0.5 * (t[:, 0] - t[:, 2])
    b = t[:, 1]
    r = deviator_norm(a, b)
    iso = ~(r > 0.0)
    rs = np.where(iso, 1.0, r)
    right = a >= 0.0  # φ in [−π/4, π/4]: cos φ ≥ 1/√2
    with np.errstate(divide="ignore", invalid="ignore"):
        big = np.sqrt((rs + np.abs(a)) / (2.0 * rs))  # |cos φ| (right) or |sin φ| (left)
        small = np.abs(b) / np.sqrt(2.0 * rs * (rs + np.abs(a)))  # the other one, ≥ 0
    c = np.where(right, big, small)
    s = np.copysign(np.where(right, small, big), b)
    c[iso], s[iso] = 1.0, 0.0
    return tr + r, tr - r, np.stack([c, s], axis=1)


def _trace_and_radius(tensors):
    """(t, r) per row (m11, m12, m22): half the trace and the deviator's norm, λ = t ± r."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    return 0.5 * (t[:, 0] + t[:, 2]), deviator_norm(0.5 * (t[:, 0] - t[:, 2]), t[:, 1])


def anisotropy(tensors):
    """(λ1 − λ2)/(λ1 + λ2) for rows (m11, m12, m22)."""
    tr, r = _trace_and_radius(tensors)
    return r / tr


def anisotropy_and_sizes(tensors):
    """(anisotropy (n,), sizes (n, 2)) of rows (m11, m12, m22): (λ1 − λ2)/(λ1 + λ2) and the
    target sizes (h1, h2) = (λ1^(-1/2), λ2^(-1/2)), Euclidean, h1 ≤ h2; NaN for NaN rows
    (points outside the domain). The tracer's output per point (engine.placement.trace)."""
    tr, r = _trace_and_radius(tensors)
    with np.errstate(divide="ignore", invalid="ignore"):
        return r / tr, np.stack([1.0 / np.sqrt(tr + r), 1.0 / np.sqrt(tr - r)], axis=1)


def sizes(tensors):
    """Target sizes (n, 2) = (h1, h2), h1 = λ1^(-1/2) ≤ h2 = λ2^(-1/2), Euclidean."""
    l1, l2, _ = eigen_decompose(tensors)
    return np.stack([l1**-0.5, l2**-0.5], axis=1)
