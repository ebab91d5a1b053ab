"""A binary max-heap of (priority, node, parent) on three flat arrays, for traversals in
"most reliable first" (Prim) order over a graph: the orientation of the tensor surfaces'
eigenvector families (engine.surfaces.orientation) and the sign choice of the cross field's line
field (engine.crossfield). Callers own the arrays (``hq`` float64, ``hn``, ``hp`` int64) and the
size; ties pop in no particular but deterministic order.

(The tracer's seed heap, engine.placement, is a min-heap on (key, push order) with positions:
another record, kept apart.)
"""

from ._jit import njit_inner


@njit_inner
def heap_push(hq, hn, hp, size, q, node, parent):
    """Insert (q, node, parent) into the heap of ``size`` items (room is the caller's);
    returns the new size."""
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
def heap_pop(hq, hn, hp, size):
    """Remove the item of largest priority: (node, parent, new size). ``size`` must be > 0."""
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
