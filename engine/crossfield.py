"""Cross fields of a metric, to fill its isotropic regions with tensor lines (issue 14).

A cross is four directions θ + kπ/2; it is stored as u = e^{4iθ} (Knöppel, Crane, Pinkall,
Schröder 2013, "Globally Optimal Direction Fields"), so that "smoothest" is linear. On the
support of the metric (P1 vertices; grid nodes; for analytic fields a sampling grid) the field
minimises::

    E(u) = uᴴ L u + Σ_i w_i |u_i − u0_i|²

L: the P1 cotangent Laplacian (dimensionless: the stiffness matrix of ∫|∇u|²), one complex
unknown per node (the plane needs no connection). Constraints, with s(α) = smoothstep(α/α₁) and
α = (λ1 − λ2)/(λ1 + λ2) at the node:

- the metric: u0 = e^{4iφ} (φ = the major eigenvector's angle), w = κ L_ii s(α);
- the domain boundary (walls, holes): u0 = mean of e^{4iβ} over the node's boundary edges
  (β = the edge's direction), w = κ L_ii (1 − s(α)).

κ = 1 (KAPPA): a fully anisotropic node is tied to its eigenvector as strongly as to its
neighbours. A stronger tie makes the field follow the eigenvector angle of nearly isotropic
nodes too, where that angle is noise (a photo's or a recovered Hessian's): with κ = 1000 a
smoothed-noise direction at α = 0.0008 froze into 1,238 singularities on 32 × 32 metric units,
with κ = 1 there are 4; on the MMG and SU2 metrics the share of spacing samples in the unit band
inside isotropic regions rises from 61 % / 77 % to 68 % / 84 %. Where α ≥ α₁ the tie hardly
matters: M' = M there, and in the blend zone M's own anisotropy outweighs the fill's ε.

So (L + W) u = W u0, one sparse SPD solve: Jacobi-preconditioned conjugate gradients in numba
(no scipy: the engine runs in Blender's Python). θ = arg(u)/4.

The tracer needs a *line* field (mod π) per family, so each node gets c = e^{2iθ} with a sign:
where α ≥ α₁/2 the sign that agrees with the eigenvector (c·e^{−2iφ} > 0), elsewhere the sign of
the neighbour it is reached from, along a maximum spanning tree of the edges' agreement |c_i·c_j|
grown from the anisotropic nodes (Prim). Where two branches meet with opposite signs there is a
*seam* (it must exist around a singularity: the cross's ±1/4 index is not a line field's); the
tree puts it on the edges whose directions disagree most, next to the singularities. (Grown in
decreasing α instead, the seams fell where fronts met in the order of α's noise: long curves
across SU2's isotropic far field, where 139 line ends stopped; 21 stop there now.) c goes into the filled
field (engine.crossfield_kernel: M' = M + ε t g(α) C). Across a seam c interpolates through 0,
M' is isotropic there and lines stop (STOP_ANISOTROPY), as they do at the singularities.

Singularities: the winding of arg u around a triangle, k ∈ {−1, 0, 1}; k = +1 is index +1/4
(valence 3), k = −1 is index −1/4 (valence 5). Index theorem: the indices of a boundary-aligned
field sum to χ (a disc: 1, i.e. four valence-3 points) minus the corners' share.
"""

import math
import time

import numpy as np

from ._jit import njit, njit_borrowing
from .eigen import angle_of, major_angle
from .eigen import anisotropy as tensor_anisotropy
from .io import grid_triangles
from .node_heap import TIES_ANY, heap_pop, heap_push
from .walls import boundary_edges

FILL_EPS = 0.02  # ε: anisotropy the filled metric has where the metric is isotropic
FILL_ALPHA1 = 0.05  # α₁: the fill fades out over anisotropy 0 → α₁ (M' = M above)
FILL_MIN_SHARE = 0.01  # fill only metrics isotropic on at least this share of the domain area
KAPPA = 1.0  # constraint weight, in units of the Laplacian's diagonal (see the docstring: noise)
ANALYTIC_NODES = 128  # sampling grid of analytic fields: nodes along the longer side
RELAX_STEPS = 4  # unit-magnitude relaxation steps after the linear solve
RELAX_WEIGHT = 0.05  # their weight, in units of the Laplacian's diagonal
GRID_MAX_NODES = 40000  # grid fields with more nodes are solved on a subsampled grid


# ----------------------------------------------------------------------------------------------
# support
# ----------------------------------------------------------------------------------------------
def _grid_support(x0, y0, dx, dy, nx, ny):
    gx, gy = np.meshgrid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
    return np.column_stack([gx.ravel(), gy.ravel()]), grid_triangles(ny, nx)


def support_of(field):
    """(vertices (N, 2), triangles (T, 3), tensors (N, 3), grid) on which to solve.

    ``grid`` is None for P1 fields, else (x0, y0, dx, dy, nx, ny) of the node grid (for grid
    fields possibly a subsampled one: the result is then interpolated to the field's nodes)."""
    from .fields import GridField, P1Field

    if isinstance(field, P1Field):
        return field.vertices, field.triangles, np.asarray(field.tensors, np.float64), None
    if isinstance(field, GridField):
        ny, nx = field.shape
        stride = max(1, int(math.ceil(math.sqrt(nx * ny / GRID_MAX_NODES))))
        sub = field.tensors[::stride, ::stride]
        sny, snx = sub.shape[:2]
        (x0, y0), (dx, dy) = field.origin, field.spacing
        grid = (x0, y0, dx * stride, dy * stride, snx, sny)
        v, t = _grid_support(*grid)
        return v, t, np.ascontiguousarray(sub.reshape(-1, 3)), grid
    x0, y0, x1, y1 = (float(v) for v in field.bbox)
    side = max(x1 - x0, y1 - y0) / (ANALYTIC_NODES - 1)
    nx = max(2, int(math.ceil((x1 - x0) / side)) + 1)
    ny = max(2, int(math.ceil((y1 - y0) / side)) + 1)
    grid = (x0, y0, (x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1), nx, ny)
    v, t = _grid_support(*grid)
    m = field.metric(v)
    bad = ~np.isfinite(m).all(axis=1)
    m[bad] = (1.0, 0.0, 1.0)
    return v, t, m, grid


# ----------------------------------------------------------------------------------------------
# Laplacian, CSR, conjugate gradients
# ----------------------------------------------------------------------------------------------
def cotan_laplacian(verts, tris):
    """CSR (indptr, indices, data) of the P1 stiffness matrix L (∫∇φ_i·∇φ_j, dimensionless).

    Each triangle adds ½ cot(angle at corner o) to the entries of the edge (i, j) opposite o:
    −w at (i, j) and (j, i), +w at (i, i) and (j, j). The contributions to one entry are summed
    in a fixed order (corner k = 0, 1, 2; then those four entries; then triangle order)."""
    verts = np.ascontiguousarray(verts, np.float64)
    tris = np.ascontiguousarray(tris, np.int64)
    n = len(verts)
    rows, cols, vals = _sorted_cotan_terms(verts, tris, n)
    start = np.flatnonzero(np.r_[True, (rows[1:] != rows[:-1]) | (cols[1:] != cols[:-1])]) if len(rows) else rows
    data = np.add.reduceat(vals, start) if len(vals) else vals
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(rows[start], minlength=n), out=indptr[1:])
    return indptr, np.ascontiguousarray(cols[start]), data


# the four terms of an edge (i, j) = (corner k + 1, corner k + 2): row and column offsets from
# corner k, and the sign of ½ cot(angle at k)
TERM_ROW = (1, 2, 1, 2)
TERM_COL = (2, 1, 1, 2)
TERM_SIGN = (-1.0, -1.0, 1.0, 1.0)


@njit
def _sorted_cotan_terms(verts, tris, n):
    """(rows, cols, vals) of the 12 Laplacian terms per triangle, sorted by (row, col) and, for
    equal entries, kept in the order of :func:`cotan_laplacian`: an LSD radix sort, the terms
    written straight into their column's bucket in that order, then stably moved by row.
    A vertex is the row (and the column) of 4 terms per triangle it belongs to."""
    nt = len(tris)
    m = 12 * nt
    ptr = np.zeros(n + 1, np.int64)
    for t in range(nt):
        for k in range(3):
            ptr[tris[t, k] + 1] += 4
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    r1 = np.empty(m, np.int64)
    c1 = np.empty(m, np.int64)
    v1 = np.empty(m)
    w = np.empty(nt)
    for k in range(3):
        for t in range(nt):  # ½ cot of the angle at corner k, for the edge opposite it
            o, i, j = tris[t, k], tris[t, (k + 1) % 3], tris[t, (k + 2) % 3]
            u0, u1 = verts[i, 0] - verts[o, 0], verts[i, 1] - verts[o, 1]
            v0, v1_ = verts[j, 0] - verts[o, 0], verts[j, 1] - verts[o, 1]
            w[t] = 0.5 * ((u0 * v0 + u1 * v1_) / max(abs(u0 * v1_ - u1 * v0), 1e-300))
        for block in range(4):  # (i, j, −w), (j, i, −w), (i, i, w), (j, j, w), in this order
            a = (k + TERM_ROW[block]) % 3  # corners k + 1 = i, k + 2 = j
            b = (k + TERM_COL[block]) % 3
            sign = TERM_SIGN[block]
            for t in range(nt):
                row, col = tris[t, a], tris[t, b]
                q = fill[col]
                fill[col] += 1
                r1[q], c1[q], v1[q] = row, col, sign * w[t]
    for i in range(len(fill)):  # a loop: a slice assignment compiles a formatted error (engine._jit.grown)
        fill[i] = ptr[i]
    rows = np.empty(m, np.int64)
    cols = np.empty(m, np.int64)
    vals = np.empty(m)
    for q in range(m):
        p = fill[r1[q]]
        fill[r1[q]] += 1
        rows[p], cols[p], vals[p] = r1[q], c1[q], v1[q]
    return rows, cols, vals


@njit
def _csr_diag(indptr, indices, data, out):
    for i in range(len(indptr) - 1):
        for k in range(indptr[i], indptr[i + 1]):
            if indices[k] == i:
                out[i] += data[k]


@njit
def _matvec(indptr, indices, data, w, x, out):
    """out = (L + diag w) x for x of shape (N, 2) (real and imaginary parts); returns the
    column dot products (x·out)₀, (x·out)₁ (summed in node order)."""
    d0 = 0.0
    d1 = 0.0
    for i in range(len(indptr) - 1):
        s0 = w[i] * x[i, 0]
        s1 = w[i] * x[i, 1]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            s0 += data[k] * x[j, 0]
            s1 += data[k] * x[j, 1]
        out[i, 0] = s0
        out[i, 1] = s1
        d0 += x[i, 0] * s0
        d1 += x[i, 1] * s1
    return d0, d1


@njit
def cg_solve(indptr, indices, data, w, rhs, x, tol, max_iter):
    """Jacobi-preconditioned CG for (L + diag w) x = rhs, both columns of (N, 2) at once (the
    same matrix: the real and imaginary parts of u). ``x`` is the start and the result.
    Returns (iterations, relative residual)."""
    n = len(w)
    diag = w.copy()
    _csr_diag(indptr, indices, data, diag)
    r = np.empty((n, 2))
    ap = np.empty((n, 2))
    _matvec(indptr, indices, data, w, x, ap)
    bnorm = 0.0
    for i in range(n):
        r[i, 0] = rhs[i, 0] - ap[i, 0]
        r[i, 1] = rhs[i, 1] - ap[i, 1]
        bnorm += rhs[i, 0] ** 2 + rhs[i, 1] ** 2
    bnorm = np.sqrt(bnorm) if bnorm > 0 else 1.0
    z = np.empty((n, 2))
    for i in range(n):
        z[i, 0] = r[i, 0] / diag[i]
        z[i, 1] = r[i, 1] / diag[i]
    p = z.copy()
    rz = np.zeros(2)
    for i in range(n):
        rz[0] += r[i, 0] * z[i, 0]
        rz[1] += r[i, 1] * z[i, 1]
    res = 1.0
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007  (the count is returned)
        pap0, pap1 = _matvec(indptr, indices, data, w, p, ap)
        a0 = rz[0] / pap0 if pap0 > 0 else 0.0
        a1 = rz[1] / pap1 if pap1 > 0 else 0.0
        rr = 0.0
        nz0 = 0.0
        nz1 = 0.0
        for i in range(n):  # one pass: x, r, and the preconditioned z for the next direction
            x[i, 0] += a0 * p[i, 0]
            x[i, 1] += a1 * p[i, 1]
            r[i, 0] -= a0 * ap[i, 0]
            r[i, 1] -= a1 * ap[i, 1]
            rr += r[i, 0] ** 2 + r[i, 1] ** 2
            z[i, 0] = r[i, 0] / diag[i]
            z[i, 1] = r[i, 1] / diag[i]
            nz0 += r[i, 0] * z[i, 0]
            nz1 += r[i, 1] * z[i, 1]
        res = np.sqrt(rr) / bnorm
        if res < tol:
            break
        b0 = nz0 / rz[0] if rz[0] > 0 else 0.0
        b1 = nz1 / rz[1] if rz[1] > 0 else 0.0
        rz[0], rz[1] = nz0, nz1
        for i in range(n):
            p[i, 0] = z[i, 0] + b0 * p[i, 0]
            p[i, 1] = z[i, 1] + b1 * p[i, 1]
    return it, res


@njit
def _start_from_nearest_constraint(adj_ptr, adj, constrained, x):
    """CG's starting point: each unconstrained node (``constrained`` False) takes the value x
    of the constrained node nearest to it in edges (breadth-first from all constrained nodes
    at once; ties go to the first reached). A field that is its boundary's value everywhere (an
    isotropic metric on a rectangle: θ = 0) then starts solved, instead of 0 inside, which CG
    had to fill in from the boundary, about one ring of nodes per iteration."""
    n = len(constrained)
    queue = np.empty(n, np.int64)
    seen = constrained.copy()
    head = 0
    tail = 0
    for i in range(n):
        if constrained[i]:
            queue[tail] = i
            tail += 1
    while head < tail:
        i = queue[head]
        head += 1
        for k in range(adj_ptr[i], adj_ptr[i + 1]):
            j = adj[k]
            if not seen[j]:
                seen[j] = True
                x[j, 0] = x[i, 0]
                x[j, 1] = x[i, 1]
                queue[tail] = j
                tail += 1


# ----------------------------------------------------------------------------------------------
# line-field signs (Prim's maximum spanning tree of the directions' agreement)
# ----------------------------------------------------------------------------------------------
@njit_borrowing
def _sign_key(c, fixed, j, v):
    """Priority of reaching node j from v: fixed nodes first, then the edges whose two line
    directions agree best (|c_j · c_v|, a maximum spanning tree)."""
    return abs(c[j, 0] * c[v, 0] + c[j, 1] * c[v, 1]) + (2.0 if fixed[j] else 0.0)


@njit
def _choose_signs(adj_ptr, adj, alpha, fixed, c):
    """Flip rows of c (N, 2) = (cos 2θ, sin 2θ) so that neighbours agree: nodes with
    ``fixed`` keep their sign; the others are reached from an assigned neighbour, best agreeing
    edge first, and take the sign closest to it (engine.node_heap: a max-heap on
    :func:`_sign_key`). A component without anisotropic nodes starts from its most anisotropic
    node (``alpha``)."""
    n = len(alpha)
    done = np.zeros(n, np.bool_)
    hq = np.empty(len(adj) + n + 1)
    hn = np.empty(len(adj) + n + 1, np.int64)
    hp = np.empty(len(adj) + n + 1, np.int64)
    order_start = np.argsort(-alpha)
    for s in range(n):
        root = order_start[s]
        if done[root]:
            continue
        done[root] = True
        size = 0
        for k in range(adj_ptr[root], adj_ptr[root + 1]):
            j = adj[k]
            if not done[j]:
                size = heap_push(hq, hn, hp, size, _sign_key(c, fixed, j, root), j, root, TIES_ANY)
        while size > 0:
            v, par_node, size = heap_pop(hq, hn, hp, size, TIES_ANY)
            if done[v]:
                continue
            done[v] = True
            if not fixed[v] and c[v, 0] * c[par_node, 0] + c[v, 1] * c[par_node, 1] < 0.0:
                c[v, 0] = -c[v, 0]
                c[v, 1] = -c[v, 1]
            for k in range(adj_ptr[v], adj_ptr[v + 1]):
                j = adj[k]
                if not done[j] and size < len(hq):
                    size = heap_push(hq, hn, hp, size, _sign_key(c, fixed, j, v), j, v, TIES_ANY)


# ----------------------------------------------------------------------------------------------
# the cross field
# ----------------------------------------------------------------------------------------------
def _adjacency(indptr, indices):
    """(ptr, adj) CSR of the mesh's vertex neighbours: the Laplacian's pattern without its
    diagonal (every mesh edge is an off-diagonal entry, whatever its cotangent weight)."""
    n = len(indptr) - 1
    row = np.repeat(np.arange(n), np.diff(indptr))
    off = indices != row
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(row[off], minlength=n), out=ptr[1:])
    return ptr, np.ascontiguousarray(indices[off], np.int64)


class CrossField:
    """A cross field on a triangle support.

    Attributes
    ----------
    vertices (N, 2), triangles (T, 3)   the support (Euclidean)
    u (N, 2)       (Re, Im) of the solved u = e^{4iθ} (|u| ≤ about 1; small near singularities)
    theta (N,)     cross angle θ = arg(u)/4, radians, in (−π/4, π/4]
    line (N, 2)    line field c = ±(cos 2θ, sin 2θ), signs chosen (see the module docstring)
    alpha (N,)     metric anisotropy at the nodes
    grid           None, or (x0, y0, dx, dy, nx, ny) when the support is a node grid
    iterations, residual, seconds   of the solve
    """

    def __init__(
        self,
        vertices,
        triangles,
        tensors,
        grid=None,
        alpha1=FILL_ALPHA1,
        kappa=KAPPA,
        tol=1e-6,
        max_iter=5000,
        relax=RELAX_STEPS,
        relax_weight=RELAX_WEIGHT,
    ):
        t0 = time.perf_counter()
        self.vertices = np.ascontiguousarray(vertices, np.float64)
        self.triangles = np.ascontiguousarray(triangles, np.int64)
        self.grid = grid
        n = len(self.vertices)
        tens = np.asarray(tensors, np.float64)
        alpha = np.nan_to_num(tensor_anisotropy(tens), nan=0.0)
        self.alpha = alpha
        phi = major_angle(tens)
        s = np.clip(alpha / alpha1, 0.0, 1.0)
        s = s * s * (3.0 - 2.0 * s)
        indptr, indices, data = cotan_laplacian(self.vertices, self.triangles)
        diag = np.zeros(n)
        _csr_diag(indptr, indices, data, diag)
        diag = np.maximum(diag, 1e-12)
        w = kappa * diag * s
        rhs = (w * np.cos(4 * phi))[:, None] * np.array([1.0, 0.0]) + (w * np.sin(4 * phi))[:, None] * np.array(
            [0.0, 1.0]
        )
        # boundary: tangent crosses averaged per node
        be = self.boundary_edges = boundary_edges(self.triangles)
        bu = np.zeros((n, 2))
        if len(be):
            d = self.vertices[be[:, 1]] - self.vertices[be[:, 0]]
            beta = angle_of(d[:, 0], d[:, 1])
            for col in (0, 1):
                np.add.at(bu, (be[:, col], 0), np.cos(4 * beta))
                np.add.at(bu, (be[:, col], 1), np.sin(4 * beta))
        on_b = np.hypot(bu[:, 0], bu[:, 1]) > 0
        bu[on_b] /= np.hypot(bu[on_b, 0], bu[on_b, 1])[:, None]
        wb = np.where(on_b, kappa * diag * (1.0 - s), 0.0)
        w = w + wb
        rhs = rhs + wb[:, None] * bu
        if not (w > 0).any():  # nothing constrains the field: θ = 0
            w[0] = kappa * diag[0]
            rhs[0] = (w[0], 0.0)
        x = np.where(w[:, None] > 0, rhs / np.maximum(w, 1e-300)[:, None], 0.0)
        x = np.ascontiguousarray(x)
        ptr, adj = _adjacency(indptr, indices)
        _start_from_nearest_constraint(ptr, adj, w > 0, x)
        self.iterations, self.residual = cg_solve(
            indptr, indices, data, np.ascontiguousarray(w), np.ascontiguousarray(rhs), x, tol, max_iter
        )
        # unit-magnitude relaxation (Ginzburg-Landau-like): the linear solve lets |u| sag to 0
        # over whole areas far from the constraints (an isotropic disc gets one order-4 zero,
        # u ≈ z⁴); pulling u towards u/|u| spreads it into simple, index ±1/4 zeros.
        wr = w + relax_weight * diag
        for _ in range(relax):
            nu = np.hypot(x[:, 0], x[:, 1])
            unit = np.where(nu[:, None] > 1e-12, x / np.maximum(nu, 1e-300)[:, None], 0.0)
            r2 = np.ascontiguousarray(rhs + (relax_weight * diag)[:, None] * unit)
            it, self.residual = cg_solve(indptr, indices, data, wr, r2, x, tol, max_iter)
            self.iterations += it
        self.u = x
        self.theta = 0.25 * angle_of(x[:, 0], x[:, 1])
        c = np.column_stack([np.cos(2 * self.theta), np.sin(2 * self.theta)])
        fixed = alpha >= 0.5 * alpha1
        agree = c[:, 0] * np.cos(2 * phi) + c[:, 1] * np.sin(2 * phi)
        c[fixed & (agree < 0)] *= -1.0
        _choose_signs(ptr, adj, alpha, fixed, c)
        self.line = c
        self.seconds = time.perf_counter() - t0

    def singularities(self):
        """(points (S, 2), valence (S,) int8: 3 for index +1/4, 5 for −1/4) at the zero of the
        linearly interpolated u in each triangle where arg u winds (triangle centroid if none)."""
        ang = angle_of(self.u[:, 0], self.u[:, 1])
        t = self.triangles
        wind = np.zeros(len(t))
        for k in range(3):
            d = ang[t[:, (k + 1) % 3]] - ang[t[:, k]]
            wind += (d + np.pi) % (2 * np.pi) - np.pi
        k = np.rint(wind / (2 * np.pi)).astype(int)
        sel = np.flatnonzero(k != 0)
        i0, i1, i2 = t[sel, 0], t[sel, 1], t[sel, 2]
        u0 = self.u[i0]
        a, b = self.u[i1] - u0, self.u[i2] - u0  # u(l1, l2) = u0 + l1 a + l2 b = 0
        det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
        safe = np.where(det != 0.0, det, 1.0)
        l1 = (-u0[:, 0] * b[:, 1] + b[:, 0] * u0[:, 1]) / safe
        l2 = (-a[:, 0] * u0[:, 1] + u0[:, 0] * a[:, 1]) / safe
        inside = (det != 0.0) & (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
        l1 = np.where(inside, l1, 1.0 / 3.0)[:, None]
        l2 = np.where(inside, l2, 1.0 / 3.0)[:, None]
        v = self.vertices
        pts = v[i0] + l1 * (v[i1] - v[i0]) + l2 * (v[i2] - v[i0])
        valence = np.where(k[sel] > 0, 3, 5).astype(np.int8)
        return pts, valence, sel

    def seam_edges(self):
        """Number of support edges across which the line field flips sign (c_i·c_j < 0): the
        flipped triangle sides, where an interior edge is the side of two triangles and a
        boundary edge of one."""
        c, t, b = self.line, self.triangles, self.boundary_edges

        def flips(i, j):
            return int(((c[i] * c[j]).sum(1) < 0).sum())

        sides = sum(flips(t[:, k], t[:, (k + 1) % 3]) for k in range(3))
        return (sides + flips(b[:, 0], b[:, 1])) // 2


def cross_field(field, alpha1=FILL_ALPHA1):
    """:class:`CrossField` of ``field`` on its support (see :func:`support_of`)."""
    v, t, m, grid = support_of(field)
    return CrossField(v, t, m, grid=grid, alpha1=alpha1)


def _upsample(line, grid, field):
    """Bilinear interpolation of a subsampled grid's line field to the field's own nodes."""
    x0, y0, dx, dy, nx, ny = grid
    fny, fnx = field.shape
    (fx0, fy0), (fdx, fdy) = field.origin, field.spacing
    gx, gy = np.meshgrid(fx0 + fdx * np.arange(fnx), fy0 + fdy * np.arange(fny))
    u = np.clip((gx.ravel() - x0) / dx, 0, nx - 1)
    v = np.clip((gy.ravel() - y0) / dy, 0, ny - 1)
    i = np.minimum(u.astype(int), nx - 2)
    j = np.minimum(v.astype(int), ny - 2)
    fu, fv = (u - i)[:, None], (v - j)[:, None]
    k = j * nx + i
    return (
        (1 - fu) * (1 - fv) * line[k]
        + fu * (1 - fv) * line[k + 1]
        + (1 - fu) * fv * line[k + nx]
        + fu * fv * line[k + nx + 1]
    )


def filled_field(field, cross=None, eps=FILL_EPS, alpha1=FILL_ALPHA1):
    """The field whose metric is M' (engine.crossfield_kernel) — same class, same domain, same
    sizes; its ``data`` carries the cross field's line field. ``field.metric`` of the result
    returns M'; the source field is ``result.source_field``."""
    from .fields import GridField, P1Field

    if cross is None:
        cross = cross_field(field, alpha1)
    ip = field.data.iparams.copy()
    fp = field.data.fparams.copy()
    fp[6], fp[7] = eps, alpha1
    if isinstance(field, P1Field):
        base = field.data.tens
        line = cross.line
    elif isinstance(field, GridField):
        base = field.data.tens
        line = cross.line
        if len(line) != len(base):
            line = _upsample(cross.line, cross.grid, field)
    else:
        x0, y0, dx, dy, nx, ny = cross.grid
        ip[2], ip[3] = nx, ny
        fp[2:6] = (x0, y0, dx, dy)
        base = np.zeros((len(cross.line), 3))
        line = cross.line
    tens = np.ascontiguousarray(np.column_stack([base, line]))
    new = object.__new__(type(field))
    new.__dict__.update(field.__dict__)
    new.data = field.data._replace(iparams=ip, fparams=fp, tens=tens)
    new.source_field = field
    new.cross = cross
    return new


# ----------------------------------------------------------------------------------------------
# tracing
# ----------------------------------------------------------------------------------------------
def _cross_at(cross, xy):
    """u = e^{4iθ} of the cross field, interpolated linearly on its support's triangles at ``xy``
    (n, 2): (n, 2) rows (Re u, Im u), NaN outside (:meth:`engine.fields.P1Field.interpolate` on
    the support)."""
    from .fields import P1Field

    support = P1Field(
        cross.vertices, cross.triangles, np.tile([1.0, 0.0, 1.0], (len(cross.vertices), 1)), name="cross field"
    )
    return np.column_stack([support.interpolate(cross.u[:, 0], xy), support.interpolate(cross.u[:, 1], xy)])


def singularity_seeds(filled, points, valence, samples=96):
    """Separatrix seeds (S, 5) rows (x, y, family, dx, dy) at the cross-field singularities.

    Around each singular point p, on a circle of radius ρ = h/2 (h = 1/√t, the metric's size),
    the directions ψ where the cross is radial (sin 4(θ − ψ) = 0, cos 4(θ − ψ) > 0; 3 at
    valence 3, 5 at valence 5) start one outward half-line each, of the family whose direction
    of M' that is. The cross is read from u = e^{4iθ} (:func:`_cross_at`), not from M''s
    direction: a seam that crosses the ring makes M' isotropic there and its direction sweep a
    quarter turn, which added a radial direction that is none (a fourth at a valence-3 point
    whose seam runs next to it); u has no seam."""
    rows = []
    points = np.asarray(points, np.float64).reshape(-1, 2)
    psi = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    cp, sp = np.cos(psi), np.sin(psi)
    m = filled.source_field.metric(points) if len(points) else np.zeros((0, 3))
    good = np.isfinite(m).all(axis=1)
    points, m = points[good], m[good]
    if not len(points):
        return np.zeros((0, 5))
    rho = 0.5 / np.sqrt(0.5 * (m[:, 0] + m[:, 2]))
    rings = np.stack([points[:, :1] + rho[:, None] * cp, points[:, 1:] + rho[:, None] * sp], axis=-1).reshape(-1, 2)
    mm = filled.metric(rings).reshape(len(points), samples, 3)
    uu = _cross_at(filled.cross, rings).reshape(len(points), samples, 2)
    nxt = np.roll(np.arange(samples), -1)
    for (x, y), r, ring_m, ring_u in zip(points, rho, mm, uu):
        ok = np.isfinite(ring_m).all(axis=1) & np.isfinite(ring_u).all(axis=1)
        th = major_angle(ring_m)
        four = angle_of(ring_u[:, 0], ring_u[:, 1]) - 4 * psi  # 4(θ − ψ)
        f, g = np.sin(four), np.cos(four)
        cross = ok & ok[nxt] & (np.sign(f) != np.sign(f[nxt])) & (g > 0) & (g[nxt] > 0)
        for k in np.flatnonzero(cross):
            w = f[k] / (f[k] - f[nxt[k]])
            ang = psi[k] + w * (2 * np.pi / samples)
            d = np.array([math.cos(ang), math.sin(ang)])
            fam = 0 if abs(math.cos(th[k] - ang)) >= abs(math.sin(th[k] - ang)) else 1
            rows.append((x + r * d[0], y + r * d[1], fam, d[0], d[1]))
    return np.array(rows, np.float64).reshape(-1, 5)


def fill_for_trace(field, p, topo_extras=None, get_cross=None):
    """(traced field, extras, messages, seed lines) for ``trace(..., isotropic="fill")``.

    Fills only when the metric has isotropic *regions* (engine.topology's area share ≥
    FILL_MIN_SHARE, the one in ``topo_extras`` when given; eq13's degenerate curves give
    slivers of 0.13 %): otherwise the field comes back unchanged (no cost, the
    same output as "blank"). extras: ``cross_singularities`` (S, 2) and
    ``cross_singularity_valence`` int8 (S,) (3: index +1/4, 5: index −1/4), the singularities
    in the fill zone (a corner with anisotropy < α₁), and ``cross_singularity_partner`` int64 (S,):
    the valence-5 (valence-3) singularity a valence-3 (valence-5) one cancels with, −1 if none.

    Seeding follows the degenerate points' rule (:func:`engine.topology.cancel_pairs`): a +1/4 and
    a −1/4 singularity closer than ``cancel_distance`` metric units make a pair of index 0, which
    one metric unit away (where the lines are) is a regular cross field, so neither seeds
    separatrices. In a noisy metric (a photo's Hessian: ~1,700 singularities, most in such pairs)
    this is the difference between a few hundred separatrices and thousands of short ones.

    ``get_cross``: a callable that returns :func:`cross_field` of ``field`` (computed beside the
    topology, engine.placement), called only when the field is filled."""
    tau = float(p.get("min_anisotropy", 1e-3))
    share = None
    if topo_extras and "isotropic_area_share" in topo_extras:
        share = float(np.asarray(topo_extras["isotropic_area_share"]))
    if share is None:
        from .topology import isotropic_regions

        share = float(isotropic_regions(field, tau)[2]) if tau > 0 else 0.0
    if not share >= FILL_MIN_SHARE:
        return field, {}, [], None
    cross = get_cross() if get_cross is not None else cross_field(field)
    filled = filled_field(field, cross)
    pts, val, tri = cross.singularities()
    keep = cross.alpha[cross.triangles[tri]].min(axis=1) < FILL_ALPHA1 if len(tri) else np.zeros(0, bool)
    pts, val = pts[keep], val[keep]
    from .topology import cancel_pairs

    partner = cancel_pairs(field, pts, (val == 5).astype(np.int64), float(p.get("cancel_distance", 1.0)))
    free = partner < 0
    seeds = singularity_seeds(filled, pts[free], val[free]) if p.get("separatrices", True) else None
    n3, n5 = int((val == 3).sum()), int((val == 5).sum())
    msg = (
        f"isotropic regions (anisotropy < {tau:g}) cover {100 * share:.1f}% of the domain: filled with "
        f"lines along a cross field ({len(cross.u)} nodes, {cross.iterations} CG iterations, "
        f"{n3} valence-3 and {n5} valence-5 singularities, {cross.seam_edges()} seam edges)"
    )
    if not free.all():
        msg += (
            f"; {int((~free).sum())} singularities cancel in pairs closer than "
            f"{float(p.get('cancel_distance', 1.0)):g} metric units and seed no separatrix"
        )
    extras = {
        "cross_singularities": np.ascontiguousarray(pts, np.float64),
        "cross_singularity_valence": val.astype(np.int8),
        "cross_singularity_partner": partner,
    }
    return filled, extras, [msg], seeds
