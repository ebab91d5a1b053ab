"""Test entry points into the engine's compiled kernels.

The engine's inner kernels (``njit_inner``, ``njit_inline``) have no CPython wrapper: Python
cannot call them (tests/test_jit_internal.py). These small ``njit`` functions call them from
compiled code, one idea each, so tests/test_kernels.py can check a kernel alone, against brute
force or a known answer, instead of only through ``trace()``.
"""

import numba
import numpy as np

from engine.eigen import family_direction
from engine.integrate import eigvec_aligned, proximity_hit, proximity_hit_in_ball, proximity_radius, rk_step
from engine.nocross import step_crosses
from engine.placement import heap_pop, heap_push
from engine.spatial import _box_metric_dist2, qt_query_box, qt_query_ellipse

# not cached: they inline engine kernels (qt_query_box, heap_pop), and numba would check a cached
# copy against this file only, so an engine edit would go unseen (engine._jit's reason for its
# per-source cache folders)
njit = numba.njit(cache=False)


@njit
def query_boxes(tree, boxes, cap):
    """For each row (x0, y0, x1, y1) of ``boxes``: the ids qt_query_box finds, concatenated
    (sorted per box), and the (B + 1,) offsets; ``cap`` is the per-box buffer size."""
    out = np.empty(cap, np.int64)
    ids = np.empty(0, np.int64)
    offsets = np.zeros(boxes.shape[0] + 1, np.int64)
    for b in range(boxes.shape[0]):
        n = qt_query_box(tree, boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3], out)
        if n > cap:
            out = np.empty(n, np.int64)
            n = qt_query_box(tree, boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3], out)
        ids = np.concatenate((ids, np.sort(out[:n])))
        offsets[b + 1] = offsets[b] + n
    return ids, offsets


@njit
def query_ellipse(tree, px, py, m11, m12, m22, r, cap):
    """Sorted ids qt_query_ellipse finds within metric distance r of p (constant metric)."""
    out = np.empty(cap, np.int64)
    n = qt_query_ellipse(tree, px, py, m11, m12, m22, r, out)
    if n > cap:
        out = np.empty(n, np.int64)
        n = qt_query_ellipse(tree, px, py, m11, m12, m22, r, out)
    return np.sort(out[:n])


@njit
def crossing_and_proximity(store, family, a, b, r_cross, prm, shared):
    """engine.integrate_half's two per-step tests for a step from item ``a`` to item ``b`` of
    ``store`` (b's metric, direction, line and arc): (crossed, proximity hit, hard), with one
    query of the tree for both (``shared``) or one each. A 4-slot buffer, so that it grows."""
    buf = np.empty(4, np.int64)
    r_prox = proximity_radius(prm)
    m = store.item_m
    m11, m12, m22 = m[b, 0], m[b, 1], m[b, 2]
    crossed, n_ball, buf = step_crosses(store, family, a, b, m11, m12, m22, r_cross, r_prox if shared else r_cross, buf)
    x, y = store.tree.item_xy[b, 0], store.tree.item_xy[b, 1]
    dx, dy = store.item_dir[b, 0], store.item_dir[b, 1]
    line, arc = store.item_line[b], store.item_arc[b]
    if shared:
        hit, hard, buf = proximity_hit_in_ball(store, family, x, y, dx, dy, m11, m12, m22, prm, line, arc, buf, n_ball)
    else:
        hit, hard, buf = proximity_hit(store, family, x, y, dx, dy, m11, m12, m22, prm, line, arc, buf)
    return crossed, hit, hard


@njit
def box_metric_dist2(m11, m12, m22, px, py, bx, by, bs):
    """engine.spatial._box_metric_dist2 (an inner kernel) from Python."""
    return _box_metric_dist2(m11, m12, m22, px, py, bx, by, bs)


@njit
def heap_round_trip(heap, keys, xs):
    """Push (keys[i], x = xs[i], y = i, family i % 2, metric (i, −i, 2i)) in order, then pop
    everything: the popped (key, x, y, family, m11, m12, m22) rows in pop order, and how many
    pushes the heap accepted."""
    accepted = 0
    for i in range(keys.shape[0]):
        if heap_push(heap, keys[i], xs[i], float(i), i % 2, float(i), -float(i), 2.0 * i):
            accepted += 1
    out = np.empty((accepted, 7))
    for j in range(accepted):
        k, x, y, f, m11, m12, m22 = heap_pop(heap)
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = k, x, y, f
        out[j, 4], out[j, 5], out[j, 6] = m11, m12, m22
    return out, accepted


@njit
def one_rk_step(fd, family, x, y, dx, dy, h, cos_turn):
    """One Dormand–Prince step: (status, x, y, error estimate, ex, ey)."""
    k = np.zeros((7, 2))
    hint = np.zeros(1, np.int64)
    status, x5, y5, err, ex, ey, aniso, m11, m12, m22 = rk_step(fd, family, x, y, dx, dy, h, cos_turn, hint, k, False)
    return status, x5, y5, err, ex, ey


@njit
def family_directions(tensors, family):
    """Per row (m11, m12, m22): the tracer's unit tangent of ``family`` (eigvec_aligned, no
    flip) and the quality measures' (family_direction), as (n, 4) rows (dx, dy, cx, cy)."""
    out = np.empty((tensors.shape[0], 4))
    for i in range(tensors.shape[0]):
        m11, m12, m22 = tensors[i, 0], tensors[i, 1], tensors[i, 2]
        dx, dy, _ = eigvec_aligned(m11, m12, m22, family, 0.0, 0.0)
        cx, cy, _ = family_direction(m11, m12, m22, family)
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = dx, dy, cx, cy
    return out
