"""Eigen-analysis of 2×2 metric tensors by the deviator (paper Eqs. 6-8, 10).

For M = [[m11, m12], [m12, m22]]: t = (m11 + m22)/2, a = (m11 − m22)/2, b = m12,
r = √(a² + b²). Eigenvalues λ1 = t + r ≥ λ2 = t − r (units 1/length²); target sizes
h_i = λ_i^(-1/2) (Euclidean). The *major* eigenvector e1 = (cos φ, sin φ), φ = ½ atan2(b, a),
belongs to λ1, so it points along the *smallest* size h1; the minor one is e2 = (−sin φ, cos φ).
Anisotropy r/t = (λ1 − λ2)/(λ1 + λ2) ∈ [0, 1); the paper's normalised speed (Eq. 10) is its
square (r/t is what the engine tests). Family 0 = major (tangent e1), 1 = minor (tangent e2).

The one home of this maths: kernels call :func:`deviator`, :func:`eigen_sym2`,
:func:`family_direction`, :func:`metric_norm`; Python code the vectorised :func:`major_angle`,
:func:`eigen_decompose`, :func:`anisotropy`, :func:`sizes`.
"""

import numpy as np

from ._jit import njit, njit_inner


@njit_inner
def deviator(m11, m12, m22):
    """(t, a, b, r): half-trace, deviator entries α = a, β = b, and r = √(a² + b²)."""
    t = 0.5 * (m11 + m22)
    a = 0.5 * (m11 - m22)
    return t, a, m12, np.sqrt(a * a + m12 * m12)


@njit
def eigen_sym2(m11, m12, m22):
    """(λ1, λ2, e1x, e1y) with λ1 ≥ λ2 and e1 the unit major eigenvector."""
    t, a, b, r = deviator(m11, m12, m22)
    phi = 0.5 * np.arctan2(b, a)
    return t + r, t - r, np.cos(phi), np.sin(phi)


@njit_inner
def family_direction(m11, m12, m22, family):
    """Unit tangent (x, y) of the given family (0 major e1, 1 minor e2) and the anisotropy r/t."""
    t, a, b, r = deviator(m11, m12, m22)
    phi = 0.5 * np.arctan2(b, a)
    c, s = np.cos(phi), np.sin(phi)
    aniso = r / t if t > 0 else 0.0
    if family == 0:
        return c, s, aniso
    return -s, c, aniso


@njit_inner
def metric_norm(m11, m12, m22, dx, dy):
    """Metric length √(dᵀ M d) of the Euclidean vector d = (dx, dy)."""
    q = m11 * dx * dx + 2.0 * m12 * dx * dy + m22 * dy * dy
    return np.sqrt(q) if q > 0 else 0.0


def major_angle(tensors):
    """φ = ½ atan2(b, a) (radians, in (−π/2, π/2]) of rows (m11, m12, m22): the major
    eigenvector is (cos φ, sin φ). Rows need not be positive-definite."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    return 0.5 * np.arctan2(t[:, 1], 0.5 * (t[:, 0] - t[:, 2]))


def eigen_decompose(tensors):
    """Vectorised version for arrays: returns (lam1, lam2, e1 (n, 2)) for rows (m11, m12, m22)
    (λ1 ≥ λ2; rows need not be positive-definite)."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    tr = 0.5 * (t[:, 0] + t[:, 2])
    r = np.hypot(0.5 * (t[:, 0] - t[:, 2]), t[:, 1])
    phi = major_angle(t)
    return tr + r, tr - r, np.stack([np.cos(phi), np.sin(phi)], axis=1)


def anisotropy(tensors):
    """(λ1 − λ2)/(λ1 + λ2) for rows (m11, m12, m22)."""
    t = np.asarray(tensors, dtype=np.float64).reshape(-1, 3)
    tr = 0.5 * (t[:, 0] + t[:, 2])
    return np.hypot(0.5 * (t[:, 0] - t[:, 2]), t[:, 1]) / tr


def sizes(tensors):
    """Target sizes (n, 2) = (h1, h2), h1 = λ1^(-1/2) ≤ h2 = λ2^(-1/2), Euclidean."""
    l1, l2, _ = eigen_decompose(tensors)
    return np.stack([l1**-0.5, l2**-0.5], axis=1)
