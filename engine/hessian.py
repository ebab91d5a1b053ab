"""Hessian recovery of a P1 solution: unstructured meshes and pixel grids (paper Eq. 3).

Results are rows (hxx, hxy, hyy) of ∂²u/∂x², ∂²u/∂x∂y, ∂²u/∂y², in solution units per
Euclidean length².

Meshes
------
``lsq`` (default): at each vertex i, the quadratic
    u(x) − u_i = g·(x − x_i) + ½ (x − x_i)ᵀ H (x − x_i)
is fitted by least squares to the values of a vertex patch (5 unknowns). The patch is the
1-ring when it has ≥ 6 neighbours and i is interior; boundary vertices and small rings use the
2-ring (one-sided fits need more points), and a 3-ring if the fit is still ill-conditioned.
Exact for quadratic polynomials at every vertex whose patch is not degenerate.

``l2``: double L2 projection with lumped mass (Clément-like averaging): the P0 gradient of the
P1 solution is projected onto P1 (area-weighted average of the incident triangles), then the
same is done for each gradient component; H is symmetrised. Boundary vertices, where this is
only first-order one-sided, take the mean Hessian of their interior neighbours. Exact for
quadratics at vertices two rings inside a translation-invariant mesh; on irregular meshes its
pointwise error does *not* vanish under refinement (about 0.3·|H| RMS on jittered Delaunay
meshes, a known property of averaging recoveries), which is one of the things this tool lets
users see.

Grids (images)
--------------
``gaussian`` (default): derivatives of a Gaussian of standard deviation σ pixels
(sampled kernels whose moments are corrected to be exact on quadratics, radius 4σ), i.e. the
Hessian of the solution seen at scale σ. ``fd``: second-order central finite differences (one-sided at the border).
"""

import numpy as np

from ._jit import njit, njit_borrowing, njit_inner
from .eigen import deviator
from .errors import ParameterError, SourceError
from .filters import correlate1d
from .operations import boundary_vertices, edge_csr, mesh_edges

MESH_METHODS = ("lsq", "l2")
GRID_METHODS = ("gaussian", "fd")


@njit_inner
def _solve5(A, b):
    """Gaussian elimination with partial pivoting on a 5×5 system; False if singular."""
    n = 5
    M = A.copy()
    x = b.copy()
    big = 0.0
    for i in range(n):
        big = max(big, abs(M[i, i]))
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if abs(M[p, c]) <= 1e-10 * big:
            return False
        if p != c:
            for k in range(n):
                M[c, k], M[p, k] = M[p, k], M[c, k]
            x[c], x[p] = x[p], x[c]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for k in range(c, n):
                M[r, k] -= f * M[c, k]
            x[r] -= f * x[c]
    for c in range(n - 1, -1, -1):
        s = x[c]
        for k in range(c + 1, n):
            s -= M[c, k] * x[k]
        x[c] = s / M[c, c]
    for k in range(n):  # not b[:] = x: numba compiles a slice assignment's shape-mismatch message
        b[k] = x[k]
    return True


@njit_borrowing
def _gather_rings(i, rings, indptr, nbrs, mark, stamp, patch):
    """Vertices within ``rings`` edges of i (excluding i) into patch; returns their count."""
    mark[i] = stamp
    count = 0
    start = 0
    # ring 1
    for k in range(indptr[i], indptr[i + 1]):
        j = nbrs[k]
        if mark[j] != stamp and count < patch.shape[0]:
            mark[j] = stamp
            patch[count] = j
            count += 1
    for _ in range(rings - 1):
        end = count
        for q in range(start, end):
            v = patch[q]
            for k in range(indptr[v], indptr[v + 1]):
                j = nbrs[k]
                if mark[j] != stamp and count < patch.shape[0]:
                    mark[j] = stamp
                    patch[count] = j
                    count += 1
        start = end
    return count


@njit
def _fit(i, patch, count, verts, values, out):
    """Least-squares quadratic over patch[:count]; writes out[i]; False if ill-conditioned.

    The fit is done in the patch's principal frame, each axis scaled by the patch's RMS extent
    along it, so that stretched boundary-layer patches stay well conditioned.
    """
    if count < 5:
        return False
    xi, yi, ui = verts[i, 0], verts[i, 1], values[i]
    sxx = 0.0
    sxy = 0.0
    syy = 0.0
    for q in range(count):
        j = patch[q]
        dx = verts[j, 0] - xi
        dy = verts[j, 1] - yi
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    # principal axes of the patch: Q = [[c, -s], [s, c]], extents s1 >= s2
    t, a, _, r = deviator(sxx, sxy, syy)
    phi = 0.5 * np.arctan2(sxy, a)
    c, s = np.cos(phi), np.sin(phi)
    e1 = np.sqrt((t + r) / count)
    e2 = np.sqrt(max(t - r, 0.0) / count)
    if e1 <= 0.0 or e2 <= 1e-9 * e1:
        return False
    A = np.zeros((5, 5))
    b = np.zeros(5)
    row = np.empty(5)
    for q in range(count):
        j = patch[q]
        dx = verts[j, 0] - xi
        dy = verts[j, 1] - yi
        xs = (c * dx + s * dy) / e1
        ys = (-s * dx + c * dy) / e2
        row[0] = xs
        row[1] = ys
        row[2] = 0.5 * xs * xs
        row[3] = xs * ys
        row[4] = 0.5 * ys * ys
        du = values[j] - ui
        for rr in range(5):
            b[rr] += row[rr] * du
            for cc in range(5):
                A[rr, cc] += row[rr] * row[cc]
    if not _solve5(A, b):
        return False
    # K (scaled local frame) -> H = Q diag(1/e) K diag(1/e) Q^T
    k11 = b[2] / (e1 * e1)
    k12 = b[3] / (e1 * e2)
    k22 = b[4] / (e2 * e2)
    out[i, 0] = c * c * k11 - 2.0 * c * s * k12 + s * s * k22
    out[i, 1] = c * s * (k11 - k22) + (c * c - s * s) * k12
    out[i, 2] = s * s * k11 + 2.0 * c * s * k12 + c * c * k22
    return True


@njit
def _lsq_kernel(verts, values, indptr, nbrs, on_boundary, out):
    n = verts.shape[0]
    mark = np.full(n, -1, np.int64)
    patch = np.empty(512, np.int64)
    failed = 0
    for i in range(n):
        if indptr[i + 1] == indptr[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            continue
        deg = indptr[i + 1] - indptr[i]
        rings = 1 if (deg >= 6 and not on_boundary[i]) else 2
        ok = False
        while rings <= 3 and not ok:
            count = _gather_rings(i, rings, indptr, nbrs, mark, i * 4 + rings, patch)
            ok = _fit(i, patch, count, verts, values, out)
            rings += 1
        if not ok:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            failed += 1
    return failed


def _check_values(vertices, values, where):
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or len(v) != len(vertices):
        raise SourceError(f"{where}: the solution must be one scalar per vertex ({len(vertices)}), got shape {v.shape}")
    bad = ~np.isfinite(v)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SourceError(
            f"{where}: {int(bad.sum())} solution values are NaN or infinite; the first is at vertex {i} "
            f"(x, y) = ({vertices[i][0]:.6g}, {vertices[i][1]:.6g})"
        )
    return np.ascontiguousarray(v)


def hessian_lsq(vertices, triangles, values, where="solution"):
    """Quadratic least-squares Hessian at every vertex: (N, 3) rows (hxx, hxy, hyy).

    Vertices whose patch stays degenerate up to the 3-ring get H = 0 (counted in the returned
    ``failed`` attribute-free tuple: (hessian, failed)).
    """
    v = np.ascontiguousarray(np.asarray(vertices, np.float64)[:, :2])
    u = _check_values(v, values, where)
    t = np.asarray(triangles, np.int64)
    indptr, nbrs = edge_csr(mesh_edges(t), len(v))
    out = np.zeros((len(v), 3))
    failed = _lsq_kernel(v, u, indptr, nbrs, boundary_vertices(t, len(v)), out)
    return out, int(failed)


def _p0_gradients(v, t, u):
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    du1, du2 = u[t[:, 1]] - u[t[:, 0]], u[t[:, 2]] - u[t[:, 0]]
    gx = (du1 * e2[:, 1] - du2 * e1[:, 1]) / det
    gy = (du2 * e1[:, 0] - du1 * e2[:, 0]) / det
    return gx, gy, 0.5 * np.abs(det)


def _project_p1(t, values_p0, area, n):
    num = np.zeros(n)
    den = np.zeros(n)
    for k in range(3):
        np.add.at(num, t[:, k], area * values_p0)
        np.add.at(den, t[:, k], area)
    return num / np.where(den > 0, den, 1.0)


def hessian_l2(vertices, triangles, values, where="solution"):
    """Double L2 projection (lumped mass) Hessian: (N, 3) rows (hxx, hxy, hyy), and 0."""
    v = np.asarray(vertices, np.float64)[:, :2]
    u = _check_values(v, values, where)
    t = np.asarray(triangles, np.int64)
    n = len(v)
    gx, gy, area = _p0_gradients(v, t, u)
    ux = _project_p1(t, gx, area, n)
    uy = _project_p1(t, gy, area, n)
    gxx, gxy, _ = _p0_gradients(v, t, ux)
    gyx, gyy, _ = _p0_gradients(v, t, uy)
    H = np.column_stack(
        [
            _project_p1(t, gxx, area, n),
            0.5 * (_project_p1(t, gxy, area, n) + _project_p1(t, gyx, area, n)),
            _project_p1(t, gyy, area, n),
        ]
    )
    bnd = boundary_vertices(t, n)
    if bnd.any() and not bnd.all():
        e = mesh_edges(t)
        # mean over interior neighbours for boundary vertices
        acc = np.zeros((n, 3))
        cnt = np.zeros(n)
        for a, b in ((0, 1), (1, 0)):
            src, dst = e[:, a], e[:, b]
            use = bnd[dst] & ~bnd[src]
            np.add.at(acc, dst[use], H[src[use]])
            np.add.at(cnt, dst[use], 1.0)
        fix = bnd & (cnt > 0)
        H[fix] = acc[fix] / cnt[fix, None]
    return H, 0


def recover_hessian(vertices, triangles, values, method="lsq", where="solution"):
    """Hessian rows (N, 3) by ``method`` ("lsq" or "l2"); returns (hessian, failed vertices)."""
    if method == "lsq":
        return hessian_lsq(vertices, triangles, values, where)
    if method == "l2":
        return hessian_l2(vertices, triangles, values, where)
    raise ParameterError(f"--hessian-method must be one of {', '.join(MESH_METHODS)}, got {method!r}")


def gaussian_kernels(sigma, truncate=4.0):
    """Sampled 1-D Gaussian smoothing, first- and second-derivative correlation kernels.

    Their moments are corrected so that they are exact on polynomials of degree 2:
    Σw0 = 1; Σw1 = 0, Σ i·w1 = 1; Σw2 = 0, Σ i·w2 = 0, Σ i²·w2 = 2 (i in grid nodes).
    """
    r = max(1, int(np.ceil(truncate * sigma)))
    i = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (i / sigma) ** 2)
    w0 = g / g.sum()
    w1 = i * g
    w1 = w1 / (i * w1).sum()
    w2 = (i * i / sigma**4 - 1.0 / sigma**2) * g
    w2 = w2 - w0 * w2.sum()
    w2 = 2.0 * w2 / (i * i * w2).sum()
    return w0, w1, w2


def hessian_grid(values, method="gaussian", sigma=1.0, spacing=(1.0, 1.0), where="image"):
    """Hessian of a node grid (ny, nx) → (ny, nx, 3) rows (hxx, hxy, hyy); x along columns.

    ``gaussian``: Gaussian-derivative filters of standard deviation ``sigma`` grid nodes
    (:func:`gaussian_kernels`, exact on quadratics; reflecting borders). ``fd``: central second differences (np.gradient twice).
    """
    u = np.asarray(values, dtype=np.float64)
    if u.ndim != 2:
        raise SourceError(f"{where}: a grid solution must be 2-D (ny, nx), got shape {u.shape}")
    bad = ~np.isfinite(u)
    if bad.any():
        j, i = np.argwhere(bad)[0]
        raise SourceError(
            f"{where}: {int(bad.sum())} values are NaN or infinite; the first at pixel (x, y) = ({i}, {j})"
        )
    dx, dy = float(spacing[0]), float(spacing[1])
    if method == "gaussian":
        if not (sigma > 0):
            raise ParameterError(f"--image-sigma must be positive (pixels), got {sigma!r}")
        w0, w1, w2 = gaussian_kernels(sigma)
        along_x = lambda a, w: correlate1d(a, w, axis=1)
        along_y = lambda a, w: correlate1d(a, w, axis=0)
        hxx = along_y(along_x(u, w2), w0) / (dx * dx)
        hyy = along_x(along_y(u, w2), w0) / (dy * dy)
        hxy = along_y(along_x(u, w1), w1) / (dx * dy)
    elif method == "fd":
        uy, ux = np.gradient(u, dy, dx)
        hxy_a, hxx = np.gradient(ux, dy, dx)
        hyy, hxy_b = np.gradient(uy, dy, dx)
        hxy = 0.5 * (hxy_a + hxy_b)
    else:
        raise ParameterError(f"--image-hessian must be one of {', '.join(GRID_METHODS)}, got {method!r}")
    return np.stack([hxx, hxy, hyy], axis=-1)
