"""Metric operations on (vertices, triangles, tensors) arrays: what users study with this tool.

Tensors are rows (m11, m12, m22) of symmetric positive-definite matrices in 1/length²
(Euclidean); a target size h along a unit direction d is (dᵀ M d)^(-1/2). Every function returns
new arrays and never modifies its inputs.

- :func:`metric_from_hessian`: paper Eq. 5, λ̃ = min(max(C·|λ|, h_max⁻²), h_min⁻²).
- :func:`normalise_to_complexity`: L^p normalisation to a complexity N = ∫ √det M (Animate).
- :func:`smooth`: Laplacian smoothing, paper Eq. 14, on mesh edges or pixel-grid edges.
- :func:`gradation`: MMG-style size gradation (growth of at most ln(hgrad) per unit length).
- :func:`edge_growth`, :func:`triangle_growth`: how fast the sizes grow, per metric unit, along
  each edge (the measure :func:`gradation` bounds: after it, every edge's growth ≤ hgrad).
- :func:`intersect`: metric intersection by simultaneous reduction (Alauzet–Frey).
- :func:`clamp`: sizes in [h_min, h_max] and anisotropy h2/h1 ≤ a_max.
- :func:`fix_spd`: eigenvalues clamped to a positive floor (for non-SPD input).
"""

import numpy as np

from ._jit import njit, njit_inner
from .eigen import eigen_decompose
from .errors import MetricError, ParameterError

C_PER_ERROR_2D = 2.0 / 9.0  # C = (2/9)/ε in 2-D: d²/(2(d+1)²)


# ----------------------------------------------------------------------------------------------
# mesh graphs
# ----------------------------------------------------------------------------------------------
def mesh_edges(triangles):
    """Unique undirected edges (E, 2), lower index first, of a triangle mesh."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    if len(t) == 0:
        return np.zeros((0, 2), np.int64)
    lo, hi = _edge_ends(t)
    n = int(hi.max()) + 1
    key = np.unique(lo * n + hi)
    return np.stack([key // n, key % n], axis=1)


def _edge_ends(t):
    a = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    b = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    return np.minimum(a, b), np.maximum(a, b)


def boundary_vertices(triangles, n_vertices):
    """Boolean (N,): vertices on an edge that belongs to a single triangle."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    on = np.zeros(n_vertices, bool)
    if len(t) == 0:
        return on
    lo, hi = _edge_ends(t)
    n = int(hi.max()) + 1
    key, count = np.unique(lo * n + hi, return_counts=True)
    single = key[count == 1]
    on[single // n] = True
    on[single % n] = True
    return on


def grid_edges(ny, nx):
    """Edges (E, 2) between 4-neighbour nodes of an (ny, nx) row-major grid."""
    k = np.arange(ny * nx, dtype=np.int64).reshape(ny, nx)
    h = np.stack([k[:, :-1].ravel(), k[:, 1:].ravel()], 1)
    v = np.stack([k[:-1, :].ravel(), k[1:, :].ravel()], 1)
    return np.concatenate([h, v])


def edge_csr(edges, n_vertices):
    """Vertex adjacency in CSR form (indptr (N+1,), neighbours) from undirected edges."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    src = np.concatenate([e[:, 0], e[:, 1]])
    dst = np.concatenate([e[:, 1], e[:, 0]])
    order = np.argsort(src, kind="stable")
    counts = np.bincount(src, minlength=n_vertices)
    indptr = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    return indptr, np.ascontiguousarray(dst[order])


def vertex_areas(vertices, triangles):
    """Lumped (one third of each incident triangle) area of each vertex, Euclidean units²."""
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area = 0.5 * np.abs((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))
    out = np.zeros(len(v))
    for k in range(3):
        np.add.at(out, t[:, k], area / 3.0)
    return out


# ----------------------------------------------------------------------------------------------
# eigen-decomposition helpers (vectorised)
# ----------------------------------------------------------------------------------------------
def _eig(t):
    """(λ1, λ2, c, s) of symmetric rows (may be indefinite): λ1 ≥ λ2, e1 = (c, s)."""
    l1, l2, e1 = eigen_decompose(t)
    return l1, l2, e1[:, 0], e1[:, 1]


def _compose(l1, l2, c, s):
    """Rows of R diag(l1, l2) Rᵀ with R = [[c, −s], [s, c]]."""
    return np.column_stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c])


def _as_rows(tensors, what="tensors"):
    t = np.array(tensors, dtype=np.float64)
    if t.ndim != 2 or t.shape[1] != 3:
        raise MetricError(f"{what} must be an (N, 3) array of (m11, m12, m22), got shape {t.shape}")
    return t


def _check_sizes(hmin, hmax):
    if hmin is not None and not (np.isfinite(hmin) and hmin > 0):
        raise ParameterError(f"--hmin must be a positive size, got {hmin!r}")
    if hmax is not None and not (np.isfinite(hmax) and hmax > 0):
        raise ParameterError(f"--hmax must be a positive size, got {hmax!r}")
    if hmin is not None and hmax is not None and hmin > hmax:
        raise ParameterError(f"--hmin {hmin:g} is larger than --hmax {hmax:g}")


# ----------------------------------------------------------------------------------------------
# metrics from Hessians (paper Eq. 5) and normalisation
# ----------------------------------------------------------------------------------------------
def c_from_error(error):
    """C = (2/9)/ε for a target interpolation error ε (2-D)."""
    if not (np.isfinite(error) and error > 0):
        raise ParameterError(f"--error must be a positive number, got {error!r}")
    return C_PER_ERROR_2D / error


def metric_from_hessian(hessian, C, hmin, hmax):
    """Paper Eq. 5: M = R diag(λ̃1, λ̃2) Rᵀ, λ̃ = min(max(C·|λ|, hmax⁻²), hmin⁻²).

    ``hessian`` rows (hxx, hxy, hyy) in solution units / length²; C scales them to 1/length²;
    hmin ≤ hmax are Euclidean sizes.
    """
    H = _as_rows(hessian, "hessian")
    if not (np.isfinite(C) and C > 0):
        raise ParameterError(f"--C must be a positive number, got {C!r}")
    _check_sizes(hmin, hmax)
    l1, l2, c, s = _eig(H)
    lo, hi = float(hmax) ** -2, float(hmin) ** -2
    m1 = np.clip(C * np.abs(l1), lo, hi)
    m2 = np.clip(C * np.abs(l2), lo, hi)
    return _compose(m1, m2, c, s)


def complexity(tensors, areas):
    """N = ∫ √det M ≈ Σ_i area_i √det M_i (lumped vertex areas), dimensionless."""
    t = _as_rows(tensors)
    det = np.maximum(t[:, 0] * t[:, 2] - t[:, 1] ** 2, 0.0)
    return float(np.sum(np.asarray(areas) * np.sqrt(det)))


def normalise_to_complexity(hessian, areas, target, p=1.0, hmin=None, hmax=None):
    """L^p-normalised metric of complexity ≈ ``target`` (Animate's formula, d = 2):

    M = (N / ∫ det|H|^(p/(2p+2))) · det|H|^(−1/(2p+2)) · |H|, then sizes clamped to
    [hmin, hmax]. ``|H|`` has eigenvalues |λ| floored at 1e-12·max|λ| (so det > 0); ``areas``
    are the lumped vertex areas (Euclidean) used for the integral. p = ∞ is allowed (np.inf).
    """
    H = _as_rows(hessian, "hessian")
    if not (np.isfinite(target) and target > 0):
        raise ParameterError(f"--complexity must be a positive number, got {target!r}")
    if not (p > 0):
        raise ParameterError(f"--norm-order p must be positive (or inf), got {p!r}")
    _check_sizes(hmin, hmax)
    l1, l2, c, s = _eig(H)
    a1, a2 = np.abs(l1), np.abs(l2)
    floor = 1e-12 * max(float(np.max(np.maximum(a1, a2))), 1e-300)
    a1, a2 = np.maximum(a1, floor), np.maximum(a2, floor)
    det = a1 * a2
    if np.isinf(p):
        scale_local = np.ones_like(det)
        integral = float(np.sum(areas * np.sqrt(det)))
    else:
        scale_local = det ** (-1.0 / (2 * p + 2))
        integral = float(np.sum(areas * det ** (p / (2 * p + 2))))
    k = target / integral
    m1, m2 = k * scale_local * a1, k * scale_local * a2
    if hmax is not None:
        m1, m2 = np.maximum(m1, hmax**-2), np.maximum(m2, hmax**-2)
    if hmin is not None:
        m1, m2 = np.minimum(m1, hmin**-2), np.minimum(m2, hmin**-2)
    return _compose(m1, m2, c, s)


# ----------------------------------------------------------------------------------------------
# clamping and repair
# ----------------------------------------------------------------------------------------------
def clamp(tensors, hmin=None, hmax=None, max_anisotropy=None):
    """Sizes clamped to [hmin, hmax] (Euclidean) and anisotropy h2/h1 to ≤ max_anisotropy.

    The anisotropy clamp raises the small eigenvalue: λ2 ≥ λ1 / a_max² (keeps the smallest size).
    """
    t = _as_rows(tensors)
    _check_sizes(hmin, hmax)
    if max_anisotropy is not None and not (max_anisotropy >= 1):
        raise ParameterError(f"--max-anisotropy must be ≥ 1, got {max_anisotropy!r}")
    l1, l2, c, s = _eig(t)
    if hmax is not None:
        l1, l2 = np.maximum(l1, hmax**-2), np.maximum(l2, hmax**-2)
    if hmin is not None:
        l1, l2 = np.minimum(l1, hmin**-2), np.minimum(l2, hmin**-2)
    if max_anisotropy is not None:
        l2 = np.maximum(l2, l1 / float(max_anisotropy) ** 2)
    return _compose(l1, l2, c, s)


def fix_spd(tensors, floor):
    """(tensors with eigenvalues clamped to ≥ floor (1/length²), number of rows changed).

    NaN/infinite rows are not repaired (they raise :class:`MetricError`, naming the first).
    """
    t = _as_rows(tensors)
    bad = ~np.isfinite(t).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise MetricError(
            f"{int(bad.sum())} metric tensors are NaN or infinite (first: vertex {i}); --fix-spd cannot repair them"
        )
    if not (floor > 0):
        raise ParameterError(f"fix_spd floor must be positive, got {floor!r}")
    l1, l2, c, s = _eig(t)
    changed = (l2 < floor) | (l1 < floor)
    out = t.copy()
    if changed.any():
        out[changed] = _compose(np.maximum(l1[changed], floor), np.maximum(l2[changed], floor), c[changed], s[changed])
    return out, int(changed.sum())


def clamp_anisotropy_spd(tensors, ratio):
    """(tensors with λ2 raised to at least ``ratio``·λ1, number of rows changed).

    The repair for tensors that came back indefinite after a round trip through float32 (a
    Blender attribute): the larger eigenvalue and the eigenvectors are kept. Rows that are
    NaN/infinite or have λ1 ≤ 0 cannot be repaired and are left as they are (the caller
    reports them, e.g. with :func:`engine.fields.check_spd`).
    """
    if not (0.0 < ratio < 1.0):
        raise ParameterError(f"clamp ratio must be in (0, 1), got {ratio!r}")
    t = _as_rows(tensors)
    l1, l2, c, s = _eig(t)
    with np.errstate(invalid="ignore"):
        fix = np.isfinite(t).all(axis=1) & (l1 > 0) & (l2 < ratio * l1)
    out = t.copy()
    if fix.any():
        out[fix] = _compose(l1[fix], ratio * l1[fix], c[fix], s[fix])
    return out, int(fix.sum())


# ----------------------------------------------------------------------------------------------
# Laplacian smoothing, paper Eq. 14
# ----------------------------------------------------------------------------------------------
@njit
def _smooth_kernel(tens, indptr, nbrs, weights, iterations, relax):
    n = tens.shape[0]
    cur = tens.copy()
    nxt = tens.copy()
    for _ in range(iterations):
        for i in range(n):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            wsum = 0.0
            for k in range(indptr[i], indptr[i + 1]):
                j = nbrs[k]
                w = weights[k]
                s0 += w * (cur[j, 0] - cur[i, 0])
                s1 += w * (cur[j, 1] - cur[i, 1])
                s2 += w * (cur[j, 2] - cur[i, 2])
                wsum += w
            if wsum > 0.0:
                nxt[i, 0] = cur[i, 0] + relax * s0 / wsum
                nxt[i, 1] = cur[i, 1] + relax * s1 / wsum
                nxt[i, 2] = cur[i, 2] + relax * s2 / wsum
            else:
                nxt[i, 0] = cur[i, 0]
                nxt[i, 1] = cur[i, 1]
                nxt[i, 2] = cur[i, 2]
        cur, nxt = nxt, cur
    return cur


def smooth(vertices, edges, tensors, iterations, relax=0.1, index_base=0):
    """Paper Eq. 14, term by term: M_i ← M_i + ω Σ_j (M_j − M_i)/l_ij / Σ_j 1/l_ij.

    j runs over the vertices sharing an edge with i (``edges`` (E, 2)), l_ij is their Euclidean
    distance; all vertices are updated together (Jacobi) at each of ``iterations``. With
    0 < ω ≤ 1 each step is a convex combination, so SPD tensors stay SPD and sizes stay within
    their range. Works for any tensor-like rows (N, k). ``index_base``: how messages number
    vertices (1 for a Medit file's).
    """
    t = np.array(tensors, dtype=np.float64)
    iterations = int(iterations)
    if iterations < 0:
        raise ParameterError(f"--smooth must be ≥ 0 iterations, got {iterations}")
    if not (0 < relax <= 1):
        raise ParameterError(f"--relax ω must be in (0, 1], got {relax!r}")
    if iterations == 0:
        return t
    v = np.asarray(vertices, np.float64)
    indptr, nbrs = edge_csr(edges, len(t))
    src = np.repeat(np.arange(len(t)), np.diff(indptr))
    length = np.sqrt(((v[nbrs] - v[src]) ** 2).sum(axis=1))
    if np.any(length <= 0):
        k = int(np.flatnonzero(length <= 0)[0])
        raise MetricError(
            f"vertices {src[k] + index_base} and {nbrs[k] + index_base} coincide (a zero-length edge); cannot smooth"
        )
    squeeze = t.ndim == 1
    t2 = np.ascontiguousarray(t.reshape(len(t), -1))
    if t2.shape[1] != 3:
        raise MetricError(f"smooth expects (N, 3) tensor rows, got shape {t.shape}")
    out = _smooth_kernel(t2, indptr, nbrs, 1.0 / length, iterations, float(relax))
    return out[:, 0] if squeeze else out


def smooth_mesh(vertices, triangles, tensors, iterations, relax=0.1):
    """Eq. 14 on the edges of a triangle mesh."""
    return smooth(vertices, mesh_edges(triangles), tensors, iterations, relax)


@njit
def _smooth_grid_kernel(tens, iterations, relax, wx, wy):
    ny, nx = tens.shape[0], tens.shape[1]
    cur = tens.copy()
    nxt = tens.copy()
    for _ in range(iterations):
        for j in range(ny):
            for i in range(nx):
                wsum = 0.0
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                if i > 0:
                    wsum += wx
                    s0 += wx * (cur[j, i - 1, 0] - cur[j, i, 0])
                    s1 += wx * (cur[j, i - 1, 1] - cur[j, i, 1])
                    s2 += wx * (cur[j, i - 1, 2] - cur[j, i, 2])
                if i < nx - 1:
                    wsum += wx
                    s0 += wx * (cur[j, i + 1, 0] - cur[j, i, 0])
                    s1 += wx * (cur[j, i + 1, 1] - cur[j, i, 1])
                    s2 += wx * (cur[j, i + 1, 2] - cur[j, i, 2])
                if j > 0:
                    wsum += wy
                    s0 += wy * (cur[j - 1, i, 0] - cur[j, i, 0])
                    s1 += wy * (cur[j - 1, i, 1] - cur[j, i, 1])
                    s2 += wy * (cur[j - 1, i, 2] - cur[j, i, 2])
                if j < ny - 1:
                    wsum += wy
                    s0 += wy * (cur[j + 1, i, 0] - cur[j, i, 0])
                    s1 += wy * (cur[j + 1, i, 1] - cur[j, i, 1])
                    s2 += wy * (cur[j + 1, i, 2] - cur[j, i, 2])
                f = relax / wsum
                nxt[j, i, 0] = cur[j, i, 0] + f * s0
                nxt[j, i, 1] = cur[j, i, 1] + f * s1
                nxt[j, i, 2] = cur[j, i, 2] + f * s2
        cur, nxt = nxt, cur
    return cur


def smooth_grid(tensors, iterations, relax=0.1, spacing=(1.0, 1.0)):
    """Eq. 14 on a node grid (ny, nx, 3): the 4-neighbours of each node, l = spacing (dx, dy).

    The same operator as :func:`smooth` on :func:`grid_edges` (weights 1/dx, 1/dy), without
    the indirection.
    """
    t = np.array(tensors, np.float64)
    if t.ndim != 3 or t.shape[2] != 3 or t.shape[0] < 2 or t.shape[1] < 2:
        raise MetricError(f"smooth_grid expects (ny >= 2, nx >= 2, 3) tensors, got shape {t.shape}")
    iterations = int(iterations)
    if iterations < 0:
        raise ParameterError(f"--smooth must be ≥ 0 iterations, got {iterations}")
    if not (0 < relax <= 1):
        raise ParameterError(f"--relax ω must be in (0, 1], got {relax!r}")
    if iterations == 0:
        return t
    return _smooth_grid_kernel(np.ascontiguousarray(t), iterations, float(relax), 1.0 / spacing[0], 1.0 / spacing[1])


# ----------------------------------------------------------------------------------------------
# intersection and gradation
# ----------------------------------------------------------------------------------------------
@njit_inner
def _intersect2(a11, a12, a22, b11, b12, b22):
    """M1 ∩ M2 by simultaneous reduction: P = eigenvectors of M1⁻¹M2, w_i = max(p_iᵀM1p_i,
    p_iᵀM2p_i), M = P⁻ᵀ diag(w) P⁻¹ (Alauzet–Frey)."""
    det_a = a11 * a22 - a12 * a12
    # N = A^-1 B
    i11, i12, i22 = a22 / det_a, -a12 / det_a, a11 / det_a
    n11 = i11 * b11 + i12 * b12
    n12 = i11 * b12 + i12 * b22
    n21 = i12 * b11 + i22 * b12
    n22 = i12 * b12 + i22 * b22
    tr = 0.5 * (n11 + n22)
    disc = 0.25 * (n11 - n22) ** 2 + n12 * n21
    if disc < 0.0:
        disc = 0.0
    sq = np.sqrt(disc)
    if sq <= 1e-12 * abs(tr):
        # B = μ A: the intersection is the larger of the two
        if tr >= 1.0:
            return b11, b12, b22
        return a11, a12, a22
    l1 = tr + sq
    # eigenvectors of N (2×2 general, real eigenvalues since similar to a symmetric matrix)
    if abs(n12) > abs(n21):
        p1x, p1y = n12, l1 - n11
    else:
        p1x, p1y = l1 - n22, n21
    if abs(p1x) + abs(p1y) == 0.0:
        p1x, p1y = 1.0, 0.0
    # second eigenvector is A-orthogonal to the first: p2 ⟂ A p1
    ax = a11 * p1x + a12 * p1y
    ay = a12 * p1x + a22 * p1y
    p2x, p2y = -ay, ax
    # w_i = max(p_i^T A p_i, p_i^T B p_i)
    wa1 = a11 * p1x * p1x + 2 * a12 * p1x * p1y + a22 * p1y * p1y
    wb1 = b11 * p1x * p1x + 2 * b12 * p1x * p1y + b22 * p1y * p1y
    wa2 = a11 * p2x * p2x + 2 * a12 * p2x * p2y + a22 * p2y * p2y
    wb2 = b11 * p2x * p2x + 2 * b12 * p2x * p2y + b22 * p2y * p2y
    w1 = max(wa1, wb1)
    w2 = max(wa2, wb2)
    # M = P^-T diag(w) P^-1 with P = [p1 p2]
    det_p = p1x * p2y - p2x * p1y
    q11, q12 = p2y / det_p, -p2x / det_p  # rows of P^-1
    q21, q22 = -p1y / det_p, p1x / det_p
    m11 = w1 * q11 * q11 + w2 * q21 * q21
    m12 = w1 * q11 * q12 + w2 * q21 * q22
    m22 = w1 * q12 * q12 + w2 * q22 * q22
    return m11, m12, m22


@njit
def _intersect_many(a, b, out):
    for k in range(a.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = _intersect2(a[k, 0], a[k, 1], a[k, 2], b[k, 0], b[k, 1], b[k, 2])


def intersect(tensors_a, tensors_b):
    """Row-wise intersection of two SPD metric fields (the largest metric contained in both
    unit balls' intersection; sizes are the smaller of the two in every direction)."""
    a = np.ascontiguousarray(_as_rows(tensors_a))
    b = np.ascontiguousarray(_as_rows(tensors_b))
    if a.shape != b.shape:
        raise MetricError(f"cannot intersect metrics of different lengths ({len(a)} and {len(b)})")
    out = np.empty_like(a)
    _intersect_many(a, b, out)
    return out


@njit
def _gradation_kernel(verts, edges, tens, log_beta, max_sweeps, rtol):
    """Sweeps over edges: M_j ← M_j ∩ η² M_i with η = 1/(1 + ℓ_Mi(e) ln β), both ways."""
    sweeps = 0
    for sweep in range(max_sweeps):
        sweeps = sweep + 1
        changed = False
        for e in range(edges.shape[0]):
            for side in range(2):
                i = edges[e, side]
                j = edges[e, 1 - side]
                dx = verts[j, 0] - verts[i, 0]
                dy = verts[j, 1] - verts[i, 1]
                q = tens[i, 0] * dx * dx + 2 * tens[i, 1] * dx * dy + tens[i, 2] * dy * dy
                ell = np.sqrt(q) if q > 0 else 0.0
                eta = 1.0 / (1.0 + ell * log_beta)
                g = eta * eta
                b11, b12, b22 = g * tens[i, 0], g * tens[i, 1], g * tens[i, 2]
                # is η² M_i ≤ M_j already? check M_j − η² M_i positive semi-definite
                d11 = tens[j, 0] - b11
                d12 = tens[j, 1] - b12
                d22 = tens[j, 2] - b22
                scale = tens[j, 0] + tens[j, 2]
                if d11 >= -rtol * scale and d22 >= -rtol * scale and d11 * d22 - d12 * d12 >= -rtol * scale * scale:
                    continue
                m11, m12, m22 = _intersect2(tens[j, 0], tens[j, 1], tens[j, 2], b11, b12, b22)
                tens[j, 0], tens[j, 1], tens[j, 2] = m11, m12, m22
                changed = True
        if not changed:
            break
    return sweeps


def gradation(vertices, edges, tensors, hgrad=1.3, max_sweeps=200):
    """MMG-style anisotropic gradation: along an edge pq, the metric of q is intersected with
    M_p scaled by η² = (1 + ℓ_Mp(pq)·ln hgrad)⁻², so sizes grow by at most a factor
    (1 + ℓ ln hgrad) over ℓ metric units (≈ hgrad per unit for short edges).

    Sweeps repeat until nothing changes (or ``max_sweeps``). Returns (tensors, sweeps).
    """
    if not (np.isfinite(hgrad) and hgrad > 1):
        raise ParameterError(f"--hgrad must be a number > 1, got {hgrad!r}")
    t = np.ascontiguousarray(_as_rows(tensors))
    v = np.ascontiguousarray(np.asarray(vertices, np.float64)[:, :2])
    e = np.ascontiguousarray(np.asarray(edges, np.int64).reshape(-1, 2))
    sweeps = _gradation_kernel(v, e, t, float(np.log(hgrad)), int(max_sweeps), 1e-9)
    return t, int(sweeps)


def _edge_metric_lengths(vertices, edges, tensors):
    """(ℓ_a, ℓ_b): each edge's metric length in the metric of its first and of its second end."""
    e = vertices[edges[:, 1]] - vertices[edges[:, 0]]

    def length(m):
        q = m[:, 0] * e[:, 0] ** 2 + 2.0 * m[:, 1] * e[:, 0] * e[:, 1] + m[:, 2] * e[:, 1] ** 2
        return np.sqrt(np.maximum(q, 0.0))

    return length(tensors[edges[:, 0]]), length(tensors[edges[:, 1]])


def edge_growth(vertices, edges, tensors):
    """How fast the metric changes along each edge: (E,) factors per metric unit, ≥ 1.

    The growth β of edge pq is the smallest for which the gradation condition holds at both
    ends in every direction: M_q ≥ M_p / (1 + ℓ_p ln β)² and M_p ≥ M_q / (1 + ℓ_q ln β)²,
    ℓ_p, ℓ_q the edge's metric lengths in M_p and M_q; so ln β = max over the two ends of
    (√μ − 1) / ℓ, μ the largest eigenvalue of M_q⁻¹ M_p (then of M_p⁻¹ M_q): the factor by which
    a size, in the direction that changes most, changes along the edge. That is what
    :func:`gradation` enforces with β = hgrad (it intersects M_q with M_p / (1 + ℓ_p ln hgrad)²),
    so after ``gradation(hgrad=β)`` no edge grows faster than β. For a short edge, β is the factor
    by which some size changes per metric unit along it (MMG's hgrad 1.3: 30 % per unit): the
    size along the edge (for a line along it: where its points fall) or the size across it (for
    a family of lines along it: how fast their spacing must change, ending or starting lines).
    Until 2026-12-25 only the size along the edge counted: a metric whose sizes across a family
    grow fast along it had a growth of 1. A degenerate edge (zero length in a metric) grows by 1.
    """
    v = np.asarray(vertices, np.float64)[:, :2]
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    t = _as_rows(tensors)
    la, lb = _edge_metric_lengths(v, e, t)
    ma, mb = t[e[:, 0]], t[e[:, 1]]
    mu_ab, mu_ba = _relative_extremes(ma, mb)  # largest eigenvalues of M_b⁻¹ M_a and M_a⁻¹ M_b
    with np.errstate(divide="ignore", invalid="ignore"):
        rate_a = np.where(la > 0.0, (np.sqrt(mu_ab) - 1.0) / la, 0.0)
        rate_b = np.where(lb > 0.0, (np.sqrt(mu_ba) - 1.0) / lb, 0.0)
    rate = np.maximum(np.maximum(rate_a, rate_b), 0.0)
    return np.exp(np.minimum(np.where(np.isfinite(rate), rate, 0.0), 700.0))  # e^700: a jump


def _relative_extremes(ma, mb):
    """(λ_max(M_b⁻¹ M_a), 1 / λ_min(M_b⁻¹ M_a)) of rows of SPD tensors: the generalised
    eigenvalues λ of det(M_a − λ M_b) = 0, λ² det M_b − λ c + det M_a = 0 with
    c = a11 b22 + a22 b11 − 2 a12 b12 (the largest factor by which M_a exceeds M_b in some
    direction, and M_b exceeds M_a)."""
    det_a = ma[:, 0] * ma[:, 2] - ma[:, 1] ** 2
    det_b = mb[:, 0] * mb[:, 2] - mb[:, 1] ** 2
    c = ma[:, 0] * mb[:, 2] + ma[:, 2] * mb[:, 0] - 2.0 * ma[:, 1] * mb[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(c * c - 4.0 * det_a * det_b, 0.0))
        lam_max = (c + root) / (2.0 * det_b)
        lam_min = 2.0 * det_a / (c + root)  # the other root, without cancellation
        return np.maximum(lam_max, 1.0), np.maximum(1.0 / lam_min, 1.0)


def triangle_growth(vertices, triangles, tensors):
    """(T,) the fastest :func:`edge_growth` of each triangle's three edges (per metric unit)."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return edge_growth(vertices, edges, tensors).reshape(3, -1).max(axis=0)
