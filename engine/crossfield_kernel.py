"""The per-evaluation kernel of the isotropic fill (issue 14): the *filled metric* M'.

A filled field (``engine.crossfield.filled_field``) is the field-data tuple of its source
(engine.fields) with its tensor array ``tens`` widened from 3 to 5 columns: columns 3 and 4
hold the cross field's *line field* c = (cos 2θ, sin 2θ) (dimensionless, |c| = 1 at the
nodes) at the support nodes (P1 vertices, grid nodes; for analytic fields a sampling grid
described by ``iparams[2:4]`` = (nx, ny) and ``fparams[2:6]`` = (x0, y0, dx, dy)), and
``fparams[6]`` = ε, ``fparams[7]`` = α₁. :func:`engine.fields.metric_at` calls
:func:`filled_at` when ``tens`` has more than 3 columns; otherwise nothing changes.

With t = (m11 + m22)/2 (1/length²), deviator D = (a, b) and anisotropy α = |D|/t::

    M' = M                                   where α ≥ α₁
    D' = D + ε t g(α) |c|⁴ c,   g = 1 − s²(3 − 2s), s = α/α₁   below α₁ (trace t unchanged)

so the isotropic part — the size, hence the spacing — is always the metric's (M' and M have the
same trace; their eigenvalues differ by at most ε t), and where the metric is isotropic M' is
t(I + ε C) with C the reflection along θ: its major eigenvector is the cross direction θ. The
cross field is constrained to the metric's eigenvector where α is large, so D and ε t g c are
parallel across the band 0 < α < α₁ and the eigenvectors of M' turn continuously into the
metric's: lines do not kink where the isotropic region ends.
"""

import numpy as np

from ._jit import njit_borrowing, njit_inline
from .barycentric import barycentric

KIND_P1 = 10  # engine.fields.KIND_P1 (not imported: engine.fields imports this module)


@njit_borrowing
def _cross_p1(verts, tris, tens, t, x, y):
    """Line field c interpolated linearly in triangle t at (x, y)."""
    w0, w1, w2 = barycentric(verts, tris, t, x, y)
    i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
    cx = w0 * tens[i0, 3] + w1 * tens[i1, 3] + w2 * tens[i2, 3]
    cy = w0 * tens[i0, 4] + w1 * tens[i1, 4] + w2 * tens[i2, 4]
    return cx, cy


@njit_borrowing
def _cross_grid(ip, fp, tens, x, y):
    """Line field c, bilinear on the node grid (nx, ny, x0, y0, dx, dy); clamped to the grid."""
    nx, ny = ip[2], ip[3]
    u = min(max((x - fp[2]) / fp[4], 0.0), nx - 1.0)
    v = min(max((y - fp[3]) / fp[5], 0.0), ny - 1.0)
    i = min(int(u), nx - 2)
    j = min(int(v), ny - 2)
    fu = u - i
    fv = v - j
    k00 = j * nx + i
    k01 = k00 + nx
    w00 = (1 - fu) * (1 - fv)
    w10 = fu * (1 - fv)
    w01 = (1 - fu) * fv
    w11 = fu * fv
    cx = w00 * tens[k00, 3] + w10 * tens[k00 + 1, 3] + w01 * tens[k01, 3] + w11 * tens[k01 + 1, 3]
    cy = w00 * tens[k00, 4] + w10 * tens[k00 + 1, 4] + w01 * tens[k01, 4] + w11 * tens[k01 + 1, 4]
    return cx, cy


@njit_inline
def filled_at(fd, x, y, hint, m11, m12, m22):
    """(True, m'11, m'12, m'22): the filled metric M' at (x, y) from the true M there.

    For P1 fields ``hint[0]`` must be the triangle holding (x, y) (engine.fields.locate just
    set it). Inlined into engine.fields.metric_at: it only calls the line field's
    interpolation, which takes the few arrays it reads, not the field-data tuple."""
    ip, fp, tens = fd.iparams, fd.fparams, fd.tens
    eps, a1 = fp[6], fp[7]
    t = 0.5 * (m11 + m22)
    a = 0.5 * (m11 - m22)
    b = m12
    r = np.sqrt(a * a + b * b)
    if not (t > 0.0) or r >= a1 * t:
        return True, m11, m12, m22
    s = r / (a1 * t)
    g = 1.0 - s * s * (3.0 - 2.0 * s)
    if ip[0] == KIND_P1:
        cx, cy = _cross_p1(fd.verts, fd.tris, tens, hint[0], x, y)
    else:
        cx, cy = _cross_grid(ip, fp, tens, x, y)
    # |c| < 1 where the corners' line fields disagree: at a seam (c against −c) and around a
    # singularity. The fourth power makes M' isotropic there (anisotropy ε g |c|⁵ < τ for
    # |c| ≲ 0.55 with ε = 0.02, τ = 1e-3), so lines stop instead of turning 90° inside the seam.
    c2 = cx * cx + cy * cy
    k = eps * t * g * c2 * c2
    a += k * cx
    b += k * cy
    return True, t + a, b, t - a
