"""Step 2 of the tensor surfaces: eigenvector families and their orientation by continuity over the grid (numba).

Part of :mod:`engine.surfaces` (see its docstring for the conventions and the products)."""

import numpy as np

from .._jit import njit, njit_inner
from ..node_heap import TIES_ANY, heap_pop, heap_push
from .common import _PERMS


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
                size = heap_push(hq, hn, hp, size, q, nb, cur, TIES_ANY)
            # next node: the most reliable pending edge
            cur = -1
            while size > 0:
                node, parent, size = heap_pop(hq, hn, hp, size, TIES_ANY)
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
