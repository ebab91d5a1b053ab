"""Step 4 of the tensor surfaces: extraction by marching tetrahedra on the cell-unwrapped phase.

Part of :mod:`engine.surfaces` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, njit_inner
from .phase import _dot, connected_components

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
