"""Pseudo-mesh saturation (paper §3.3, Algorithm 1) and the ``trace`` API and command.

Algorithm, per family (0 major, 1 minor), all distances metric:

1. seed lines given by the caller (separatrices of degenerate points, engine.topology) are
   traced first, one half-line each, from their point along their direction;
2. Algorithm 1: pop the seed whose distance to its family's lines is closest to 1 (re-checked
   when popped: a seed whose priority got worse goes back into the heap), trace two half-lines
   from it, discard it if its nearest same-family line is closer than ``d_accept``; every
   ``seed_stride`` units along each new line, two candidate seeds are placed at ``d_s`` on both
   sides (marched along the normal, integrating metric length);
3. when the heap is empty, probes spread over the whole domain with a density of about
   1/probe_spacing² per unit metric area (deterministic for ``seed``) become seeds wherever
   they are farther than ``probe_cover`` from their family's lines; repeat 2–3 until none is.

With ``midgap`` (the default, not the paper's), a seed that falls in a gap narrower than two
units is moved to the middle of the gap and traced if it is then at least ``d_accept`` from both
sides: every gap wider than 2·d_accept gets a line, so spacing stays inside [d_p, 2·d_accept]
(with the defaults 0.73 and 0.75: [0.73, 1.5]; the probes, covered only within ``probe_cover``
0.72, find the gaps the lines' own seeds missed). Lines shorter than ``min_line_length``, and
lines with an end on the domain boundary shorter than ``min_boundary_line_length`` (off by
default; 1 removes the stubs in the corners a grid line leaves, and short lines at walls with
them), are removed as soon as they are traced.

The two families never look at each other (a line's proximity, crossing and seed tests are
against its own family only), so each has its own store, heap and line table
(:class:`_Saturation`) and, on a machine with two cores or more, its own thread: the minor
family is traced beside the major one (the kernels release the GIL), with the same lines
either way. The output lists them phase by phase (the separatrices, then each probe round),
major lines before minor ones within a phase, each family in the order it was traced.

Everything heavy is in numba kernels (engine.integrate, and below); Python only orchestrates,
grows arrays, reports progress and checks for cancellation between batches of lines.
"""

import math
import threading
import time
from collections import namedtuple

import numpy as np

from . import integrate as ig
from . import node_heap
from ._jit import borrowed, njit, njit_borrowing, njit_inline, njit_inner
from .eigen import anisotropy, anisotropy_and_sizes, deviator, metric_norm
from .errors import Cancelled, ParameterError
from .fields import GridField, P1Field, metric_at_cold
from .integrate import (
    NO_ITEM,
    P_COS_PAR,
    P_D_ACCEPT,
    P_DS,
    P_GRACE,
    P_MAX_PTS,
    P_MAX_STEP,
    P_MIDGAP,
    P_MIN_ANISO,
    P_MIN_BOUNDARY_LEN,
    P_MIN_LEN,
    P_SEED_STRIDE,
    ItemStore,
    add_item,
    any_line_within,
    eigvec_aligned,
    integrate_half,
    side_distances,
)
from .node_heap import TIES_BY_NODE
from .params import DEFAULTS, LIMITS
from .params import resolve as resolve_params
from .pseudomesh import PseudoMesh
from .spatial import grow_tree, new_tree
from .stops import (
    N_REJECT,
    REJECT_ISOTROPIC,
    REJECT_OUTSIDE,
    REJECT_TOO_CLOSE,
    REJECT_TOO_SHORT,
    SEED_REJECTIONS,
    STOP_DOMAIN,
    STOP_PROXIMITY,
    STOP_SEED_END,
)

DIST_CAP = 1.5  # metric: distances beyond this are "far" for seed priorities
ACC_REJECTED = 2  # acc[ACC_REJECTED + reason]: seeds rejected for reason (engine.stops.SeedRejection)


# ----------------------------------------------------------------------------------------------
# seed heap (binary min-heap on (key, order)), flat arrays
# ----------------------------------------------------------------------------------------------
SeedHeap = namedtuple("SeedHeap", "priority node parent x y family metric count")
SeedHeap.__doc__ = """The seed heap: engine.node_heap's heap (``priority``, ``node``, ``parent``) of
seeds by priority −|d − 1| (d: the metric distance to the family's nearest line), ties
first-pushed first (``node`` is the seed's push number; ``parent`` is unused); the seeds
themselves by push number: ``x``, ``y``, ``family`` and ``metric`` (m11, m12, m22 there: known
when a seed is pushed, so a popped seed is not located in the mesh again); ``count`` = [seeds in
the heap, seeds ever pushed]."""

LineTable = namedtuple("LineTable", "family first n_first second n_second stops origin count")
LineTable.__doc__ = """The traced lines, one row each: ``family``; the seed item ``first`` and the
``n_first`` items of the first half after it; the first item ``second`` of the second half and its
``n_second`` items; ``stops`` (L, 2) the stop reasons (engine.stops) at the polyline's start (the
second half's end) and at its end; ``origin`` (0 seed, 1 separatrix); ``count`` = [lines]."""


NO_PARENT = np.int64(-1)  # typed: a literal argument compiles one more copy of the heap helpers


@njit_borrowing
def heap_push(heap, key, x, y, fam, m11, m12, m22):
    """Push a seed of priority key = |d − 1| (smallest first) with the metric (m11, m12, m22) at
    it; False if the heap is full."""
    n, m = heap.count[0], heap.count[1]
    if n >= len(heap.priority) or m >= len(heap.x):
        return False
    heap.x[m] = x
    heap.y[m] = y
    heap.family[m] = fam
    heap.metric[m, 0] = m11
    heap.metric[m, 1] = m12
    heap.metric[m, 2] = m22
    heap.count[0] = node_heap.heap_push(heap.priority, heap.node, heap.parent, n, -key, m, NO_PARENT, TIES_BY_NODE)
    heap.count[1] = m + 1
    return True


@njit_inline
def heap_top_key(heap):
    """The key |d − 1| of the next seed to pop. The heap must not be empty."""
    return -heap.priority[0]


@njit_inline
def heap_pop(heap):
    """Pop the best seed: (key, x, y, family, m11, m12, m22). The heap must not be empty."""
    key = heap_top_key(heap)
    m, _, size = node_heap.heap_pop(heap.priority, heap.node, heap.parent, heap.count[0], TIES_BY_NODE)
    heap.count[0] = size
    mt = heap.metric
    return key, heap.x[m], heap.y[m], heap.family[m], mt[m, 0], mt[m, 1], mt[m, 2]


def new_heap(capacity, pushes=None):
    """An empty :class:`SeedHeap` for ``capacity`` seeds at a time and ``pushes`` (default
    ``capacity``) pushes in all."""
    pushes = capacity if pushes is None else pushes
    return SeedHeap(
        np.zeros(capacity),
        np.zeros(capacity, np.int64),
        np.zeros(capacity, np.int64),
        np.zeros(pushes),
        np.zeros(pushes),
        np.zeros(pushes, np.int64),
        np.zeros((pushes, 3)),
        np.zeros(2, np.int64),
    )


def grow_heap(heap, free):
    """``heap`` itself, or a copy with larger arrays if fewer than ``free`` slots remain for
    seeds in the heap or for pushes."""
    n, m = int(heap.count[0]), int(heap.count[1])
    if len(heap.priority) - n >= free and len(heap.x) - m >= free:
        return heap
    cap = len(heap.priority) if len(heap.priority) - n >= free else max(2 * len(heap.priority), n + 2 * free)
    pushes = len(heap.x) if len(heap.x) - m >= free else max(2 * len(heap.x), m + 2 * free)
    out = new_heap(cap, pushes)
    for a, b in zip(out[:3], heap[:3]):
        a[:n] = b[:n]
    for a, b in zip(out[3:7], heap[3:7]):
        a[:m] = b[:m]
    out.count[:] = heap.count
    return out


# ----------------------------------------------------------------------------------------------
# kernels
# ----------------------------------------------------------------------------------------------
@njit_inner
def _distances_at(fd, store, family, x, y, dx, dy, m11, m12, m22, near, margin, cos_par, buf):
    """Metric distances (d+, d−, d_min) from a seed candidate to its family's nearest lines on
    each side, capped at DIST_CAP; (0, 0, 0) as soon as some line is closer than ``near`` (the
    seed is rejected: most are, and the small search settles them without the large one)."""
    r, buf = any_line_within(store, family, x, y, dx, dy, m11, m12, m22, near, margin, cos_par, buf)
    if r == 1:
        return 0.0, 0.0, 0.0, buf
    return side_distances(store, family, x, y, dx, dy, m11, m12, m22, DIST_CAP, margin, cos_par, buf)


@njit_borrowing
def _march_normal(fd, x, y, nx, ny, dist, hint):
    """Move from (x, y) along the fixed Euclidean direction (nx, ny) by ``dist`` metric units
    (4 sub-steps, each scaled by the metric where it starts); returns (inside, x, y, m11, m12,
    m22) with the metric at the end point (the seed candidate's: not evaluated twice)."""
    steps = 4
    for k in range(steps + 1):
        ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
        if not ok or k == steps:
            return ok, x, y, m11, m12, m22
        ln = metric_norm(m11, m12, m22, nx, ny)
        if ln <= 0.0:
            return False, x, y, m11, m12, m22
        x += (dist / steps) * nx / ln
        y += (dist / steps) * ny / ln
    return False, x, y, 0.0, 0.0, 0.0


@njit_inner
def _near_radius(prm):
    """Metric radius within which a line rejects a seed outright: d_accept, or with ``midgap``
    2·d_accept − d_s (a seed d_s from one line and that near the other sits in a gap narrower
    than 2·d_accept: too narrow even once centred)."""
    d_accept = prm[P_D_ACCEPT]
    if prm[P_MIDGAP] > 0.0:
        return max(min(d_accept, 2.0 * d_accept - prm[P_DS]), 0.0)
    return d_accept


@njit_inner
def _in_gap(prm, dp, dm):
    """With ``midgap``: is a seed whose nearest lines are dp and dm away (one per side) in a gap
    narrower than 2·d_s, which it should be moved to the middle of?"""
    ds = prm[P_DS]
    return prm[P_MIDGAP] > 0.0 and min(dp, dm) < ds and max(dp, dm) < DIST_CAP and dp + dm < 2.0 * ds


@njit_inner
def _seed_key(prm, dp, dm, dmin):
    """Heap key |d − 1| of a seed (smaller first), or −1 if the seed can never be traced: d is
    the distance to the nearest line, or the half-gap for a seed that will be centred, which
    must then be ≥ d_accept."""
    d_accept = prm[P_D_ACCEPT]
    if _in_gap(prm, dp, dm):
        half = 0.5 * (dp + dm)
        return abs(half - 1.0) if half >= d_accept else -1.0
    return abs(min(dmin, DIST_CAP) - 1.0) if dmin >= d_accept else -1.0


@njit_inner
def _add_line_seeds(fd, prm, store, heap, first, last, family, buf, hint):
    """Seed candidates at d_s on both sides of items first..last-1 of a new line (those that
    :func:`_seed_key` does not rule out)."""
    item_xy, item_line, item_arc, item_dir = store.tree.item_xy, store.item_line, store.item_arc, store.item_dir
    stride = prm[P_SEED_STRIDE]
    ds = prm[P_DS]
    near = _near_radius(prm)
    cos_par = prm[P_COS_PAR]
    max_step = prm[P_MAX_STEP]
    min_aniso = prm[P_MIN_ANISO]
    last_arc = -1e300
    for q in range(first, last):
        if item_line[q] < 0:
            continue
        a = item_arc[q]
        if abs(a - last_arc) < stride and q != first:
            continue
        last_arc = a
        nx, ny = -item_dir[q, 1], item_dir[q, 0]
        for sgn in (1.0, -1.0):
            ok, sx, sy, m11, m12, m22 = _march_normal(fd, item_xy[q, 0], item_xy[q, 1], sgn * nx, sgn * ny, ds, hint)
            if not ok:
                continue
            dx, dy, aniso = eigvec_aligned(m11, m12, m22, family, 0.0, 0.0)
            if aniso < min_aniso:
                continue
            dp, dm, dmin, buf = _distances_at(
                fd, store, family, sx, sy, dx, dy, m11, m12, m22, near, max_step, cos_par, buf
            )
            if dmin < near:
                continue
            key = _seed_key(prm, dp, dm, dmin)
            if key < 0.0:
                continue
            if not heap_push(heap, key, sx, sy, family, m11, m12, m22):
                return buf
    return buf


@njit_borrowing
def _direction_of(prm, family, m11, m12, m22):
    """(rejection, dx, dy) of a seed where the metric is (m11, m12, m22): REJECT_OUTSIDE (NaN:
    outside the domain) or REJECT_ISOTROPIC, or −1 with the unit eigenvector of ``family``
    (either orientation)."""
    if not (m11 == m11):
        return REJECT_OUTSIDE, 0.0, 0.0
    dx, dy, aniso = eigvec_aligned(m11, m12, m22, family, 0.0, 0.0)
    if aniso < prm[P_MIN_ANISO]:
        return REJECT_ISOTROPIC, dx, dy
    return -1, dx, dy


@njit_borrowing
def _checked_direction(fd, prm, family, x, y, hint):
    """(rejection, dx, dy, m11, m12, m22) of a seed at (x, y), located in the mesh: as
    :func:`_direction_of`, with the metric there."""
    ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
    if not ok:
        return REJECT_OUTSIDE, 0.0, 0.0, m11, m12, m22
    rejection, dx, dy = _direction_of(prm, family, m11, m12, m22)
    return rejection, dx, dy, m11, m12, m22


@njit_inner
def _settle_seed(fd, prm, store, family, x, y, m11, m12, m22, buf, hint):
    """Where a popped seed at (x, y), with the metric (m11, m12, m22) there, is traced from, if
    anywhere.

    Returns (rejection, x, y, dx, dy, dmin, m11, m12, m22, buf): ``rejection`` an
    engine.stops.SeedRejection code, or −1 when the seed is traced from (x, y) along (dx, dy)
    with its nearest same-family line ``dmin`` metric units away (≥ d_accept), the metric there
    (m11, m12, m22). With ``midgap``, a seed in a gap narrower than 2·d_s moves to the middle of
    the gap first, so every gap of at least 2·d_accept gets a line.
    """
    d_accept = prm[P_D_ACCEPT]
    cos_par = prm[P_COS_PAR]
    max_step = prm[P_MAX_STEP]
    near = _near_radius(prm)
    rejection, dx, dy = _direction_of(prm, family, m11, m12, m22)
    if rejection >= 0:
        return rejection, x, y, dx, dy, 0.0, m11, m12, m22, buf
    dp, dm, dmin, buf = _distances_at(fd, store, family, x, y, dx, dy, m11, m12, m22, near, max_step, cos_par, buf)
    if dmin < near:
        return REJECT_TOO_CLOSE, x, y, dx, dy, dmin, m11, m12, m22, buf
    if not _in_gap(prm, dp, dm):
        return (REJECT_TOO_CLOSE if dmin < d_accept else -1), x, y, dx, dy, dmin, m11, m12, m22, buf
    if dp + dm < 2.0 * d_accept:
        return REJECT_TOO_CLOSE, x, y, dx, dy, dmin, m11, m12, m22, buf
    shift = 0.5 * (dp - dm)
    nx, ny = -dy, dx
    ln = metric_norm(m11, m12, m22, nx, ny)
    x += shift * nx / ln
    y += shift * ny / ln
    rejection, dx, dy, m11, m12, m22 = _checked_direction(fd, prm, family, x, y, hint)
    if rejection >= 0:
        return rejection, x, y, dx, dy, 0.0, m11, m12, m22, buf
    dp, dm, dmin, buf = _distances_at(fd, store, family, x, y, dx, dy, m11, m12, m22, d_accept, max_step, cos_par, buf)
    return (REJECT_TOO_CLOSE if dmin < d_accept else -1), x, y, dx, dy, dmin, m11, m12, m22, buf


@njit_inner
def _trace_line(fd, prm, store, line, x, y, family, dx, dy, both, grace, buf, hint):
    """Trace a line from (x, y): two half-lines (``both``) or one along (dx, dy).

    Returns (seed item, n first half, stop first, n second half, stop second, metric length, buf).
    """
    counts = store.tree.counts
    ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
    a0 = add_item(store, x, y, line, family, 0.0, dx, dy, NO_ITEM, m11, m12, m22)
    n1, s1, buf = integrate_half(fd, family, store, a0, x, y, dx, dy, 1.0, line, prm, grace, buf, hint)
    b0 = counts[1]
    n2 = 0
    s2 = STOP_SEED_END  # one half-line: the other end is its seed (a separatrix's degenerate point)
    if both:
        n2, s2, buf = integrate_half(fd, family, store, a0, x, y, -dx, -dy, -1.0, line, prm, grace, buf, hint)
    item_arc = store.item_arc
    length = 0.0
    if n1 > 0:
        length += item_arc[a0 + n1]
    if n2 > 0:
        length -= item_arc[b0 + n2 - 1]
    return a0, n1, s1, b0, n2, s2, length, buf


@njit_borrowing
def _record_line(lines, line, family, a0, n1, s1, b0, n2, s2, origin):
    fam, first, n_first, second, n_second, stops, orig, cnt = lines
    fam[line] = family
    first[line] = a0
    n_first[line] = n1
    second[line] = b0
    n_second[line] = n2
    stops[line, 0] = s2  # the end at the start of the output polyline (second half reversed)
    stops[line, 1] = s1
    orig[line] = origin
    cnt[0] = line + 1


@njit_borrowing
def _has_room(store, max_pts):
    """Room for one more line (two half-lines of at most max_pts points) in a store (always in
    an empty store without items: that of the family a run does not trace)."""
    tree = store.tree
    if len(tree.item_xy) == 0:
        return True
    counts = tree.counts
    return len(tree.item_xy) - counts[1] >= 2 * max_pts + 4 and len(tree.node_box) - counts[0] >= 2 * max_pts


@njit_borrowing
def _remove_items(store, a0):
    """Mark every item from ``a0`` to the last one inserted as removed."""
    item_line = store.item_line
    for q in range(a0, store.tree.counts[1]):
        item_line[q] = -1


@njit
def trace_lines(fd, prm, stores, heap, lines, acc, seed_lines, start, max_lines, buf, hint):
    """Trace lines until done (status 0), ``max_lines`` were traced (1), or the store/heap/lines
    arrays need to grow (2); returns (next row of ``seed_lines``, status, buffer: ``buf`` or
    the larger one it was replaced by).

    First the half-lines of ``seed_lines`` (rows (x, y, family, dx, dy), from row ``start``:
    the separatrices, :func:`_trace_seed_lines`), then Algorithm 1 from the seed heap until it
    is empty (:func:`_saturate`); pass an empty (0, 5) ``seed_lines`` for the heap alone.
    ``stores`` = (major store, minor store); ``acc`` = [metric length traced, seeds popped,
    then seeds rejected per engine.stops.SeedRejection].

    One entry kernel for both: numba optimises and generates the machine code of an entry
    kernel's whole call tree (the integrator, the field, the proximity queries) once per entry
    kernel, so two entries into the same tree cost a first, compiling run about 10 s more."""
    k, status = start, 0
    grown = buf
    if start < seed_lines.shape[0]:
        k, status, grown = _trace_seed_lines(
            borrowed(fd),
            borrowed(prm),
            borrowed(stores),
            borrowed(lines),
            borrowed(acc),
            seed_lines,
            start,
            max_lines,
            borrowed(buf),
            borrowed(hint),
        )
    else:
        status, grown = _saturate(
            borrowed(fd),
            borrowed(prm),
            borrowed(stores),
            borrowed(heap),
            borrowed(lines),
            borrowed(acc),
            max_lines,
            borrowed(buf),
            borrowed(hint),
        )
    return k, status, (grown if len(grown) > len(buf) else buf)  # never a borrowed array to Python


@njit_inner
def _saturate(fd, prm, stores, heap, lines, acc, max_lines, buf, hint):
    """Algorithm 1 from the seed heap, for :func:`trace_lines` (on borrowed arrays,
    engine._jit.borrowed); returns (status, buffer)."""
    max_pts = int(prm[P_MAX_PTS])
    min_len = prm[P_MIN_LEN]
    min_boundary_len = prm[P_MIN_BOUNDARY_LEN]
    done = 0
    hcnt = heap.count
    while hcnt[0] > 0:
        if done >= max_lines:
            return 1, buf
        line = lines.count[0]
        if (
            not _has_room(stores[0], max_pts)
            or not _has_room(stores[1], max_pts)
            or len(heap.priority) - hcnt[0] < 4 * max_pts + 8
            or len(heap.x) - hcnt[1] < 4 * max_pts + 8
            or line >= len(lines.family)
        ):
            return 2, buf
        key, x, y, family, m11, m12, m22 = heap_pop(heap)
        store = stores[family]
        acc[1] += 1.0
        rejection, x, y, dx, dy, dmin, m11, m12, m22, buf = _settle_seed(
            fd, prm, store, family, x, y, m11, m12, m22, buf, hint
        )
        if rejection >= 0:
            acc[ACC_REJECTED + rejection] += 1.0
            continue
        newkey = abs(min(dmin, DIST_CAP) - 1.0)
        if newkey > key + 1e-12 and hcnt[0] > 0 and newkey > heap_top_key(heap):
            heap_push(heap, newkey, x, y, family, m11, m12, m22)
            continue
        a0, n1, s1, b0, n2, s2, length, buf = _trace_line(
            fd, prm, store, line, x, y, family, dx, dy, True, 0.0, buf, hint
        )
        short_at_boundary = (s1 == STOP_DOMAIN or s2 == STOP_DOMAIN) and length < min_boundary_len
        if length < min_len or n1 + n2 == 0 or short_at_boundary:
            _remove_items(store, a0)
            acc[ACC_REJECTED + REJECT_TOO_SHORT] += 1.0
            continue
        _record_line(lines, line, family, a0, n1, s1, b0, n2, s2, 0)
        acc[0] += length
        done += 1
        buf = _add_line_seeds(fd, prm, store, heap, a0, b0 + n2, family, buf, hint)
    return 0, buf


@njit_inner
def _trace_seed_lines(fd, prm, stores, lines, acc, seed_lines, start, max_lines, buf, hint):
    """One half-line per row (x, y, family, dx, dy) of ``seed_lines`` from row ``start``, for
    :func:`trace_lines` (on borrowed arrays). Lines are marked as separatrices (origin 1); their
    start end is a degenerate point (stop reason seed_end). A half-line shorter than
    ``min_line_length`` is dropped, as any other line is (counted as a too_short rejection):
    most are stubs that stop at once beside the separatrix of a nearby degenerate point (half
    of the Riemann portrait's, 54-60 % of the shared CFD metrics'). Returns (next row, status,
    buffer)."""
    max_pts = int(prm[P_MAX_PTS])
    grace = prm[P_GRACE]
    done = 0
    k = start
    while k < seed_lines.shape[0]:
        if done >= max_lines:
            return k, 1, buf
        line = lines.count[0]
        if not _has_room(stores[0], max_pts) or not _has_room(stores[1], max_pts) or line >= len(lines.family):
            return k, 2, buf
        x, y = seed_lines[k, 0], seed_lines[k, 1]
        family = int(seed_lines[k, 2])
        if family != 0 and family != 1:
            k += 1
            acc[ACC_REJECTED + REJECT_OUTSIDE] += 1.0
            continue
        store = stores[family]
        dx, dy = seed_lines[k, 3], seed_lines[k, 4]
        nrm = np.sqrt(dx * dx + dy * dy)
        k += 1
        if nrm == 0.0:
            acc[ACC_REJECTED + REJECT_OUTSIDE] += 1.0
            continue
        ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
        if not ok:
            acc[ACC_REJECTED + REJECT_OUTSIDE] += 1.0
            continue
        a0, n1, s1, b0, n2, s2, length, buf = _trace_line(
            fd, prm, store, line, x, y, family, dx / nrm, dy / nrm, False, grace, buf, hint
        )
        if n1 == 0 or length < prm[P_MIN_LEN]:
            _remove_items(store, a0)
            acc[ACC_REJECTED + REJECT_TOO_SHORT] += 1.0
            continue
        _record_line(lines, line, family, a0, n1, s1, b0, 0, STOP_SEED_END, 1)
        acc[0] += length
        done += 1
    return k, 0, buf


@njit_borrowing
def _uniform(state):
    """xorshift64* step: a uniform number in [0, 1) (deterministic, no global random state)."""
    x = state[0]
    x ^= x >> np.uint64(12)
    x ^= x << np.uint64(25)
    x ^= x >> np.uint64(27)
    state[0] = x
    return float((x * np.uint64(2685821657736338717)) >> np.uint64(11)) / 9007199254740992.0


@njit_inline
def _push_point(out, n, px, py, w, m11, m12, m22):
    """Append (px, py, w, m11, m12, m22) to the growable (cap, 6) array ``out``; returns the
    (new) array."""
    if n >= out.shape[0]:
        new = np.empty((2 * out.shape[0], out.shape[1]))
        for j in range(n):
            for c in range(out.shape[1]):
                new[j, c] = out[j, c]
        out = new
    out[n, 0] = px
    out[n, 1] = py
    out[n, 2] = w
    out[n, 3] = m11
    out[n, 4] = m12
    out[n, 5] = m22
    return out


@njit_inline
def _size_sample(fd, x, y, hint):
    """(h1, h2, √det M) of the metric at (x, y) for :func:`metric_probes` (Euclidean sizes);
    (inf, inf, 0) outside the domain."""
    ok, m11, m12, m22 = metric_at_cold(fd, x, y, hint)
    if not ok:
        return np.inf, np.inf, 0.0
    t, a, b, r = deviator(m11, m12, m22)
    return 1.0 / np.sqrt(t + r), 1.0 / np.sqrt(max(t - r, 1e-300)), np.sqrt(max(m11 * m22 - m12 * m12, 0.0))


@njit
def metric_probes(fd, bbox, spacing, seed):
    """Probe points spread over the domain, about 1/spacing² per unit of metric area.

    Adaptive subdivision of the bounding square, sampling the metric at each cell's centre and
    corners: a cell is split while its side exceeds ``spacing`` times the *largest* target size
    h2 there, or while it is larger than spacing·h1 and the metric density √det M varies by more
    than 4× across it. The leaf cells, in the traversal's order (depth first: neighbours follow
    each other), owe s²·max √det M / spacing² probes each (their metric area in units of
    spacing²); the debt is carried from cell to cell and a cell gets as many probes as the whole
    units it completes, drawn uniformly in it, each standing for spacing² of metric area. So the
    density is 1/spacing² per unit of metric area wherever the cells end up (a leaf is between
    a quarter of spacing² and spacing² in a uniform metric: one probe per leaf, as before
    2026-12-17, was 1.3–4 × that), and in anisotropic regions h2/h1 times fewer probes than a
    square grid at the smallest size. The first leaf inside the domain gets one whatever its
    area. Deterministic for ``seed``. Returns (n, 6) rows (x, y, metric area the probe stands
    for, m11, m12, m22 the metric there) of inside points.

    A cell's corners come with it on the stack (its parent's corners, centre and edge
    midpoints): each cell evaluates its centre, each split its four edge midpoints, 2.5 × fewer
    point locations than five per cell.
    """
    fd = borrowed(fd)  # see engine._jit.borrowed
    state = np.array([(seed * 0x9E3779B97F4A7C15 + 0x2545F4914F6CDD1D) & 0x7FFFFFFFFFFFFFFF], np.uint64)
    hint = np.zeros(1, np.int64)
    x0, y0 = bbox[0], bbox[1]
    side = max(bbox[2] - bbox[0], bbox[3] - bbox[1])
    if side <= 0.0:
        side = 1.0
    min_side = side * 2.0**-22
    out = np.empty((1024, 6))
    n = 0
    owed = 1.0  # probes owed by the leaves so far (the first inside leaf gets one)
    unit = spacing * spacing
    # a cell: x, y, side, then (h1, h2, √det M) at its corners (x + s·(c & 1), y + s·(c >> 1))
    stack = np.empty((256, 15))
    stack[0, 0], stack[0, 1], stack[0, 2] = x0, y0, side
    for c in range(4):
        h1, h2, d = _size_sample(fd, x0 + side * (c & 1), y0 + side * (c >> 1), hint)
        stack[0, 3 + 3 * c], stack[0, 4 + 3 * c], stack[0, 5 + 3 * c] = h1, h2, d
    lattice = np.empty((3, 3, 3))  # (h1, h2, √det M) at a split cell's 3 × 3 corners and midpoints
    top = 1
    while top > 0:
        top -= 1
        cx, cy, s = stack[top, 0], stack[top, 1], stack[top, 2]
        ch1, ch2, cd = _size_sample(fd, cx + 0.5 * s, cy + 0.5 * s, hint)
        h1min, h2min = ch1, ch2
        dmin = cd if ch1 < np.inf else np.inf
        dmax = cd if ch1 < np.inf else 0.0
        for c in range(4):
            h1 = stack[top, 3 + 3 * c]
            if h1 < np.inf:
                d = stack[top, 5 + 3 * c]
                h1min = min(h1min, h1)
                h2min = min(h2min, stack[top, 4 + 3 * c])
                dmin = min(dmin, d)
                dmax = max(dmax, d)
        if h1min == np.inf:
            split = s > side / 64.0  # no sample inside yet: look closer
        else:
            split = s > spacing * h2min or (s > spacing * h1min and dmax > 4.0 * dmin)
        if split and s > min_side and top + 4 <= stack.shape[0]:
            half = 0.5 * s
            for c in range(4):
                for v in range(3):
                    lattice[2 * (c & 1), 2 * (c >> 1), v] = stack[top, 3 + 3 * c + v]
            lattice[1, 1, 0], lattice[1, 1, 1], lattice[1, 1, 2] = ch1, ch2, cd
            for i, j in ((1, 0), (0, 1), (2, 1), (1, 2)):
                h1, h2, d = _size_sample(fd, cx + half * i, cy + half * j, hint)
                lattice[i, j, 0], lattice[i, j, 1], lattice[i, j, 2] = h1, h2, d
            for q in range(4):
                qi, qj = q & 1, q >> 1
                stack[top, 0] = cx + half * qi
                stack[top, 1] = cy + half * qj
                stack[top, 2] = half
                for c in range(4):
                    for v in range(3):
                        stack[top, 3 + 3 * c + v] = lattice[qi + (c & 1), qj + (c >> 1), v]
                top += 1
            continue
        if h1min == np.inf:
            continue
        owed += s * s * dmax / unit  # the cell's metric area (at its densest sample) in probes
        k_probes = min(int(owed), 1 << 16)
        owed = min(owed - k_probes, 1.0)  # a capped leaf's excess is dropped, not spilled over
        for _ in range(k_probes):
            px = cx + s * _uniform(state)
            py = cy + s * _uniform(state)
            ok, m11, m12, m22 = metric_at_cold(fd, px, py, hint)
            if ok:
                out = _push_point(out, n, px, py, unit, m11, m12, m22)
                n += 1
    return out[:n].copy()


PROBE_UNKNOWN, PROBE_COVERED, PROBE_SKIP, PROBE_PUSHED = 0, 1, 2, 3


@njit
def update_probes(store, probes, tensors, family, state, max_step, cos_par, min_aniso, cover, max_far):
    """Classify probes still PROBE_UNKNOWN, in order: COVERED if a line of ``family`` is within
    ``cover`` metric units (``probe_cover``), SKIP where the field is isotropic (anisotropy <
    min_aniso) or the probe is outside (a NaN tensor); the others stay UNKNOWN (= far from every
    line: they become seeds). Stops once ``max_far`` probes were found far (the first round
    pushes only the first one: the probes after it are classified by the next round, against
    more lines, with the same outcome, since coverage only grows). Covered probes are never
    looked at again. ``tensors`` (n, 3) is the metric at the probes, evaluated once per trace (a
    probe round locates no point). Returns how many far probes were found."""
    store = borrowed(store)  # see engine._jit.borrowed
    buf = np.empty(256, np.int64)
    far = 0
    for k in range(probes.shape[0]):
        if state[k] != PROBE_UNKNOWN:
            continue
        if far >= max_far:
            break
        x, y = probes[k, 0], probes[k, 1]
        m11, m12, m22 = tensors[k, 0], tensors[k, 1], tensors[k, 2]
        if not (m11 == m11):
            state[k] = PROBE_SKIP
            continue
        dx, dy, aniso = eigvec_aligned(m11, m12, m22, family, 0.0, 0.0)
        if aniso < min_aniso:
            state[k] = PROBE_SKIP
            continue
        r, buf = ig.any_line_within(store, family, x, y, dx, dy, m11, m12, m22, cover, max_step, cos_par, buf)
        if r == 1:
            state[k] = PROBE_COVERED
        else:
            far += 1
    return far


@njit
def push_seeds(heap, xy, fam, keys, tensors):
    """Push the seeds xy (n, 2) of families ``fam`` with priorities ``keys`` and the metric
    ``tensors`` (n, 3) at them; returns how many were pushed (all unless the heap is full)."""
    for k in range(xy.shape[0]):
        if not heap_push(heap, keys[k], xy[k, 0], xy[k, 1], fam[k], tensors[k, 0], tensors[k, 1], tensors[k, 2]):
            return k
    return xy.shape[0]


# ----------------------------------------------------------------------------------------------
# Python orchestration
# ----------------------------------------------------------------------------------------------
def _param_vector(p):
    v = np.zeros(ig.N_PRM)
    v[ig.P_TAN_THETA] = math.tan(math.radians(p["theta_p"]))
    v[ig.P_DP] = p["d_p"]
    v[ig.P_MIN_ANISO] = p["min_anisotropy"]
    v[ig.P_MAX_STEP] = p["max_step"]
    v[ig.P_TOL] = p["rk_tol"]
    v[ig.P_MAX_LEN] = p["max_length"]
    v[ig.P_MAX_PTS] = int(p["max_points"])
    v[ig.P_COS_TURN] = math.cos(math.radians(p["turn_angle"]))
    v[ig.P_COS_PAR] = math.cos(math.radians(p["parallel_angle"]))
    v[ig.P_SELF_EXCL] = p["self_exclusion"]
    v[P_GRACE] = 1.0
    v[P_DS] = p["d_s"]
    v[P_D_ACCEPT] = p["d_accept"]
    v[P_SEED_STRIDE] = p["seed_stride"]
    v[P_MIN_LEN] = p["min_line_length"]
    v[P_MIDGAP] = 1.0 if p["midgap"] else 0.0
    v[ig.P_PROX_TOL] = p["proximity_tolerance"]
    v[ig.P_PROX_FLOOR] = p["proximity_floor"]
    v[P_MIN_BOUNDARY_LEN] = p["min_boundary_line_length"]
    return v


_NO_SEED_LINES = np.zeros((0, 5))  # trace_lines' seed rows for a heap-only run


class _Saturation:
    """Owns the growing arrays of one tracing run (item stores, seed heap, line table): of both
    families, or of ``family`` alone (the other family's store then has no room for items)."""

    def __init__(self, field, prm, family=None):
        self.field = field
        self.prm = prm
        max_pts = int(prm[P_MAX_PTS])
        cap = 4 * max_pts + 4096
        self.stores = tuple(self._new_store(field.bbox, cap if family in (None, f) else 0) for f in (0, 1))
        self.heap = new_heap(8 * max_pts + 4096)
        self.lines = self._new_lines(1024)
        self.acc = np.zeros(ACC_REJECTED + N_REJECT)
        self.buf = np.empty(512, np.int64)
        self.hint = np.zeros(1, np.int64)

    @staticmethod
    def _new_store(bbox, cap):
        """Item store of one family (engine.integrate.ItemStore): per line point its line,
        family, signed metric arc, unit tangent, previous point of its line and the metric
        (m11, m12, m22) there."""
        tree = new_tree(bbox, item_capacity=cap, node_capacity=max(cap, 1))
        return ItemStore(
            tree,
            np.full(cap, -1, np.int64),
            np.zeros(cap, np.int64),
            np.zeros(cap),
            np.zeros((cap, 2)),
            np.full(cap, -1, np.int64),
            np.zeros((cap, 3)),
        )

    @staticmethod
    def _new_lines(cap):
        """An empty :class:`LineTable` of ``cap`` rows."""
        return LineTable(
            np.zeros(cap, np.int64),
            np.zeros(cap, np.int64),
            np.zeros(cap, np.int64),
            np.zeros(cap, np.int64),
            np.zeros(cap, np.int64),
            np.zeros((cap, 2), np.int64),
            np.zeros(cap, np.int64),
            np.zeros(1, np.int64),
        )

    def _grow_store(self, store):
        max_pts = int(self.prm[P_MAX_PTS])
        tree, *items = store
        n_items = int(tree.counts[1])
        tree = grow_tree(tree, 2 * max_pts + 4, 2 * max_pts)
        cap = len(tree.item_xy)
        if cap != len(items[0]):
            grown = []
            for a, fill in zip(items, (-1, 0, 0.0, 0.0, -1, 0.0)):
                b = np.full((cap,) + a.shape[1:], fill, a.dtype)
                b[:n_items] = a[:n_items]
                grown.append(b)
            items = grown
        return ItemStore(tree, *items)

    def grow(self):
        max_pts = int(self.prm[P_MAX_PTS])
        self.stores = tuple(s if len(s.tree.item_xy) == 0 else self._grow_store(s) for s in self.stores)
        self.heap = grow_heap(self.heap, 4 * max_pts + 8)
        n_lines = self.n_lines
        if n_lines >= len(self.lines.family) - 1:
            new = self._new_lines(2 * len(self.lines.family))
            for a, b in zip(new[:-1], self.lines[:-1]):
                a[:n_lines] = b[:n_lines]
            new.count[:] = self.lines.count
            self.lines = new

    @property
    def n_lines(self):
        return int(self.lines.count[0])

    def run_seed_lines(self, seed_lines, tick):
        """Trace the half-lines of ``seed_lines`` ((S, 5) float64 rows x, y, family, dx, dy)."""
        self._run(np.ascontiguousarray(seed_lines, np.float64), tick)

    def run_heap(self, tick):
        """Algorithm 1 until the seed heap is empty."""
        self._run(_NO_SEED_LINES, tick)

    def _run(self, seed_lines, tick):
        start = 0
        while True:
            start, status, self.buf = trace_lines(
                self.field.data,
                self.prm,
                self.stores,
                self.heap,
                self.lines,
                self.acc,
                seed_lines,
                start,
                64,
                self.buf,
                self.hint,
            )
            if status == 2:
                self.grow()
            elif status == 0:
                return
            tick()

    def push(self, xy, fam, keys, tensors):
        """Push seeds at ``xy`` (n, 2) of families ``fam``, priorities ``keys`` = |d − 1|, with
        the metric ``tensors`` (n, 3) there (points inside the domain)."""
        self.heap = grow_heap(self.heap, len(xy) + 1)
        push_seeds(
            self.heap,
            np.ascontiguousarray(xy),
            np.ascontiguousarray(fam, np.int64),
            np.ascontiguousarray(keys, np.float64),
            np.ascontiguousarray(tensors, np.float64),
        )

    def to_pseudomesh(self, with_metric=False):
        """Assemble the polylines: (points (P, 2), offsets (L+1,), family, stops (L, 2),
        origin (L,), arc (P,) metric arc from each line's first point), each line its second
        half reversed, the seed, then its first half; with ``with_metric`` also the metric
        (P, 3) the tracer evaluated at each point (kept with its item, not located again)."""
        lines = self.lines
        L = self.n_lines
        sizes = 1 + lines.n_first[:L] + lines.n_second[:L]
        offsets = np.zeros(L + 1, np.int64)
        np.cumsum(sizes, out=offsets[1:])
        # item of each output point: line i's k-th point is item second + n_second − 1 − k of
        # its second half (k < n_second), then item first + (k − n_second) (its seed, first half)
        line_of_point = np.repeat(np.arange(L), sizes)
        k = np.arange(int(offsets[-1]), dtype=np.int64) - offsets[:-1][line_of_point]
        n2 = lines.n_second[:L][line_of_point]
        order = np.where(
            k < n2, lines.second[:L][line_of_point] + n2 - 1 - k, lines.first[:L][line_of_point] + (k - n2)
        )
        fam_of_point = lines.family[:L][line_of_point]
        points = np.empty((len(order), 2))
        arc = np.empty(len(order))
        metric = np.empty((len(order), 3)) if with_metric else None
        for f in (0, 1):
            sel = fam_of_point == f
            points[sel] = self.stores[f].tree.item_xy[order[sel]]
            arc[sel] = self.stores[f].item_arc[order[sel]]
            if with_metric:
                metric[sel] = self.stores[f].item_m[order[sel]]
        if L:
            arc -= arc[offsets[:-1]][line_of_point]
        out = (
            points,
            offsets,
            lines.family[:L].astype(np.int8),
            lines.stops[:L].astype(np.int8),
            lines.origin[:L].astype(np.int8),
            arc,
        )
        return out + (metric,) if with_metric else out


def limit_value(name, value=None):
    """``value`` (a user's limit) or the default of :data:`LIMITS`; ParameterError if not > 0."""
    v = LIMITS[name] if value is None else value
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"--{name.replace('_', '-')} must be a number, got {value!r}") from None
    if not v > 0:
        raise ParameterError(f"--{name.replace('_', '-')} must be > 0, got {value!r}")
    return v


def check_cells(field, max_cells=None, max_step=None):
    """Refuse, before any work, a field whose pseudo-mesh would take too long to trace.

    The work is estimated as the metric area of the domain, ∫√det M ≈ the number of unit cells
    (:meth:`MetricField.unit_cells`), times max(1, 0.25 / max_step) when the steps are shorter
    than the default. Raises :class:`ParameterError` giving the estimate and the options that
    change it; returns the number of cells.
    """
    limit = limit_value("max_cells", max_cells)
    cells = float(field.unit_cells())
    step = DEFAULTS["max_step"] if max_step is None else float(max_step)
    factor = max(1.0, DEFAULTS["max_step"] / step)
    work = max(cells, 1.0) * factor
    if work <= limit:
        return cells
    name = getattr(field, "name", "metric")
    if not cells * 1.0 <= limit:
        s = float(getattr(field, "size_scale", 1.0))
        hint = ""
        if np.isfinite(cells) and cells > 0:
            hint = f" (--size-scale {s * math.sqrt(cells / limit):.3g} would give about {limit:.0f})"
        raise ParameterError(
            f"{name}: the metric asks for about {cells:.3g} unit cells (∫√det M over the domain, at size scale "
            f"{s:g}); the limit is {limit:.0f} (about a minute of tracing). Sizes too small for the domain? "
            f"A larger --size-scale S divides the count by S²{hint}; or raise the limit with --max-cells N"
        )
    raise ParameterError(
        f"{name}: --max-step {step:g} takes about {factor:.3g} times the steps of the default "
        f"{DEFAULTS['max_step']:g}: about {work:.3g} cell-equivalents of work for {cells:.3g} unit cells; the limit "
        f"is {limit:.0f}. Use a larger --max-step, or raise the limit with --max-cells N"
    )


def _family_rows(rows, fam):
    """The rows of ``rows`` (x, y, family, dx, dy) that family ``fam``'s run traces: its own, and
    for the major family also those of no valid family (rejected there as outside)."""
    f = rows[:, 2]
    sel = (f == 1) if fam == 1 else (f != 1)
    return np.ascontiguousarray(rows[sel])


class _FamilyRun:
    """The saturation of one family: its separatrix half-lines, then probe rounds (the far
    probes become seeds, Algorithm 1 runs until the heap is empty) until no probe is far from
    the family's lines. ``phase_ends``: the family's line count after each phase (separatrices,
    then each round that traced), for the output's order."""

    def __init__(self, sat, family, seed_rows, probe_source, p, source):
        self.sat, self.family, self.seed_rows, self.source = sat, family, seed_rows, source
        self.probe_source, self.p = probe_source, p  # :class:`_Helper` or :class:`_Done` of spread_probes
        self.probes = self.probe_tensors = self.state = None  # from the probe source, at the first round
        self.phase_ends = []
        self.rounds = 0
        self.seconds_seed_lines = self.seconds_probe_wait = self.seconds_crossing_check = 0.0
        self.part, self.n_cut = None, 0

    def __call__(self, tick):
        sat, fam, p = self.sat, self.family, self.p
        t0 = time.perf_counter()
        if len(self.seed_rows):
            sat.run_seed_lines(self.seed_rows, tick)
        self.seconds_seed_lines = time.perf_counter() - t0
        self.phase_ends.append(sat.n_lines)
        t0 = time.perf_counter()
        self.probes, self.probe_tensors, _ = self.probe_source.value()  # shared by both runs, read only
        self.state = np.zeros(len(self.probes), np.int8)  # this family's
        self.seconds_probe_wait = time.perf_counter() - t0
        cos_par = math.cos(math.radians(p["parallel_angle"]))
        for rnd in range(max(1, p["max_probe_rounds"])):
            self.rounds = rnd + 1
            update_probes(
                sat.stores[fam],
                self.probes,
                self.probe_tensors,
                fam,
                self.state,
                p["max_step"],
                cos_par,
                p["min_anisotropy"],
                p["probe_cover"],
                1 if rnd == 0 else len(self.probes),
            )
            far = self.state == PROBE_UNKNOWN
            if rnd == 0:
                # start from one probe (the seed's permutation chooses it): pushed all at once,
                # the probes that the lines grown from it cover would each be popped and
                # rejected (31k of the peer problem's 35k pops after its 16 separatrices, which
                # seed no neighbours); the probes after it are classified by the next round
                far &= np.cumsum(far) <= 1
            idx = np.flatnonzero(far)
            if not len(idx):
                break
            self.state[idx] = PROBE_PUSHED
            sat.push(self.probes[idx], np.full(len(idx), fam), np.full(len(idx), 0.5), self.probe_tensors[idx])
            sat.run_heap(tick)
            self.phase_ends.append(sat.n_lines)
        self._assemble()

    def _assemble(self):
        """The family's polylines (``part``: the arrays of :meth:`_Saturation.to_pseudomesh`
        and the metric of ``source`` at the points), cut where they cross (``n_cut``
        crossings). The check is per family, so it runs here, in the family's thread, and so
        does the metric: the tracer's own at its points, unless the field traced is not the
        source (filled isotropic regions) or a cut made new points; then located again."""
        from .crossings import cut_family_crossings

        t0 = time.perf_counter()
        # safety net of the no-crossing rule (issue 15 §3): cut what the tracer's step test missed
        *arrays, item_metric = self.sat.to_pseudomesh(with_metric=True)
        *part, self.n_cut = cut_family_crossings(*arrays, self.sat.field.bbox, STOP_PROXIMITY)
        if self.n_cut == 0 and self.sat.field is self.source:
            metric = item_metric
            offsets = part[1]
            if len(offsets) > 1:  # a line's end on the boundary keeps the metric of a step inside
                ends = np.concatenate([offsets[:-1], offsets[1:] - 1])
                metric[ends] = self.source.metric(part[0][ends])
        else:
            metric = self.source.metric(part[0]) if len(part[0]) else np.zeros((0, 3))
        self.part = tuple(part) + (metric,)
        self.seconds_crossing_check = time.perf_counter() - t0


class _Stopped(Exception):
    """Raised by the helper thread's tick: the main thread asked it to stop."""


def _family_threads(threads):
    """Threads for the two families: ``threads`` if given (1 or 2), else 2 when this process may
    run on two cores or more."""
    if threads is None:
        from .warmup import _cpus  # the engine's one count of the cores this process may use

        return 2 if _cpus() >= 2 else 1
    if threads not in (1, 2):
        raise ParameterError(f"threads must be 1 or 2 (one per family), got {threads!r}")
    return threads


def _run_families(runs, tick, threads):
    """Run the two :class:`_FamilyRun` s: one after the other, or the minor one in a helper
    thread while this one runs the major one. Only this thread calls ``tick`` (progress and
    cancellation: also while it waits for the helper); when it raises, or anything here does,
    the helper stops after its batch of lines and the exception goes on. The helper's own
    exception is raised here."""
    if threads == 1:
        for run in runs:
            run(tick)
        return
    stop = threading.Event()
    errors = []

    def helper_tick(phase="tracing"):
        if stop.is_set():
            raise _Stopped

    def work():
        try:
            runs[1](helper_tick)
        except _Stopped:
            pass
        except BaseException as e:  # noqa: BLE001 - handed to the main thread
            errors.append(e)

    helper = threading.Thread(target=work, name="pseudomesh-minor-family", daemon=True)
    helper.start()
    try:
        runs[0](tick)
        while helper.is_alive():
            helper.join(0.05)
            tick()
    except BaseException:
        stop.set()
        helper.join()
        raise
    if errors:
        raise errors[0]


def _merged_lines(runs):
    """The two families' lines (each run's ``part``) as one set of arrays (points, offsets,
    family, stops, origin, arc, metric), phase by phase, major lines before minor ones in each
    phase."""
    parts = [run.part for run in runs]
    base = np.cumsum([0] + [len(part[2]) for part in parts])
    order = []
    for k in range(max(len(run.phase_ends) for run in runs)):
        for f, run in enumerate(runs):
            ends = run.phase_ends
            if k < len(ends):
                order.append(base[f] + np.arange(ends[k - 1] if k else 0, ends[k]))
    order = np.concatenate(order).astype(np.int64)
    points = np.concatenate([part[0] for part in parts])
    offsets = np.concatenate([parts[0][1][:-1], parts[1][1] + parts[0][1][-1]])
    family, stops, origin = (np.concatenate([part[i] for part in parts]) for i in (2, 3, 4))
    arc = np.concatenate([part[5] for part in parts])
    metric = np.concatenate([part[6] for part in parts])
    sizes = np.diff(offsets)[order]
    new_offsets = np.zeros(len(order) + 1, np.int64)
    np.cumsum(sizes, out=new_offsets[1:])
    take = np.repeat(offsets[:-1][order] - new_offsets[:-1], sizes) + np.arange(new_offsets[-1])
    return points[take], new_offsets, family[order], stops[order], origin[order], arc[take], metric[take]


def trace(field, progress=None, cancel=None, seed_lines=None, preset="default", max_cells=None, threads=None, **params):
    """Saturate the domain of ``field`` with tensor lines of both families.

    Parameters (metric units unless noted; defaults in :data:`DEFAULTS`, ``preset="paper"``
    for the paper's d_p = 1/√2, d_s = √2): seed, theta_p (deg), d_p, d_s, d_accept, midgap,
    min_anisotropy, max_step, rk_tol, max_length, max_points, turn_angle (deg), parallel_angle
    (deg), self_exclusion, seed_stride, min_line_length, probe_spacing, max_probe_rounds,
    separatrices, cancel_distance (a wedge and a trisector closer than this are not seeded:
    lines one unit apart cannot show such a pair; 0 seeds every degenerate point, as the paper),
    isotropic ("fill": where the metric has isotropic regions, lines follow a cross field there,
    :mod:`engine.crossfield`, spaced by the metric; "blank": they stop, as in the paper).

    ``seed_lines``: optional (S, 5) rows (x, y, family, dx, dy): half-lines traced first from
    those points along those directions (separatrices). When None and ``separatrices`` is true,
    engine.topology supplies them and its arrays go into ``extras``.
    ``progress(fraction, message)`` is called between batches; ``cancel()`` returning True
    raises :class:`engine.errors.Cancelled` (also polled before the topology and the probes).

    ``max_cells``: refuse (:class:`ParameterError`) fields whose estimated work exceeds it
    (:func:`check_cells`; default ``LIMITS["max_cells"]``, ``math.inf`` for no limit).
    ``threads``: 2 traces the minor family in a second thread beside the major one, and computes
    the probes and a filled metric's cross field in helper threads beside the topology (the
    families wait for the probes only after their separatrices); 1 does everything in this
    thread, in turn. None (default) is 2 when the process may run on two cores or more. The
    output is the same.

    Returns a :class:`engine.pseudomesh.PseudoMesh`.
    """
    p = resolve_params(preset, **params)
    n_threads = _family_threads(threads)
    from .warmup import compile_tracer_in_parallel

    compile_tracer_in_parallel(field)  # on an empty numba cache only: the first run, on two cores
    cells = check_cells(field, max_cells, p["max_step"])
    if cancel is not None and cancel():
        raise Cancelled("tracing cancelled")
    t_start = time.perf_counter()
    timings = {}
    prm = _param_vector(p)
    extras = {}
    messages = []

    # Work that does not wait for what it does not need, with two threads: the probes do not
    # depend on the topology, nor the cross field of a filled metric; each is computed in a
    # helper beside it (the probes on the field traced: after the fill when the field is
    # filled), and the family runs wait for the probes only at their first probe round, after
    # their separatrices. One thread computes each in turn, as it is needed.
    helpers = []
    fill_guess = n_threads == 2 and _fill_expected(field, p)  # one thread starts nothing early
    early_cross = None
    if n_threads == 2 and fill_guess:
        from .crossfield import cross_field

        early_cross = _Helper("pseudomesh-cross-field", cross_field, field)
        helpers.append(early_cross)
    probe_source = _Helper("pseudomesh-probes", spread_probes, field, p) if n_threads == 2 and not fill_guess else None
    if probe_source is not None:
        helpers.append(probe_source)
    try:
        if seed_lines is None and p["separatrices"]:
            seed_lines, topo, topo_messages = _topology_seeds(field, p)
            extras.update(topo)
            messages.extend(topo_messages)
        timings["topology"] = time.perf_counter() - t_start
        if cancel is not None and cancel():
            raise Cancelled("tracing cancelled")
        source = field
        if p["isotropic"] == "fill":
            t0 = time.perf_counter()
            from .crossfield import fill_for_trace

            get_cross = early_cross.value if early_cross is not None else None
            field, fill_extras, fill_messages, fill_seeds = fill_for_trace(field, p, extras, get_cross)
            extras.update(fill_extras)
            messages.extend(fill_messages)
            if fill_seeds is not None and len(fill_seeds):
                seed_lines = (
                    fill_seeds
                    if seed_lines is None or not len(seed_lines)
                    else np.concatenate([np.asarray(seed_lines, np.float64).reshape(-1, 5), fill_seeds])
                )
            timings["cross_field"] = time.perf_counter() - t0
        if probe_source is not None and field is not source:
            probe_source.join()  # spread on the source field, which is not the one traced: wasted
            probe_source = None
        if probe_source is None:
            if n_threads == 2:
                probe_source = _Helper("pseudomesh-probes", spread_probes, field, p)
                helpers.append(probe_source)
            else:
                probe_source = _Done(spread_probes, field, p)
        sats = (_Saturation(field, prm, 0), _Saturation(field, prm, 1))  # one per family

        def tick(phase="tracing"):
            if cancel is not None and cancel():
                raise Cancelled("tracing cancelled")
            if progress is not None:
                spread = probe_source.peek()  # the expected length comes with the probes
                frac = min(0.99, sum(s.acc[0] for s in sats) / spread[2]) if spread is not None else 0.0
                progress(frac, f"{phase}: {sum(s.n_lines for s in sats)} lines")

        tick("starting")
        t0 = time.perf_counter()
        rows = _NO_SEED_LINES
        if seed_lines is not None and len(seed_lines):
            rows = np.ascontiguousarray(np.asarray(seed_lines, np.float64).reshape(-1, 5))
        runs = [_FamilyRun(sats[fam], fam, _family_rows(rows, fam), probe_source, p, source) for fam in (0, 1)]
        _run_families(runs, tick, n_threads)
    finally:
        for helper in helpers:
            helper.join()  # no helper outlives the trace, whatever happened
    probes = runs[0].probes
    timings["probes"] = probe_source.seconds
    run_wait = max(r.seconds_probe_wait for r in runs)  # the runs' wait at their first probe round
    # of the trace's wall time: the runs' wait, or (one thread) the probes spread before them
    timings["probes_wait"] = run_wait + (0.0 if isinstance(probe_source, _Helper) else probe_source.seconds)
    isotropic_share = float(np.mean(runs[0].state == PROBE_SKIP)) if len(probes) else 1.0
    timings["separatrices"] = max(r.seconds_seed_lines for r in runs)
    timings["crossing_check"] = max(r.seconds_crossing_check for r in runs)  # cut per family, in its thread
    timings["saturation"] = time.perf_counter() - t0 - timings["separatrices"] - timings["crossing_check"] - run_wait
    timings["probe_rounds"] = max(r.rounds for r in runs)
    acc = sats[0].acc + sats[1].acc
    timings["seeds_popped"] = int(acc[1])
    timings["seeds_rejected"] = {name: int(acc[ACC_REJECTED + k]) for k, name in SEED_REJECTIONS.items()}

    t0 = time.perf_counter()
    points, offsets, family, stops, origin, arc, m = _merged_lines(runs)
    timings["crossings_cut"] = sum(r.n_cut for r in runs)
    aniso, sizes = anisotropy_and_sizes(m)
    timings["assemble"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - t_start
    if len(family) == 0:
        if len(probes) == 0:
            messages.append(
                "no tensor line could be traced: no probe fell inside the domain (it is too thin or too "
                "small next to its bounding box, or the sizes are much larger than the domain)"
            )
        elif isotropic_share >= 0.5:
            messages.append(
                f"no tensor line could be traced: the metric is isotropic (anisotropy "
                f"(λ1-λ2)/(λ1+λ2) < {p['min_anisotropy']:g}) on {100 * isotropic_share:.0f}% of the domain; "
                "make it slightly anisotropic (e.g. eq12 with --eps) or smooth it, or lower --min-anisotropy"
            )
        elif not cells >= 10.0:
            messages.append(
                f"no tensor line could be traced: the domain holds only about {cells:.3g} unit cells "
                f"(∫√det M), so every line is shorter than --min-line-length {p['min_line_length']:g}: the "
                "sizes are larger than the domain; use a smaller --size-scale"
            )
        else:
            messages.append(
                f"no tensor line could be traced, though the metric is anisotropic on "
                f"{100 * (1 - isotropic_share):.0f}% of the domain (about {cells:.3g} unit cells)"
            )
    if progress is not None:
        progress(1.0, f"done: {len(family)} lines, {len(points)} points")
    params_out = {k: (float(v) if isinstance(v, (np.floating,)) else v) for k, v in p.items()}
    return PseudoMesh(
        points,
        offsets,
        family,
        field.bbox,
        stop_reason=stops,
        line_origin=origin,
        anisotropy=aniso,
        sizes=sizes,
        arclength=arc,
        params=params_out,
        timings=timings,
        source=source.describe(),
        extras=extras,
        messages=messages,
    )


def spread_probes(field, p):
    """The probes of a trace (:func:`metric_probes` with ``probe_spacing`` and ``seed``, in the
    order of the seed's permutation): (xy (n, 2), metric (n, 3) there, metric length the trace
    is expected to draw, 2 × the probes' metric area: for the progress fraction)."""
    probes = metric_probes(field.data, np.asarray(field.bbox, np.float64), p["probe_spacing"], p["seed"])
    rng = np.random.default_rng(p["seed"])
    perm = rng.permutation(len(probes))
    probes = probes[perm]
    tensors = np.ascontiguousarray(probes[:, 3:6])  # the metric at the probes (a probe round locates no point)
    expected = max(2.0 * float(probes[:, 2].sum()), 1e-9)
    return np.ascontiguousarray(probes[:, :2]), tensors, expected


def _fill_expected(field, p):
    """Whether the trace is likely to fill isotropic regions (a guess before the topology, which
    decides; with two threads, a filled metric's cross field is computed beside the topology,
    and an unfilled one's probes: the early probes are spread on the source field and wasted if
    it is filled, the early cross field is wasted if it is not).

    Yes with ``isotropic="fill"`` when the cells whose every node is isotropic (anisotropy below
    ``min_anisotropy``) make the fill's own FILL_MIN_SHARE of the area: the triangles of a P1
    field's mesh (by area), the cells of a grid field, or of a 33 × 33 lattice over an analytic
    field's box. That is nearly the topology's area share of the isotropic region, which clips
    the cells across its border (the shared CFD metrics: 78.4, 93.3 and 93.9 % against 78.4,
    93.4 and 93.9 %; the portrait: 17.4 against 17.4 %), while a few isotropic nodes on a
    degenerate curve (eq13 sampled on a grid: a node share of 8 %) make no cell. A wrong guess
    costs the early work, or its gain, never the output."""
    if p["isotropic"] != "fill":
        return False
    from .crossfield import FILL_MIN_SHARE

    tau = p["min_anisotropy"]
    if isinstance(field, P1Field):
        tri, v = field.triangles, field.vertices
        area = np.abs(np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]]))
        whole = _isotropic(field.tensors, tau)[tri].all(axis=1)
        return bool(area[whole].sum() >= FILL_MIN_SHARE * area.sum())
    if isinstance(field, GridField):
        ny, nx = field.tensors.shape[:2]
        node = _isotropic(field.tensors, tau).reshape(ny, nx)
    else:
        x0, y0, x1, y1 = (float(c) for c in field.bbox)
        u = np.linspace(0.0, 1.0, 33)
        gx, gy = np.meshgrid(x0 + u * (x1 - x0), y0 + u * (y1 - y0))
        node = _isotropic(field.metric(np.stack([gx.ravel(), gy.ravel()], axis=1)), tau).reshape(33, 33)
    whole = node[:-1, :-1] & node[1:, :-1] & node[:-1, 1:] & node[1:, 1:]
    return bool(np.mean(whole) >= FILL_MIN_SHARE)


def _isotropic(tensors, tau):
    """Per row (m11, m12, m22): anisotropy below ``tau`` (NaN rows, outside a domain: no)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return anisotropy(np.reshape(tensors, (-1, 3))) < tau


class _Helper:
    """``fn(*args)`` in a helper thread named ``name`` (its kernels release the GIL), started
    at once. :meth:`value` waits for the result and raises what ``fn`` raised; :meth:`peek` is
    the result if it is there (None otherwise); ``seconds``: how long ``fn`` took."""

    def __init__(self, name, fn, *args):
        self._out, self._error, self.seconds = None, None, 0.0
        self._thread = threading.Thread(target=self._work, args=(fn, args), name=name, daemon=True)
        self._thread.start()

    def _work(self, fn, args):
        t0 = time.perf_counter()
        try:
            self._out = fn(*args)
        except BaseException as e:  # noqa: BLE001 - handed to the caller of value()
            self._error = e
        self.seconds = time.perf_counter() - t0

    def join(self):
        self._thread.join()

    def value(self):
        self._thread.join()
        if self._error is not None:
            raise self._error
        return self._out

    def peek(self):
        return None if self._thread.is_alive() else self._out


class _Done:
    """:class:`_Helper`'s interface for ``fn(*args)`` computed here and now (one thread)."""

    def __init__(self, fn, *args):
        t0 = time.perf_counter()
        self._out = fn(*args)
        self.seconds = time.perf_counter() - t0

    def join(self):
        pass

    def value(self):
        return self._out

    def peek(self):
        return self._out


def _topology_seeds(field, p):
    """Separatrix seeds, topology arrays and messages from engine.topology (imported here, not at
    the top: ``separatrices=False`` runs do not need it; a broken module fails loudly)."""
    from . import topology

    seeds, topo = topology.separatrix_seeds(
        field, min_anisotropy=p["min_anisotropy"], cancel_distance=p["cancel_distance"]
    )
    msgs = []
    if p.get("isotropic") != "fill":  # fill: engine.crossfield says it
        m = topology.isotropy_message(topo)
        if m:
            msgs.append(m)
    return seeds, dict(topo), msgs
