"""Step 3 of the tensor surfaces: the phase fit on a grid pyramid (numba).

Part of :mod:`engine.surfaces` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, njit_inner


# ----------------------------------------------------------------------------------------------
# 3. phase fit on a grid pyramid (numba)
# ----------------------------------------------------------------------------------------------
@njit
def _gs_sweeps(z, rx, ry, rz, deg, sweeps):
    """Gauss–Seidel on Σ |z_j − ρ_ij z_i|²: z_i ← mean over usable edges of the transported z_j.

    rx[k, j, i] = ρ from node (k, j, i) to (k, j, i+1) (0 if unusable); likewise ry, rz.
    Renormalises to RMS |z| = 1 after each sweep.
    """
    nz, ny, nx = z.shape
    for _ in range(sweeps):
        tot = 0.0
        cnt = 0
        for k in range(nz):
            for j in range(ny):
                for i in range(nx):
                    dg = deg[k, j, i]
                    if dg == 0:
                        continue
                    acc = 0j
                    if i + 1 < nx:
                        acc += np.conj(rx[k, j, i]) * z[k, j, i + 1]
                    if i > 0:
                        acc += rx[k, j, i - 1] * z[k, j, i - 1]
                    if j + 1 < ny:
                        acc += np.conj(ry[k, j, i]) * z[k, j + 1, i]
                    if j > 0:
                        acc += ry[k, j - 1, i] * z[k, j - 1, i]
                    if k + 1 < nz:
                        acc += np.conj(rz[k, j, i]) * z[k + 1, j, i]
                    if k > 0:
                        acc += rz[k - 1, j, i] * z[k - 1, j, i]
                    v = acc / dg
                    z[k, j, i] = v
                    tot += v.real * v.real + v.imag * v.imag
                    cnt += 1
        if cnt == 0 or tot == 0.0:
            return
        scale = 1.0 / np.sqrt(tot / cnt)
        for k in range(nz):
            for j in range(ny):
                for i in range(nx):
                    z[k, j, i] *= scale


@njit
def _prolong(zc, rx, ry, rz, shape):
    """Fine z from coarse zc (nodes at even indices), filling odd nodes axis by axis by
    transporting their two neighbours along the fine connection."""
    nz, ny, nx = shape
    z = np.zeros((nz, ny, nx), np.complex128)
    for k in range(0, nz, 2):
        for j in range(0, ny, 2):
            for i in range(0, nx, 2):
                z[k, j, i] = zc[k // 2, j // 2, i // 2]
    for k in range(0, nz, 2):
        for j in range(0, ny, 2):
            for i in range(1, nx, 2):
                acc = rx[k, j, i - 1] * z[k, j, i - 1]
                c = 1 if rx[k, j, i - 1] != 0 else 0
                if i + 1 < nx and rx[k, j, i] != 0:
                    acc += np.conj(rx[k, j, i]) * z[k, j, i + 1]
                    c += 1
                z[k, j, i] = acc / c if c else 0j
    for k in range(0, nz, 2):
        for j in range(1, ny, 2):
            for i in range(nx):
                acc = ry[k, j - 1, i] * z[k, j - 1, i]
                c = 1 if ry[k, j - 1, i] != 0 else 0
                if j + 1 < ny and ry[k, j, i] != 0:
                    acc += np.conj(ry[k, j, i]) * z[k, j + 1, i]
                    c += 1
                z[k, j, i] = acc / c if c else 0j
    for k in range(1, nz, 2):
        for j in range(ny):
            for i in range(nx):
                acc = rz[k - 1, j, i] * z[k - 1, j, i]
                c = 1 if rz[k - 1, j, i] != 0 else 0
                if k + 1 < nz and rz[k, j, i] != 0:
                    acc += np.conj(rz[k, j, i]) * z[k + 1, j, i]
                    c += 1
                z[k, j, i] = acc / c if c else 0j
    return z


def _dot(a, b):
    """Dot products along the last axis (3), element-wise so results are reproducible bit for bit."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def edge_advances(g, valid_u, u, spacing, min_alignment, max_edge_advance):
    """Metric advance w (cycles) of the three edge directions, NaN where unusable.

    g, u: (nz, ny, nx, 3) wanted gradient e_k/h_k (1/length) and oriented e_k; valid_u (nz, ny, nx).
    Returns ([wx, wy, wz], unresolved_count, total_count).
    """
    ws = []
    unresolved = 0
    total = 0
    for axis in range(3):
        ax = 2 - axis  # array axis of x is 2
        sl0 = [slice(None)] * 3
        sl1 = [slice(None)] * 3
        sl0[ax] = slice(0, -1)
        sl1[ax] = slice(1, None)
        a, b = tuple(sl0), tuple(sl1)
        w = 0.5 * spacing[axis] * (g[a][..., axis] + g[b][..., axis])
        both = valid_u[a] & valid_u[b]
        align = _dot(np.nan_to_num(u[a]), np.nan_to_num(u[b]))
        ok = both & (align >= min_alignment) & (np.abs(np.nan_to_num(w, nan=np.inf)) <= max_edge_advance)
        unresolved += int(np.count_nonzero(both & ~ok))
        total += int(np.count_nonzero(both))
        ws.append(np.where(ok, w, np.nan))
    return ws, unresolved, total


@njit
def _unit_phasors(w, out):
    """out = e^{2πi w} element-wise, 0 where w is NaN (unusable edge)."""
    for i in range(w.size):
        v = w[i]
        if np.isfinite(v):
            a = 2.0 * np.pi * v
            out[i] = complex(np.cos(a), np.sin(a))
        else:
            out[i] = 0j


@njit
def _phase_amplitude(z, theta, amp):
    """theta = arg(z)/2π in [0, 1), amp = |z| (scalar libm calls: reproducible bit for bit)."""
    for i in range(z.size):
        t = np.arctan2(z[i].imag, z[i].real) / (2.0 * np.pi)
        t -= np.floor(t)
        theta[i] = 0.0 if t >= 1.0 else t
        amp[i] = np.sqrt(z[i].real * z[i].real + z[i].imag * z[i].imag)


def _connections(ws):
    out = []
    for w in ws:
        r = np.empty(w.shape, np.complex128)
        _unit_phasors(np.ascontiguousarray(w).reshape(-1), r.reshape(-1))
        out.append(r)
    return out


def phase_and_amplitude(z):
    """(theta, amp) arrays shaped like z: theta = arg z / 2π in [0, 1) (metric units), amp = |z|."""
    zc = np.ascontiguousarray(z)
    theta = np.empty(zc.shape)
    amp = np.empty(zc.shape)
    _phase_amplitude(zc.reshape(-1), theta.reshape(-1), amp.reshape(-1))
    return theta, amp


def _degrees(rs, shape):
    deg = np.zeros(shape, np.int64)
    rx, ry, rz = rs
    deg[:, :, :-1] += rx != 0
    deg[:, :, 1:] += rx != 0
    deg[:, :-1, :] += ry != 0
    deg[:, 1:, :] += ry != 0
    deg[:-1, :, :] += rz != 0
    deg[1:, :, :] += rz != 0
    return deg


def _coarsen(ws, shape):
    """Edges of the grid made of the even-index nodes: sums of two fine advances (NaN if either is)."""
    nz, ny, nx = shape
    cz, cy, cx = (nz + 1) // 2, (ny + 1) // 2, (nx + 1) // 2
    wx, wy, wz = ws
    e = 2 * (cx - 1)
    wxc = wx[::2, ::2, 0:e:2] + wx[::2, ::2, 1:e:2]
    e = 2 * (cy - 1)
    wyc = wy[::2, 0:e:2, ::2] + wy[::2, 1:e:2, ::2]
    e = 2 * (cz - 1)
    wzc = wz[0:e:2, ::2, ::2] + wz[1:e:2, ::2, ::2]
    return [wxc, wyc, wzc], (cz, cy, cx)


def fit_phase(ws, shape, seed=0, coarse_sweeps=300, sweeps=40, coarsest=6):
    """Complex field z (nz, ny, nx) whose phase/2π advances by w along every usable edge (LS)."""
    levels = [(ws, shape)]
    while min(levels[-1][1]) > coarsest:
        levels.append(_coarsen(*levels[-1]))
    rng = np.random.default_rng(seed)
    z = None
    for depth in range(len(levels) - 1, -1, -1):
        lw, lshape = levels[depth]
        rs = _connections(lw)
        deg = _degrees(rs, lshape)
        if z is None:
            z = _connections([rng.random(lshape)])[0]
            z[deg == 0] = 0
            n_sweeps = coarse_sweeps
        else:
            z = _prolong(z, rs[0], rs[1], rs[2], lshape)
            n_sweeps = sweeps
        _gs_sweeps(z, rs[0], rs[1], rs[2], deg, n_sweeps)
    _normalise_components(z, rs)
    return z


@njit_inner
def _find_root(parent, v):
    """Root of v's set, halving the path on the way (parent[v] ← grandparent)."""
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@njit
def _union_find_labels(n_vertices, src, dst, label):
    """Union-find over the edges (src[e], dst[e]); label[v] ← component number; returns the count.

    The smaller root always becomes the parent, so a root is its component's lowest vertex, and
    components are numbered in order of their lowest vertex.
    """
    parent = np.arange(n_vertices)
    for e in range(src.shape[0]):
        a = _find_root(parent, src[e])
        b = _find_root(parent, dst[e])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    count = 0
    for v in range(n_vertices):
        root = _find_root(parent, v)
        if root == v:
            label[v] = count
            count += 1
        else:
            label[v] = label[root]
    return count


def connected_components(n_vertices, src, dst):
    """Components of the undirected graph with edges (src[e], dst[e]) on vertices 0..n-1.

    Returns (count, label (n,) int32), components numbered in order of their lowest vertex
    index (deterministic: the labels depend only on the graph, not on the edge order).
    """
    label = np.empty(int(n_vertices), np.int32)
    src = np.ascontiguousarray(src, np.int64)
    dst = np.ascontiguousarray(dst, np.int64)
    count = _union_find_labels(int(n_vertices), src, dst, label)
    return int(count), label


def _normalise_components(z, rs):
    """Scale z to RMS |z| = 1 on each connected piece of the usable-edge graph.

    The pieces are independent problems; relaxation lets the amplitude of a piece with more
    holonomy decay faster than the others', which must not push it under the amplitude threshold.
    """
    nz, ny, nx = z.shape
    ids = np.arange(z.size).reshape(z.shape)
    src, dst = [], []
    for axis, r in enumerate(rs):
        ax = 2 - axis
        a = [slice(None)] * 3
        b = [slice(None)] * 3
        a[ax], b[ax] = slice(0, -1), slice(1, None)
        ok = r != 0
        src.append(ids[tuple(a)][ok])
        dst.append(ids[tuple(b)][ok])
    src, dst = np.concatenate(src), np.concatenate(dst)
    _, label = connected_components(z.size, src, dst)
    flat = z.reshape(-1)
    power = np.bincount(label, weights=flat.real**2 + flat.imag**2)
    size = np.bincount(label)
    scale = np.where(power > 0, 1.0 / np.sqrt(np.where(power > 0, power, 1.0) / size), 0.0)
    flat *= scale[label]
