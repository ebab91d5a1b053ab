"""The engine's one binary heap: a max-heap of (priority, node, parent) on three flat arrays.

It pops items by priority, largest first. Ties: with ``ties_by_node`` (:data:`TIES_BY_NODE`)
equal priorities pop by node number, smallest first, so the pop order is fully determined by
the items; without (:data:`TIES_ANY`) they pop in an order that depends on the push sequence
(deterministic too). Callers own the arrays (``hq`` float64, ``hn``, ``hp`` int64) and the
size; room is theirs to check.

Users: traversals in "most reliable first" (Prim) order over a graph — the orientation of the
tensor surfaces' eigenvector families (engine.surfaces.orientation) and the sign choice of the
cross field's line field (engine.crossfield), where ``parent`` is the node an item was reached
from — and the tracer's seed heap (engine.placement.SeedHeap): priority −|d − 1|, node = the
seed's push number (ties pop first-pushed first), parent unused.
"""

import numpy as np

from ._jit import njit_borrowing, njit_inline

# typed, so that every caller shares one compiled copy (a bare True/False literal would not)
TIES_BY_NODE = np.bool_(True)
TIES_ANY = np.bool_(False)


@njit_inline
def _before(hq, hn, i, j, ties_by_node):
    """Does item i pop before item j (a larger priority; or, ``ties_by_node``, equal and a
    smaller node)?"""
    return hq[i] > hq[j] or (ties_by_node and hq[i] == hq[j] and hn[i] < hn[j])


@njit_inline
def _swap(hq, hn, hp, i, j):
    hq[i], hq[j] = hq[j], hq[i]
    hn[i], hn[j] = hn[j], hn[i]
    hp[i], hp[j] = hp[j], hp[i]


@njit_borrowing
def heap_push(hq, hn, hp, size, q, node, parent, ties_by_node):
    """Insert (q, node, parent) into the heap of ``size`` items (room is the caller's);
    returns the new size."""
    i = size
    hq[i] = q
    hn[i] = node
    hp[i] = parent
    while i > 0:
        up = (i - 1) // 2
        if not _before(hq, hn, i, up, ties_by_node):
            break
        _swap(hq, hn, hp, up, i)
        i = up
    return size + 1


@njit_borrowing
def heap_pop(hq, hn, hp, size, ties_by_node):
    """Remove the first item (largest priority): (node, parent, new size). ``size`` must be > 0."""
    node, parent = hn[0], hp[0]
    size -= 1
    hq[0], hn[0], hp[0] = hq[size], hn[size], hp[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        c = left
        if left + 1 < size and _before(hq, hn, left + 1, left, ties_by_node):
            c = left + 1
        if not _before(hq, hn, c, i, ties_by_node):
            break
        _swap(hq, hn, hp, c, i)
        i = c
    return node, parent, size
