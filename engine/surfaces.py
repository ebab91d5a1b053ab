"""Tensor surfaces of a 3-D metric (paper §5, Fig. 13; notes/algorithms.md §8; issue 6).

A 3×3 SPD metric has three eigenvector fields. The tensor surfaces of family k are perpendicular
to e_k (tangent to the other two) and one metric unit apart along e_k. The method is general —
nothing here knows about spheres, cones or planes:

1. **Sample** the field at the nodes of a regular analysis grid (``resolution`` nodes along the
   longest side of the box) and eigen-decompose (``numpy.linalg.eigh``).
2. **Families and orientation by continuity.** A priority flood over the grid (most reliable
   edges first: Prim's order on the worst eigenvector alignment, and on the coherence of both
   nodes so that degenerate lines are crossed last) gives each node a permutation
   of its eigenvectors and signs that agree with the neighbour it was reached from. So a family
   keeps its identity where two target sizes cross, and every e_k gets a consistent sign away
   from degeneracies. Families are then numbered by their median size over the domain:
   family 0 has the smallest (as the 2-D major family), family 2 the largest.
3. **Phase fit.** The wanted potential ψ_k has ∇ψ_k = e_k / h_k (unit metric rate along e_k).
   Each grid edge ij gets the metric advance w_ij = ½(g_i + g_j)·(x_j − x_i), g = e_k/h_k,
   in metric units. Instead of a real potential (which cannot follow fields whose lines close,
   such as the azimuthal family, or with holonomy), we fit a circle-valued one: a complex field
   z = a·e^{2πiψ} minimising Σ_edges |z_j − e^{2πi w_ij} z_i|² (the lowest mode of a connection
   Laplacian, as in Knöppel et al.'s stripe patterns), by Gauss–Seidel relaxation from coarse to
   fine grids (coarse connections are compositions of fine ones, prolongation transports phases
   along the connection). Integer level sets of ψ are then the places where arg z = 0; the fit
   places vortices (|z| → 0) where no single-valued phase exists.
4. **Extraction.** Cell by cell ψ is unwrapped from its corners along the connection; cells
   whose 12 edges do not agree (a vortex passes through) or touch unusable edges are skipped.
   Integer levels are extracted by marching tetrahedra (6 tetrahedra per cube around the main
   diagonal, consistent across cells), vertices are welded per (grid edge, level), triangles
   are oriented with their normal along +e_k, and connected components are the surfaces.

How far from integrable (per family, in :attr:`FamilySurfaces.stats`):

- ``twist_*``: |n·(∇×n)|·h_k with n = e_k — the Frobenius obstruction: zero iff the planes
  orthogonal to e_k are tangent to surfaces. Dimensionless (per metric unit).
- ``curl_*``: |∇×(e_k/h_k)|·h_k² from the holonomy around grid faces — zero iff unit metric
  spacing is possible as well (the potential exists).
- ``fit_residual``: RMS over edges of the mismatch between the phase advance and w_ij, in metric
  units (cycles) per edge, and ``fit_relative`` the same divided by the RMS |w|.
- ``singular_cells`` (vortices / degenerate cells skipped), ``unresolved_edges`` (edges longer
  than ``max_edge_advance`` metric units or across an orientation break: raise ``resolution``).
"""

import json
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

import numpy as np

from ._jit import njit, njit_inner
from .errors import Cancelled, ParameterError
from .fields3d import eigen3, grid_nodes
from .pseudomesh import write_atomic

DEFAULTS = dict(
    resolution=64,
    families=(0, 1, 2),
    seed=0,
    min_alignment=0.7,
    max_edge_advance=0.45,
    min_faces=8,
    min_extent=4.0,
    coarse_sweeps=300,
    sweeps=20,
)

_PERMS = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], np.int64)


# ----------------------------------------------------------------------------------------------
# 2. families and orientation by continuity (numba)
# ----------------------------------------------------------------------------------------------
@njit_inner
def _best_perm(frame, vec, j, perms):
    """Permutation p (index into perms) best matching oriented frame rows to vec[j] columns, and
    its quality min_k |frame_k · vec[j][:, p[k]]|."""
    best = 0
    best_sum = -1.0
    best_q = 0.0
    for p in range(perms.shape[0]):
        s = 0.0
        q = 2.0
        for k in range(3):
            c = perms[p, k]
            d = abs(frame[k, 0] * vec[j, 0, c] + frame[k, 1] * vec[j, 1, c] + frame[k, 2] * vec[j, 2, c])
            s += d
            if d < q:
                q = d
        if s > best_sum:
            best_sum = s
            best = p
            best_q = q
    return best, best_q


@njit_inner
def _heap_push(hq, hn, hp, size, q, node, parent):
    i = size
    hq[i] = q
    hn[i] = node
    hp[i] = parent
    while i > 0:
        up = (i - 1) // 2
        if hq[up] >= hq[i]:
            break
        hq[up], hq[i] = hq[i], hq[up]
        hn[up], hn[i] = hn[i], hn[up]
        hp[up], hp[i] = hp[i], hp[up]
        i = up
    return size + 1


@njit_inner
def _heap_pop(hq, hn, hp, size):
    node, parent = hn[0], hp[0]
    size -= 1
    hq[0], hn[0], hp[0] = hq[size], hn[size], hp[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        c = left
        if left + 1 < size and hq[left + 1] > hq[left]:
            c = left + 1
        if hq[i] >= hq[c]:
            break
        hq[c], hq[i] = hq[i], hq[c]
        hn[c], hn[i] = hn[i], hn[c]
        hp[c], hp[i] = hp[i], hp[c]
        i = c
    return node, parent, size


@njit
def _coherence(vec, valid, nx, ny, nz, perms):
    """Per node, the worst eigenvector alignment (best permutation, |cos|) with its neighbours:
    low on and next to degenerate points and lines, where line fields turn over within a cell."""
    n = nx * ny * nz
    coh = np.zeros(n)
    frame = np.empty((3, 3))
    steps = np.array([1, -1, nx, -nx, nx * ny, -nx * ny], np.int64)
    for cur in range(n):
        if not valid[cur]:
            continue
        for k in range(3):
            for d in range(3):
                frame[k, d] = vec[cur, d, k]
        i = cur % nx
        j = (cur // nx) % ny
        kk = cur // (nx * ny)
        m = 1.0
        for s in range(6):
            if (
                (s == 0 and i == nx - 1)
                or (s == 1 and i == 0)
                or (s == 2 and j == ny - 1)
                or (s == 3 and j == 0)
                or (s == 4 and kk == nz - 1)
                or (s == 5 and kk == 0)
            ):
                continue
            nb = cur + steps[s]
            if not valid[nb]:
                continue
            p, q = _best_perm(frame, vec, nb, perms)
            if q < m:
                m = q
        coh[cur] = m
    return coh


@njit
def _match_families(vec, valid, nx, ny, nz, seeds, perms, coh):
    """Priority flood: oriented family frames (N, 3, 3) [node, family, xyz] and the eigen column
    (N, 3) each family takes at each node (-1 where invalid).

    An edge's priority is the worst of its alignment and its two nodes' coherence, so the flood
    goes around degenerate lines (across which line fields can flip by 180° between two nodes
    while looking perfectly aligned) rather than through them."""
    n = nx * ny * nz
    frames = np.zeros((n, 3, 3))
    column = np.full((n, 3), -1, np.int64)
    done = np.zeros(n, np.bool_)
    cap = 6 * n + 6
    hq = np.empty(cap)
    hn = np.empty(cap, np.int64)
    hp = np.empty(cap, np.int64)
    steps = np.array([1, -1, nx, -nx, nx * ny, -nx * ny], np.int64)
    for seed in seeds:
        if done[seed] or not valid[seed]:
            continue
        done[seed] = True
        for k in range(3):
            column[seed, k] = k
            for d in range(3):
                frames[seed, k, d] = vec[seed, d, k]
        size = 0
        cur = seed
        while True:
            i = cur % nx
            j = (cur // nx) % ny
            kk = cur // (nx * ny)
            for s in range(6):
                if (
                    (s == 0 and i == nx - 1)
                    or (s == 1 and i == 0)
                    or (s == 2 and j == ny - 1)
                    or (s == 3 and j == 0)
                    or (s == 4 and kk == nz - 1)
                    or (s == 5 and kk == 0)
                ):
                    continue
                nb = cur + steps[s]
                if done[nb] or not valid[nb]:
                    continue
                p, q = _best_perm(frames[cur], vec, nb, perms)
                q = min(q, coh[cur], coh[nb])
                size = _heap_push(hq, hn, hp, size, q, nb, cur)
            # next node: the most reliable pending edge
            cur = -1
            while size > 0:
                node, parent, size = _heap_pop(hq, hn, hp, size)
                if not done[node]:
                    p, q = _best_perm(frames[parent], vec, node, perms)
                    for k in range(3):
                        c = perms[p, k]
                        dot = 0.0
                        for d in range(3):
                            dot += frames[parent, k, d] * vec[node, d, c]
                        sg = 1.0 if dot >= 0.0 else -1.0
                        column[node, k] = c
                        for d in range(3):
                            frames[node, k, d] = sg * vec[node, d, c]
                    done[node] = True
                    cur = node
                    break
            if cur < 0:
                break
    return frames, column


def match_families(lam, vec, valid, shape):
    """Oriented unit vectors u (3, N, 3) and sizes h (3, N) per family; NaN where invalid.

    shape = (nz, ny, nx) of the grid the N nodes are laid out on (x fastest).
    """
    nz, ny, nx = shape
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.stack(
            [(lam[:, 0] - lam[:, 1]) / (lam[:, 0] + lam[:, 1]), (lam[:, 1] - lam[:, 2]) / (lam[:, 1] + lam[:, 2])],
            axis=1,
        ).min(axis=1)
    rel = np.where(valid, np.nan_to_num(rel, nan=-1.0), -2.0)
    vec_c = np.ascontiguousarray(np.nan_to_num(vec))
    coh = _coherence(vec_c, valid, nx, ny, nz, _PERMS)
    seeds = np.lexsort((-rel, -np.round(coh, 6))).astype(np.int64)  # most coherent, then best separated
    frames, column = _match_families(vec_c, valid, nx, ny, nz, seeds, _PERMS, coh)
    u = np.transpose(frames, (1, 0, 2)).copy()
    h = np.full((3, len(lam)), np.nan)
    for k in range(3):
        ok = column[:, k] >= 0
        h[k, ok] = lam[ok, column[ok, k]] ** -0.5
        u[k, ~ok] = np.nan
    # label the families by their median size over the domain (family 0 = smallest)
    if np.isfinite(h).any():
        order = np.argsort([np.nanmedian(h[k]) if np.isfinite(h[k]).any() else np.inf for k in range(3)], kind="stable")
        u, h = u[order], h[order]
    return u, h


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


# ----------------------------------------------------------------------------------------------
# 4. extraction: marching tetrahedra on the cell-unwrapped phase
# ----------------------------------------------------------------------------------------------
# cube corner c = di + 2 dj + 4 dk; unwrapping tree (child, parent, axis) from corner 0
_TREE = ((1, 0, 0), (2, 0, 1), (3, 1, 1), (4, 0, 2), (5, 1, 2), (6, 2, 2), (7, 3, 2))
_CUBE_EDGES = tuple((c, c | (1 << a), a) for c in range(8) for a in range(3) if not c & (1 << a))
_TETS = np.array([[0, 1, 3, 7], [0, 1, 5, 7], [0, 2, 3, 7], [0, 2, 6, 7], [0, 4, 5, 7], [0, 4, 6, 7]], np.int64)


def _tet_cases():
    """For each of 16 sign patterns of a tetrahedron's 4 values (bit v set: value v above the
    level), up to 2 triangles as 3 tet edges each (pairs of local vertices); -1 padded."""
    table = np.full((16, 2, 3, 2), -1, np.int64)
    for case in range(16):
        pos = [v for v in range(4) if case >> v & 1]
        neg = [v for v in range(4) if not case >> v & 1]
        if len(pos) in (1, 3):
            lone, others = (pos[0], neg) if len(pos) == 1 else (neg[0], pos)
            table[case, 0] = [(lone, o) for o in others]
        elif len(pos) == 2:
            p, q = pos
            r, s = neg
            quad = [(p, r), (p, s), (q, s), (q, r)]
            table[case, 0] = [quad[0], quad[1], quad[2]]
            table[case, 1] = [quad[0], quad[2], quad[3]]
    return table


_TET_CASES = _tet_cases()


_TREE_A = np.array(_TREE, np.int64)
_CUBE_EDGES_A = np.array(_CUBE_EDGES, np.int64)


def _node_advances(ws, shape):
    """(nz, ny, nx, 3) array: the advance of the edge leaving each node along +x, +y, +z (NaN if
    unusable or past the boundary) — one array, so kernels index it cheaply."""
    nz, ny, nx = shape
    W = np.full((nz, ny, nx, 3), np.nan)
    W[:, :, :-1, 0] = ws[0]
    W[:, :-1, :, 1] = ws[1]
    W[:-1, :, :, 2] = ws[2]
    return W


@njit_inner
def _cell_alpha(theta, amp, W, i, j, k, tree, cube_edges, max_residual, min_amplitude, g, alpha):
    """Unwrap the phase of cell (i, j, k) from corner 0 along the connection into alpha (8,)
    (metric units) and its corner node ids into g (8,). False if the cell is singular: a corner
    amplitude under min_amplitude, an unusable edge or an edge whose unwrapped advance differs
    from the connection by more than max_residual (a vortex passes through the cell).
    Returns 0 for a regular cell, 1 for a singular one, 2 if a corner has no phase at all
    (outside the domain or isolated)."""
    nz, ny, nx = theta.shape
    low = False
    for c in range(8):
        ii = i + (c & 1)
        jj = j + ((c >> 1) & 1)
        kk = k + ((c >> 2) & 1)
        g[c] = (kk * ny + jj) * nx + ii
        if amp[kk, jj, ii] == 0.0:
            return 2
        if amp[kk, jj, ii] < min_amplitude:
            low = True
    if low:
        return 1
    alpha[0] = theta[k, j, i]
    for e in range(tree.shape[0]):
        child, parent, axis = tree[e, 0], tree[e, 1], tree[e, 2]
        w = W[k + ((parent >> 2) & 1), j + ((parent >> 1) & 1), i + (parent & 1), axis]
        if not np.isfinite(w):
            return 1
        guess = alpha[parent] + w
        ii = i + (child & 1)
        jj = j + ((child >> 1) & 1)
        kk = k + ((child >> 2) & 1)
        d = theta[kk, jj, ii] - guess
        alpha[child] = guess + (d - np.floor(d + 0.5))
    for e in range(cube_edges.shape[0]):
        a, b, axis = cube_edges[e, 0], cube_edges[e, 1], cube_edges[e, 2]
        w = W[k + ((a >> 2) & 1), j + ((a >> 1) & 1), i + (a & 1), axis]
        if not np.isfinite(w) or abs(alpha[b] - alpha[a] - w) > max_residual:
            return 1
    return 0


@njit
def _march(
    theta,
    amp,
    W,
    nodes,
    tets,
    cases,
    tree,
    cube_edges,
    max_residual,
    min_amplitude,
    keys,
    ga_out,
    gb_out,
    t_out,
    up_out,
):
    """Marching tetrahedra over all cells and integer levels of the unwrapped phase.

    Returns (triangles, singular cells). For the first ``len(up_out)`` triangles it writes, per
    triangle corner, the weld key (grid edge, level), the edge's end nodes and the crossing
    parameter, and per triangle the direction of increasing phase (the caller reruns with
    larger arrays if there were more triangles).
    """
    capacity = up_out.shape[0]
    nz, ny, nx = theta.shape
    n_nodes = nx * ny * nz
    g = np.empty(8, np.int64)
    alpha = np.empty(8)
    ntri = 0
    singular = 0
    for k in range(nz - 1):
        for j in range(ny - 1):
            for i in range(nx - 1):
                status = _cell_alpha(theta, amp, W, i, j, k, tree, cube_edges, max_residual, min_amplitude, g, alpha)
                if status != 0:
                    singular += status == 1
                    continue
                lo = alpha.min()
                hi = alpha.max()
                for n in range(int(np.ceil(lo)), int(np.floor(hi)) + 1):
                    for tt in range(tets.shape[0]):
                        case = 0
                        for v in range(4):
                            if alpha[tets[tt, v]] - n > 0:
                                case |= 1 << v
                        for slot in range(2):
                            if cases[case, slot, 0, 0] < 0:
                                continue
                            if ntri < capacity:
                                ux = 0.0
                                uy = 0.0
                                uz = 0.0
                                for e in range(3):
                                    la = tets[tt, cases[case, slot, e, 0]]
                                    lb = tets[tt, cases[case, slot, e, 1]]
                                    g0, g1, a0, a1 = g[la], g[lb], alpha[la], alpha[lb]
                                    if g0 > g1:
                                        g0, g1, a0, a1 = g1, g0, a1, a0
                                    offset = n - int(np.floor(a0))
                                    q = 3 * ntri + e
                                    keys[q] = (g0 * n_nodes + g1) * 16 + (offset + 8)
                                    ga_out[q] = g0
                                    gb_out[q] = g1
                                    t_out[q] = (n - a0) / (a1 - a0)
                                    sg = 1.0 if a1 > a0 else -1.0
                                    ux += sg * (nodes[g1, 0] - nodes[g0, 0])
                                    uy += sg * (nodes[g1, 1] - nodes[g0, 1])
                                    uz += sg * (nodes[g1, 2] - nodes[g0, 2])
                                up_out[ntri, 0] = ux
                                up_out[ntri, 1] = uy
                                up_out[ntri, 2] = uz
                            ntri += 1
    return ntri, singular


def extract_levels(theta, amp, ws, nodes, max_residual=0.4, min_amplitude=0.05):
    """Marching tetrahedra of every integer level of the phase theta (nz, ny, nx) in [0, 1).

    ws: edge advances (metric units, NaN unusable); nodes (N, 3) grid positions.
    Returns (verts (V, 3), faces (F, 3), singular cells) with vertices welded per (grid edge,
    level) and faces oriented with normals towards increasing phase (+e_k).
    """
    W = _node_advances(ws, theta.shape)
    args = (
        np.ascontiguousarray(theta),
        np.ascontiguousarray(amp),
        W,
        np.ascontiguousarray(nodes),
        _TETS,
        _TET_CASES,
        _TREE_A,
        _CUBE_EDGES_A,
        float(max_residual),
        float(min_amplitude),
    )
    capacity = 3 * theta.size  # enough for most fields (a 64³ spherical family needs ~2 per node)
    while True:
        keys = np.empty(3 * capacity, np.int64)
        ga = np.empty(3 * capacity, np.int64)
        gb = np.empty(3 * capacity, np.int64)
        t = np.empty(3 * capacity)
        up = np.empty((capacity, 3))
        ntri, singular = _march(*args, keys, ga, gb, t, up)
        if ntri <= capacity:
            break
        capacity = ntri
    if ntri == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), singular
    keys, ga, gb, t, up = keys[: 3 * ntri], ga[: 3 * ntri], gb[: 3 * ntri], t[: 3 * ntri], up[:ntri]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    a, b, t = ga[first], gb[first], t[first]
    verts = nodes[a] + t[:, None] * (nodes[b] - nodes[a])
    faces = inverse.reshape(-1, 3).astype(np.int64)
    e1 = verts[faces[:, 1]] - verts[faces[:, 0]]
    e2 = verts[faces[:, 2]] - verts[faces[:, 0]]
    flip = _dot(np.cross(e1, e2), up) < 0
    faces[flip] = faces[flip][:, ::-1]
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    return verts, faces[keep], singular


def surface_components(n_verts, faces):
    """Connected components of a triangle mesh: surface id (F,) int32, ordered by decreasing face
    count (ties: first face), and the face count of each surface."""
    if len(faces) == 0:
        return np.zeros(0, np.int32), np.zeros(0, np.int64)
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    _, vlabel = connected_components(n_verts, i, j)
    flabel = vlabel[faces[:, 0]]
    counts = np.bincount(flabel)
    firsts = np.full(len(counts), len(faces))
    np.minimum.at(firsts, flabel, np.arange(len(faces)))
    present = np.flatnonzero(counts)
    order = present[np.lexsort((firsts[present], -counts[present]))]
    rank = np.empty(len(counts), np.int64)
    rank[order] = np.arange(len(order))
    return rank[flabel].astype(np.int32), counts[order]


@njit
def _extents_kernel(verts, faces, sid, lo, hi):
    for f in range(faces.shape[0]):
        s = sid[f]
        for c in range(3):
            v = faces[f, c]
            for d in range(3):
                x = verts[v, d]
                if x < lo[s, d]:
                    lo[s, d] = x
                if x > hi[s, d]:
                    hi[s, d] = x


def _component_extents(verts, faces, sid, n):
    """Largest bounding-box side (Euclidean) of each of the n surfaces."""
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    _extents_kernel(
        np.ascontiguousarray(verts), np.ascontiguousarray(faces), np.ascontiguousarray(sid, np.int64), lo, hi
    )
    return (hi - lo).max(axis=1)


def compact_mesh(verts, faces, keep_faces):
    """Keep the selected faces and the vertices they use (re-indexed)."""
    faces = faces[keep_faces]
    used = np.zeros(len(verts), np.bool_)
    used[faces.ravel()] = True
    new_index = np.cumsum(used) - 1
    return verts[used], new_index[faces].astype(np.int64)


# ----------------------------------------------------------------------------------------------
# integrability measures
# ----------------------------------------------------------------------------------------------
def _summary(values):
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"rms": None, "median": None, "p95": None}
    return {"rms": float(np.sqrt(np.mean(v * v))), "median": float(np.median(v)), "p95": float(np.percentile(v, 95))}


def integrability(u, h, ws, spacing, theta=None, amp=None, min_amplitude=0.05):
    """How far family k's field is from having tensor surfaces (see module docstring).

    u (nz, ny, nx, 3) oriented e_k, h (nz, ny, nx) its size (Euclidean), ws edge advances.
    """
    wx, wy, wz = ws
    usable = [np.isfinite(w) for w in ws]
    regular = np.ones(h.shape, np.bool_)
    regular[:, :, 1:-1] &= usable[0][:, :, 1:] & usable[0][:, :, :-1]
    regular[:, 1:-1, :] &= usable[1][:, 1:, :] & usable[1][:, :-1, :]
    regular[1:-1, :, :] &= usable[2][1:, :, :] & usable[2][:-1, :, :]
    regular[:, :, [0, -1]] = regular[:, [0, -1], :] = False
    regular[[0, -1], :, :] = False
    dx, dy, dz = spacing
    # derivatives du_i/dx_j with central differences (array axes: z, y, x)
    d_dx = np.gradient(u, dx, axis=2)
    d_dy = np.gradient(u, dy, axis=1)
    d_dz = np.gradient(u, dz, axis=0)
    curl = np.stack([d_dy[..., 2] - d_dz[..., 1], d_dz[..., 0] - d_dx[..., 2], d_dx[..., 1] - d_dy[..., 0]], axis=-1)
    twist = np.abs(_dot(u, curl)) * h
    # holonomy of the wanted gradient around grid faces -> |curl g| h²
    hol_xy = wx[:, :-1, :] + wy[:, :, 1:] - wx[:, 1:, :] - wy[:, :, :-1]
    hol_yz = wy[:-1, :, :] + wz[:, 1:, :] - wy[1:, :, :] - wz[:, :-1, :]
    hol_zx = wz[:, :, :-1] + wx[1:, :, :] - wz[:, :, 1:] - wx[:-1, :, :]
    curl_g = [
        np.abs(hol_xy) / (dx * dy) * h[:, :-1, :-1] ** 2,
        np.abs(hol_yz) / (dy * dz) * h[:-1, :-1, :] ** 2,
        np.abs(hol_zx) / (dz * dx) * h[:-1, :, :-1] ** 2,
    ]
    stats = {
        "twist": _summary(twist[regular]),
        "curl": _summary(np.concatenate([c.ravel() for c in curl_g])),
        "regular_nodes": int(np.count_nonzero(regular)),
    }
    if theta is not None:
        res, adv = [], []
        for axis, w in enumerate(ws):
            ax = 2 - axis
            a = [slice(None)] * 3
            b = [slice(None)] * 3
            a[ax], b[ax] = slice(0, -1), slice(1, None)
            a, b = tuple(a), tuple(b)
            ok = np.isfinite(w) & (amp[a] >= min_amplitude) & (amp[b] >= min_amplitude)
            d = theta[b][ok] - theta[a][ok] - w[ok]
            res.append(d - np.round(d))
            adv.append(w[ok])
        res = np.concatenate(res)
        adv = np.concatenate(adv)
        rms = float(np.sqrt(np.mean(res**2))) if len(res) else None
        stats["fit_residual"] = rms
        stats["fit_relative"] = rms / float(np.sqrt(np.mean(adv**2))) if len(res) and np.any(adv) else None
    return stats


# ----------------------------------------------------------------------------------------------
# orchestration
# ----------------------------------------------------------------------------------------------
class FamilySurfaces:
    """The tensor surfaces of one family.

    verts (V, 3) float64 Euclidean, faces (F, 3) int64 (normals along +e_k, the direction of
    increasing potential), surface_id (F,) int32 (0 = largest surface), stats (dict, see
    :func:`integrability` plus counts).
    """

    def __init__(self, family, verts, faces, surface_id, stats):
        self.family = family
        self.verts = verts
        self.faces = faces
        self.surface_id = surface_id
        self.stats = stats

    @property
    def n_surfaces(self):
        return int(self.surface_id.max()) + 1 if len(self.surface_id) else 0

    def surface(self, sid):
        """(verts, faces) of surface ``sid`` alone."""
        return compact_mesh(self.verts, self.faces, self.surface_id == sid)


class SurfaceSet:
    """Result of :func:`tensor_surfaces`: one :class:`FamilySurfaces` per requested family."""

    def __init__(self, families, bbox, params, source, timings):
        self.families = families
        self.bbox = bbox
        self.params = params
        self.source = source
        self.timings = timings

    def family(self, k):
        for f in self.families:
            if f.family == k:
                return f
        raise KeyError(k)

    def save_npz(self, path):
        """Write ``verts_k``, ``faces_k``, ``surface_id_k`` per family k, plus ``families``,
        ``bbox`` and JSON strings ``params``, ``source``, ``stats`` (per family), atomically."""
        arrays = {
            "families": np.array([f.family for f in self.families], np.int64),
            "bbox": np.asarray(self.bbox, np.float64),
        }
        for f in self.families:
            arrays[f"verts_{f.family}"] = np.asarray(f.verts, np.float64)
            arrays[f"faces_{f.family}"] = np.asarray(f.faces, np.int64)
            arrays[f"surface_id_{f.family}"] = np.asarray(f.surface_id, np.int32)
        arrays["params"] = np.array(json.dumps(self.params))
        arrays["source"] = np.array(json.dumps(self.source))
        arrays["stats"] = np.array(json.dumps({str(f.family): f.stats for f in self.families}))
        arrays["timings"] = np.array(json.dumps(self.timings))
        write_atomic(path, lambda fobj: np.savez_compressed(fobj, **arrays))


def load_surfaces_npz(path):
    """Read a file written by :meth:`SurfaceSet.save_npz` back into a :class:`SurfaceSet`."""
    with np.load(path, allow_pickle=False) as z:
        fams = []
        stats = json.loads(str(z["stats"]))
        for k in z["families"]:
            k = int(k)
            fams.append(
                FamilySurfaces(k, z[f"verts_{k}"], z[f"faces_{k}"], z[f"surface_id_{k}"], stats.get(str(k), {}))
            )
        return SurfaceSet(
            fams, z["bbox"], json.loads(str(z["params"])), json.loads(str(z["source"])), json.loads(str(z["timings"]))
        )


def analysis_shape(bbox, resolution):
    """(nx, ny, nz): ``resolution`` nodes along the longest side, the others in proportion (≥ 2)."""
    n = int(resolution)
    if n < 4:
        raise ParameterError(f"resolution must be at least 4 nodes along the longest side, got {resolution!r}")
    ext = np.asarray(bbox[3:], float) - np.asarray(bbox[:3], float)
    return tuple(max(2, int(round((n - 1) * e / ext.max())) + 1) for e in ext)


def _check_params(families, min_alignment, max_edge_advance, min_faces):
    fams = tuple(int(k) for k in families)
    if not fams or any(k not in (0, 1, 2) for k in fams) or len(set(fams)) != len(fams):
        raise ParameterError(f"families must be distinct values among 0, 1, 2, got {families!r}")
    if not 0.0 <= min_alignment < 1.0:
        raise ParameterError(f"min_alignment must be in [0, 1), got {min_alignment!r}")
    if not 0.0 < max_edge_advance < 0.5:
        raise ParameterError(f"max_edge_advance must be in (0, 0.5) metric units, got {max_edge_advance!r}")
    if int(min_faces) < 1:
        raise ParameterError(f"min_faces must be at least 1, got {min_faces!r}")
    return fams


def _family_surfaces(
    k,
    u_k,
    h_k,
    checkpoint,
    spacing,
    nodes,
    shape,
    seed,
    min_alignment,
    max_edge_advance,
    min_faces,
    min_extent,
    coarse_sweeps,
    sweeps,
):
    """Surfaces of family k from its oriented vectors u_k (N, 3) and sizes h_k (N,) on the grid.

    Returns (FamilySurfaces, timings). ``checkpoint()`` raises Cancelled when asked to stop.
    """
    nz, ny, nx = shape
    timings = {}
    t2 = time.perf_counter()
    u = u_k.reshape(nz, ny, nx, 3)
    h = h_k.reshape(nz, ny, nx)
    g = u / h[..., None]
    vu = np.isfinite(h)
    ws, unresolved, n_edges = edge_advances(g, vu, u, spacing, min_alignment, max_edge_advance)
    checkpoint()
    z = fit_phase(ws, shape, seed=seed + k, coarse_sweeps=coarse_sweeps, sweeps=sweeps)
    timings[f"fit_{k}"] = time.perf_counter() - t2
    checkpoint()
    t3 = time.perf_counter()
    theta, amp = phase_and_amplitude(z)
    min_amp = 0.05
    verts, faces, singular = extract_levels(theta, amp, ws, nodes, 0.4, min_amp)
    checkpoint()
    sid, counts = surface_components(len(verts), faces)
    extent = _component_extents(verts, faces, sid, len(counts)) / spacing.max()
    keep = (counts[sid] >= int(min_faces)) & (extent[sid] >= float(min_extent)) if len(sid) else np.zeros(0, np.bool_)
    kept_ids = np.unique(sid[keep])  # ids are ranks by size: keeping a subset keeps the order
    verts, faces = compact_mesh(verts, faces, keep)
    rank = np.full(len(counts), -1, np.int64)
    rank[kept_ids] = np.arange(len(kept_ids))
    sid = rank[sid[keep]].astype(np.int32)
    counts = counts[kept_ids]
    timings[f"extract_{k}"] = time.perf_counter() - t3
    stats = integrability(u, h, ws, spacing, theta, amp, min_amp)
    stats.update(
        surfaces=int(len(counts)),
        faces=int(len(faces)),
        vertices=int(len(verts)),
        singular_cells=singular,
        unresolved_edges=unresolved,
        edges=n_edges,
        size_range=[float(np.nanmin(h)), float(np.nanmax(h))] if vu.any() else None,
        size_median=float(np.nanmedian(h)) if vu.any() else None,
    )
    return FamilySurfaces(k, verts, faces, sid, stats), timings


def tensor_surfaces(
    field,
    resolution=DEFAULTS["resolution"],
    families=DEFAULTS["families"],
    seed=DEFAULTS["seed"],
    min_alignment=DEFAULTS["min_alignment"],
    max_edge_advance=DEFAULTS["max_edge_advance"],
    min_faces=DEFAULTS["min_faces"],
    min_extent=DEFAULTS["min_extent"],
    coarse_sweeps=DEFAULTS["coarse_sweeps"],
    sweeps=DEFAULTS["sweeps"],
    workers=None,
    progress=None,
    cancel=None,
):
    """Tensor surfaces of a 3-D metric field (:mod:`engine.fields3d`), one set per family.

    resolution: analysis-grid nodes along the longest side of the field's box. min_alignment:
    |cos| below which neighbouring eigenvectors count as an orientation break. max_edge_advance:
    largest metric advance (cycles) a grid edge may carry. min_faces: smaller components are
    dropped as fragments, and so are surfaces less than min_extent grid cells across (largest
    bounding-box side), which the analysis grid cannot resolve. progress(fraction, message) and
    cancel() -> bool are optional; a True cancel raises :class:`engine.errors.Cancelled`; both are called from the calling thread only.
    workers: threads for the families (default: one per family, at most the CPU count); the
    result does not depend on it. Same inputs + seed -> same output.
    """
    fams = _check_params(families, min_alignment, max_edge_advance, min_faces)
    timings = {}
    t0 = time.perf_counter()

    def report(fraction, message):
        if cancel is not None and cancel():
            raise Cancelled("tensor surfaces cancelled")
        if progress is not None:
            progress(fraction, message)

    report(0.0, "sampling the metric")
    bbox = np.asarray(field.bbox, np.float64)
    nx, ny, nz = analysis_shape(bbox, resolution)
    nodes_grid = grid_nodes(bbox, (nx, ny, nz))
    shape = (nz, ny, nx)
    spacing = (bbox[3:] - bbox[:3]) / (np.array([nx, ny, nz]) - 1)
    nodes = nodes_grid.reshape(-1, 3)
    rows = field.metric(nodes)
    valid = np.isfinite(rows).all(axis=1)
    lam, vec = eigen3(rows)
    valid &= np.isfinite(lam).all(axis=1) & (lam > 0).all(axis=1)
    timings["sample"] = time.perf_counter() - t0

    report(0.05, "families by continuity")
    t1 = time.perf_counter()
    u_all, h_all = match_families(lam, vec, valid, shape)
    timings["families"] = time.perf_counter() - t1

    opts = dict(
        spacing=spacing,
        nodes=nodes,
        shape=shape,
        seed=seed,
        min_alignment=min_alignment,
        max_edge_advance=max_edge_advance,
        min_faces=min_faces,
        min_extent=min_extent,
        coarse_sweeps=coarse_sweeps,
        sweeps=sweeps,
    )
    stop = threading.Event()

    def checkpoint():
        if stop.is_set():
            raise Cancelled("tensor surfaces cancelled")

    n_workers = max(1, min(len(fams), int(workers) if workers else (os.cpu_count() or 1)))
    done_results = {}
    with ThreadPoolExecutor(max_workers=n_workers) as pool:  # numba kernels release the GIL
        pending = {pool.submit(_family_surfaces, k, u_all[k], h_all[k], checkpoint, **opts): k for k in fams}
        try:
            while pending:
                finished, _ = wait(list(pending), timeout=0.05, return_when=FIRST_COMPLETED)
                for fut in finished:
                    k = pending.pop(fut)
                    done_results[k] = fut.result()
                    if pending:
                        report(0.1 + 0.9 * len(done_results) / len(fams), f"family {k} done")
                if pending and cancel is not None and cancel():
                    raise Cancelled("tensor surfaces cancelled")
        except BaseException:
            stop.set()
            for fut in pending:
                fut.cancel()
            raise
    results = []
    for k in fams:
        fam, fam_timings = done_results[k]
        results.append(fam)
        timings.update(fam_timings)
    timings["total"] = time.perf_counter() - t0
    report(1.0, "done")
    params = dict(
        resolution=int(resolution),
        grid_shape=[nx, ny, nz],
        families=list(fams),
        seed=int(seed),
        min_alignment=float(min_alignment),
        max_edge_advance=float(max_edge_advance),
        min_faces=int(min_faces),
        min_extent=float(min_extent),
        coarse_sweeps=int(coarse_sweeps),
        sweeps=int(sweeps),
    )
    return SurfaceSet(results, bbox, params, field.describe(), timings)


# ----------------------------------------------------------------------------------------------
# cut-away (against occlusion, paper Fig. 13)
# ----------------------------------------------------------------------------------------------
CUT_MODES = ("none", "half", "octant")
AXES = {"x": 0, "y": 1, "z": 2}


def split_by_plane(verts, faces, surface_id, axis, offset):
    """Split the triangles crossing the plane x_axis = offset so that every triangle lies on one
    side of it (new vertices on the cut edges are shared by both sides; orientation kept).

    Returns (verts, faces, surface_id).
    """
    verts = np.asarray(verts, np.float64)
    faces = np.asarray(faces, np.int64)
    surface_id = np.asarray(surface_id)
    if len(faces) == 0:
        return verts, faces, surface_id
    d = verts[:, axis] - float(offset)
    pos = d > 0
    npos = pos[faces].sum(axis=1)
    cross = (npos == 1) | (npos == 2)
    if not cross.any():
        return verts, faces, surface_id
    f = faces[cross]
    p = pos[f]
    # rotate each crossing triangle so that its lone vertex (the one alone on its side) is first
    lone = np.where(npos[cross] == 1, np.argmax(p, axis=1), np.argmin(p, axis=1))
    idx = (lone[:, None] + np.arange(3)) % 3
    f = np.take_along_axis(f, idx, axis=1)
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    # new vertices on edges a-b and a-c, welded per edge
    ea = np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)])
    key = np.sort(ea, axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    u0, u1 = uniq[:, 0], uniq[:, 1]
    t = d[u0] / (d[u0] - d[u1])
    new_verts = verts[u0] + t[:, None] * (verts[u1] - verts[u0])
    base = len(verts)
    pab = base + inverse[: len(a)]
    pac = base + inverse[len(a) :]
    pieces = np.concatenate([np.stack([a, pab, pac], 1), np.stack([pab, b, c], 1), np.stack([pab, c, pac], 1)])
    sid_c = surface_id[cross]
    out_faces = np.concatenate([faces[~cross], pieces])
    out_sid = np.concatenate([surface_id[~cross], sid_c, sid_c, sid_c])
    out_verts = np.concatenate([verts, new_verts])
    tri = out_verts[out_faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area2 > 1e-14 * max(1.0, float(np.abs(verts).max())) ** 2
    return out_verts, out_faces[keep], out_sid[keep]


def cut_away(verts, faces, surface_id, mode="octant", origin=(0.0, 0.0, 0.0), axis="x", signs=(1, 1, 1)):
    """Clip away a half-space or an octant; returns (verts, faces, surface_id).

    mode "half": removes the half-space signs[a]·(x_a − origin_a) > 0 with a = ``axis``;
    "octant": removes the octant where signs[d]·(x_d − origin_d) > 0 for d = x, y, z; "none":
    keeps all. Triangles crossing the cut planes are split on them, so the cut is exact.
    Surface ids are kept (a cut surface keeps its id even if it falls apart).
    """
    if mode not in CUT_MODES:
        raise ParameterError(f"cut mode must be one of {', '.join(CUT_MODES)}, got {mode!r}")
    if axis not in AXES:
        raise ParameterError(f"cut axis must be x, y or z, got {axis!r}")
    s = np.sign(np.asarray(signs, np.float64).reshape(-1))
    if s.shape != (3,) or (s == 0).any():
        raise ParameterError(f"cut signs must be 3 non-zero numbers, got {signs!r}")
    o = np.asarray(origin, np.float64).reshape(-1)
    if o.shape != (3,) or not np.isfinite(o).all():
        raise ParameterError(f"cut origin must be 3 finite numbers, got {origin!r}")
    verts, faces, surface_id = np.asarray(verts, np.float64), np.asarray(faces, np.int64), np.asarray(surface_id)
    if mode == "none" or len(faces) == 0:
        return verts, faces, surface_id
    planes = (AXES[axis],) if mode == "half" else (0, 1, 2)
    for d in planes:
        verts, faces, surface_id = split_by_plane(verts, faces, surface_id, d, o[d])
    c = verts[faces].mean(axis=1) - o
    side = s * c > 0
    removed = side[:, AXES[axis]] if mode == "half" else side.all(axis=1)
    v, f = compact_mesh(verts, faces, ~removed)
    return v, f, surface_id[~removed]
