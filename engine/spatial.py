"""The engine's one spatial index: an adaptive point quadtree on flat arrays.

Leaves split when they hold more than ``LEAF_CAPACITY`` items, so the tree follows the local
density of points; it stays fast when target sizes vary by 10³ or more across the domain (a
single uniform bucket grid does not). All coordinates are Euclidean.

The tree is a :class:`Quadtree`, a namedtuple of arrays (numba-friendly)::

    (node_box   float64 (Nc, 3)  x0, y0, side of each square node,
     node_child int64   (Nc,)    index of the first of 4 children, -1 for a leaf,
     node_head  int64   (Nc,)    first item of a leaf's linked list, -1 if empty,
     node_count int64   (Nc,)    number of items in a leaf,
     item_xy    float64 (Ic, 2)  item positions,
     item_next  int64   (Ic,)    next item in the same leaf, -1 at the end,
     counts     int64   (2,)     [nodes used, items used],
     stack      int64   (QUERY_STACK,)  scratch of the depth-first traversals)

The queries traverse with the tree's own ``stack`` instead of allocating one per call (an
allocation, and the reference counting that comes with it, cost more than a short query): so
one tree answers one query at a time, and a tree is never queried from two threads at once
(each trace owns its trees; a field's vertex index, which threads share, is searched through
:func:`nearest_in`, which allocates its own).

Children of a node are numbered 0 = (low x, low y), 1 = (high x, low y), 2 = (low x, high y),
3 = (high x, high y). Item ids are insertion order (0, 1, 2, ...), so callers keep per-item data
in their own arrays indexed by item id.

Interface: :func:`qt_insert`, :func:`qt_query_box` (collect ids in a box), :func:`qt_query_ellipse`
(ids within a metric distance), :func:`qt_nearest`; :func:`node_extents` and
:func:`leaves_meeting` for items with an extent (segments indexed by their midpoints), and
:func:`leaf_order` to lay their data out leaf by leaf; :func:`query_box_into` and
:func:`query_ellipse_into` grow a too-small buffer and ask again (callers keep the returned one).
:class:`SpatialIndex` is the Python wrapper that grows the arrays.
"""

from collections import namedtuple

import numpy as np

from ._jit import borrowed, njit, njit_borrowing, njit_inline, njit_inner

Quadtree = namedtuple("Quadtree", "node_box node_child node_head node_count item_xy item_next counts stack")

LEAF_CAPACITY = 12
MAX_DEPTH = 48
QUERY_STACK = 4 * MAX_DEPTH + 8  # nodes a traversal's stack holds (depth-first, 4 children per level)
ROOT_NODE = np.int64(0)  # the root node; typed, so that helpers called with it compile once
_NO_NODE_COUNT = np.zeros(0, np.int64)  # stands in for node_count where a query reads none


def new_tree(bbox, item_capacity=1024, node_capacity=None):
    """Empty tree whose root square covers ``bbox`` (xmin, ymin, xmax, ymax) with a margin."""
    xmin, ymin, xmax, ymax = (float(v) for v in bbox)
    side = max(xmax - xmin, ymax - ymin)
    if not np.isfinite(side) or side <= 0.0:
        side = 1.0
    margin = 0.01 * side
    side += 2.0 * margin
    if node_capacity is None:
        node_capacity = max(64, item_capacity // 2)
    node_box = np.zeros((node_capacity, 3))
    node_box[0] = (xmin - margin, ymin - margin, side)
    node_child = np.full(node_capacity, -1, np.int64)
    node_head = np.full(node_capacity, -1, np.int64)
    node_count = np.zeros(node_capacity, np.int64)
    item_xy = np.zeros((item_capacity, 2))
    item_next = np.full(item_capacity, -1, np.int64)
    counts = np.array([1, 0], np.int64)
    stack = np.empty(QUERY_STACK, np.int64)
    return Quadtree(node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack)


def grow_tree(tree, min_free_items, min_free_nodes):
    """Return ``tree`` itself, or a copy with larger arrays if fewer free slots remain."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    n_nodes, n_items = int(counts[0]), int(counts[1])
    item_cap, node_cap = len(item_xy), len(node_box)
    if item_cap - n_items >= min_free_items and node_cap - n_nodes >= min_free_nodes:
        return tree
    new_items = max(item_cap, 2 * item_cap, n_items + 2 * min_free_items)
    new_nodes = max(node_cap, 2 * node_cap, n_nodes + 2 * min_free_nodes)
    nb = np.zeros((new_nodes, 3))
    nb[:node_cap] = node_box
    nc = np.full(new_nodes, -1, np.int64)
    nc[:node_cap] = node_child
    nh = np.full(new_nodes, -1, np.int64)
    nh[:node_cap] = node_head
    nn = np.zeros(new_nodes, np.int64)
    nn[:node_cap] = node_count
    ixy = np.zeros((new_items, 2))
    ixy[:item_cap] = item_xy
    inx = np.full(new_items, -1, np.int64)
    inx[:item_cap] = item_next
    return Quadtree(nb, nc, nh, nn, ixy, inx, counts, stack)


@njit_inline
def _child_of(node_box, node, x, y):
    """Index (0..3) of the child quadrant of ``node`` that contains (x, y)."""
    half = 0.5 * node_box[node, 2]
    q = 0
    if x >= node_box[node, 0] + half:
        q += 1
    if y >= node_box[node, 1] + half:
        q += 2
    return q


@njit_borrowing
def _split(tree, node):
    """Split a full leaf into 4 children (if node slots remain); returns True if split."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    first = counts[0]
    if first + 4 > len(node_box):
        return False
    counts[0] = first + 4
    half = 0.5 * node_box[node, 2]
    for q in range(4):
        c = first + q
        node_box[c, 0] = node_box[node, 0] + half * (q & 1)
        node_box[c, 1] = node_box[node, 1] + half * (q >> 1)
        node_box[c, 2] = half
        node_child[c] = -1
        node_head[c] = -1
        node_count[c] = 0
    it = node_head[node]
    while it >= 0:
        nxt = item_next[it]
        c = first + _child_of(node_box, node, item_xy[it, 0], item_xy[it, 1])
        item_next[it] = node_head[c]
        node_head[c] = it
        node_count[c] += 1
        it = nxt
    node_child[node] = first
    node_head[node] = -1
    node_count[node] = 0
    return True


@njit_inline
def qt_insert(tree, x, y):
    """Insert point (x, y); returns its item id, or -1 if the item arrays are full."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    item = counts[1]
    if item >= len(item_xy):
        return -1
    counts[1] = item + 1
    item_xy[item, 0] = x
    item_xy[item, 1] = y
    node = ROOT_NODE
    depth = 0
    while node_child[node] >= 0:
        node = node_child[node] + _child_of(node_box, node, x, y)
        depth += 1
    item_next[item] = node_head[node]
    node_head[node] = item
    node_count[node] += 1
    while node_count[node] > LEAF_CAPACITY and depth < MAX_DEPTH:
        if not _split(tree, node):
            break
        # the new item may still sit in an over-full child (clustered points): split again
        node = node_child[node] + _child_of(node_box, node, x, y)
        depth += 1
    return item


@njit_inline
def qt_query_box(tree, x0, y0, x1, y1, out):
    """Write ids of items inside [x0, x1] × [y0, y1] to ``out``; returns how many there are.

    If the return value exceeds ``len(out)``, only the first ``len(out)`` were written: call
    again with a larger buffer.
    """
    return _collect(tree, x0, y0, x1, y1, False, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, out)


@njit_inner
def _box_metric_dist2(m11, m12, m22, px, py, bx, by, bs):
    """Squared metric distance (metric M) from p to the square [bx, bx+bs] × [by, by+bs].

    0 if p is inside; otherwise the minimum over the edges facing p (those whose line has p on
    its outer side: the nearest point of a convex polygon, in any norm, is on an edge seen from
    p, since the segment to it meets the polygon nowhere else) of the quadratic (w)ᵀ M (w),
    w = edge point − p (a 1-D quadratic per edge, minimised and clamped).
    """
    left, right = px < bx, px > bx + bs
    below, above = py < by, py > by + bs
    if not (left or right or below or above):
        return 0.0
    best = np.inf
    for e in range(4):
        if e == 0:
            if not below:
                continue
            ax, ay, ux, uy = bx, by, bs, 0.0
        elif e == 1:
            if not above:
                continue
            ax, ay, ux, uy = bx, by + bs, bs, 0.0
        elif e == 2:
            if not left:
                continue
            ax, ay, ux, uy = bx, by, 0.0, bs
        else:
            if not right:
                continue
            ax, ay, ux, uy = bx + bs, by, 0.0, bs
        wx, wy = ax - px, ay - py
        uu = m11 * ux * ux + 2.0 * m12 * ux * uy + m22 * uy * uy
        uw = m11 * ux * wx + m12 * (ux * wy + uy * wx) + m22 * uy * wy
        s = -uw / uu if uu > 0.0 else 0.0
        s = min(max(s, 0.0), 1.0)
        wx += s * ux
        wy += s * uy
        d2 = m11 * wx * wx + 2.0 * m12 * wx * wy + m22 * wy * wy
        if d2 < best:
            best = d2
    return best


@njit_inline
def qt_query_ellipse(tree, px, py, m11, m12, m22, r, out):
    """Write ids of items within metric distance ``r`` of p (constant metric M) to ``out``.

    The metric ball is an ellipse, long where the metric is anisotropic; the search visits only
    nodes the ellipse meets, so its cost does not grow with the anisotropy as a bounding square's
    would. Returns how many items there are (see :func:`qt_query_box` for a too-small ``out``).
    """
    det = m11 * m22 - m12 * m12
    if not (det > 0.0):
        return 0
    hx = r * np.sqrt(m22 / det)  # half-widths of the ellipse's bounding box: r·√(M⁻¹)ii
    hy = r * np.sqrt(m11 / det)
    return _collect(tree, px - hx, py - hy, px + hx, py + hy, True, px, py, m11, m12, m22, r * r, out)


@njit_borrowing
def _collect(tree, x0, y0, x1, y1, in_ball, px, py, m11, m12, m22, r2, out):
    """The one quadtree traversal of the queries: ids of the items in [x0, x1] × [y0, y1] and,
    if ``in_ball``, within squared metric distance ``r2`` of p (metric M; nodes the ball misses
    are skipped). Writes at most ``len(out)`` ids; returns how many there are."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    n = 0
    if counts[1] == 0:
        return 0
    stack[0] = 0
    top = 1
    cap = len(out)
    while top > 0:
        top -= 1
        node = stack[top]
        bx, by, bs = node_box[node, 0], node_box[node, 1], node_box[node, 2]
        if bx > x1 or by > y1 or bx + bs < x0 or by + bs < y0:
            continue
        if in_ball and _box_metric_dist2(m11, m12, m22, px, py, bx, by, bs) > r2:
            continue
        c = node_child[node]
        if c >= 0:
            for q in range(4):
                stack[top] = c + q
                top += 1
            continue
        it = node_head[node]
        while it >= 0:
            qx = item_xy[it, 0]
            qy = item_xy[it, 1]
            if in_ball:
                wx, wy = qx - px, qy - py
                keep = m11 * wx * wx + 2.0 * m12 * wx * wy + m22 * wy * wy <= r2
            else:
                keep = qx >= x0 and qx <= x1 and qy >= y0 and qy <= y1
            if keep:
                if n < cap:
                    out[n] = it
                n += 1
            it = item_next[it]
    return n


@njit_inline
def query_box_into(tree, x0, y0, x1, y1, buf):
    """(count, buffer): :func:`qt_query_box` into ``buf``, which is replaced by one twice the
    count when it is too small (the one grow-and-ask-again of the engine's box queries)."""
    n = qt_query_box(tree, x0, y0, x1, y1, buf)
    if n > buf.shape[0]:
        buf = np.empty(2 * n, np.int64)
        n = qt_query_box(tree, x0, y0, x1, y1, buf)
    return n, buf


@njit_inline
def query_ellipse_into(tree, px, py, m11, m12, m22, r, buf):
    """(count, buffer): :func:`qt_query_ellipse` into ``buf``, grown as :func:`query_box_into`."""
    n = qt_query_ellipse(tree, px, py, m11, m12, m22, r, buf)
    if n > buf.shape[0]:
        buf = np.empty(2 * n, np.int64)
        n = qt_query_ellipse(tree, px, py, m11, m12, m22, r, buf)
    return n, buf


@njit_inline
def qt_query_ellipse_leaves(tree, top, px, py, m11, m12, m22, r, out):
    """:func:`qt_query_ellipse` in pieces, for callers that may stop early (``any hit?``).

    Start with ``top = -1``; each call goes on with the depth-first traversal (on the tree's
    ``stack``: no other query of the tree may run between the pieces) until it has written the
    items of at least one leaf met by the metric ball of radius ``r`` about p (only items inside
    the ball), or the traversal is over.
    Children are visited nearest first (the one holding p), so early hits come early. Returns
    (number of items written, new top); ``top == 0`` after the last piece. Items beyond
    ``len(out)`` are counted but not written, as in :func:`qt_query_box`.
    """
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    n = 0
    if counts[1] == 0:
        return 0, 0
    det = m11 * m22 - m12 * m12
    if not (det > 0.0):
        return 0, 0
    if top < 0:
        stack[0] = 0  # the root
        top = 1
    r2 = r * r
    hx = r * np.sqrt(m22 / det)
    hy = r * np.sqrt(m11 / det)
    x0, y0, x1, y1 = px - hx, py - hy, px + hx, py + hy
    cap = len(out)
    while top > 0 and n == 0:
        top -= 1
        node = stack[top]
        bx, by, bs = node_box[node, 0], node_box[node, 1], node_box[node, 2]
        if bx > x1 or by > y1 or bx + bs < x0 or by + bs < y0:
            continue
        if _box_metric_dist2(m11, m12, m22, px, py, bx, by, bs) > r2:
            continue
        c = node_child[node]
        if c >= 0:
            near = (
                _child_of(node_box, node, px, py) if (px >= bx and py >= by and px <= bx + bs and py <= by + bs) else 0
            )
            for q in range(4):
                if q != near:
                    stack[top] = c + q
                    top += 1
            stack[top] = c + near  # popped first
            top += 1
            continue
        it = node_head[node]
        while it >= 0:
            wx, wy = item_xy[it, 0] - px, item_xy[it, 1] - py
            if m11 * wx * wx + 2.0 * m12 * wx * wy + m22 * wy * wy <= r2:
                if n < cap:
                    out[n] = it
                n += 1
            it = item_next[it]
    return n, top


@njit_inner
def nearest_in(node_box, node_child, node_head, item_xy, item_next, counts, x, y):
    """:func:`qt_nearest` on the tree's arrays passed one by one (cheap to call per step)."""
    if counts[1] == 0:
        return -1
    # the query reads no leaf counts (it walks the leaves' item lists): node_count is not
    # passed in, and an empty array stands in its slot
    tree = Quadtree(
        node_box, node_child, node_head, _NO_NODE_COUNT, item_xy, item_next, counts, np.empty(QUERY_STACK, np.int64)
    )
    node = ROOT_NODE
    while node_child[node] >= 0:
        node = node_child[node] + _child_of(node_box, node, x, y)
    r = node_box[node, 2]
    buf = np.empty(64, np.int64)
    root_side = node_box[0, 2]
    while True:
        n, buf = query_box_into(tree, x - r, y - r, x + r, y + r, buf)
        best = -1
        best_d2 = np.inf
        for k in range(n):
            it = buf[k]
            dx = item_xy[it, 0] - x
            dy = item_xy[it, 1] - y
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best_d2 = d2
                best = it
        # the box of half-side r contains the disc of radius r: the best inside it is exact
        if best >= 0 and best_d2 <= r * r:
            return best
        if r > 4.0 * root_side:
            return best
        r *= 2.0


@njit
def qt_nearest(tree, x, y):
    """Id of the item nearest to (x, y) in Euclidean distance, or -1 if the tree is empty."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    return nearest_in(node_box, node_child, node_head, item_xy, item_next, counts, x, y)


@njit
def node_extents(tree, item_box):
    """The union of the items' boxes below each node: (nodes used, 4) rows (x0, y0, x1, y1);
    (inf, inf, −inf, −inf) for an empty node. ``item_box`` (I, 4) by item id.

    With it a tree of points (e.g. segment midpoints) answers which *extended* items (segments,
    by their bounding boxes) may meet a box: :func:`leaves_meeting`. Children are allocated
    after their parent (a larger node index), so one pass from the last node to the root
    fills every node from its children."""
    node_box, node_child, node_head, node_count, item_xy, item_next, counts, stack = tree
    ext = np.empty((counts[0], 4))
    for node in range(counts[0] - 1, -1, -1):
        x0 = y0 = np.inf
        x1 = y1 = -np.inf
        c = node_child[node]
        if c >= 0:
            for q in range(4):
                x0, y0 = min(x0, ext[c + q, 0]), min(y0, ext[c + q, 1])
                x1, y1 = max(x1, ext[c + q, 2]), max(y1, ext[c + q, 3])
        else:
            it = node_head[node]
            while it >= 0:
                x0, y0 = min(x0, item_box[it, 0]), min(y0, item_box[it, 1])
                x1, y1 = max(x1, item_box[it, 2]), max(y1, item_box[it, 3])
                it = item_next[it]
        ext[node, 0], ext[node, 1], ext[node, 2], ext[node, 3] = x0, y0, x1, y1
    return ext


@njit_borrowing
def leaves_meeting(tree, ext, x0, y0, x1, y1, out):
    """How many leaves' extents (:func:`node_extents`) meet the closed box [x0, x1] × [y0, y1];
    the first ``len(out)`` of them are written to ``out`` (a buffer of the tree's node count
    never falls short). Nothing is allocated or reassigned in the traversal: an array variable
    reassigned inside a loop (a buffer grown on the spot) costs numba a reference count at
    every turn, twice the traversal's own time."""
    node_child, stack = tree.node_child, tree.stack
    n = 0
    if tree.counts[1] == 0:
        return 0
    cap = out.shape[0]
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if ext[node, 0] > x1 or ext[node, 1] > y1 or ext[node, 2] < x0 or ext[node, 3] < y0:
            continue
        c = node_child[node]
        if c >= 0:
            for q in range(4):
                stack[top] = c + q
                top += 1
            continue
        if n < cap:
            out[n] = node
        n += 1
    return n


@njit
def leaf_order(tree):
    """The items grouped by leaf, in CSR form: ``order`` (items used,) lists the item ids of
    node 0's leaf, then node 1's, ... and node k's items are ``order[start[k]:start[k + 1]]``
    (none for an inner node); ``start`` is (nodes used + 1,). Arrays that follow this order
    (one row per item) are read leaf by leaf from contiguous memory, not by chasing the linked
    lists across the item arrays (on 66k segments: most of a pair search's time was cache
    misses)."""
    n_nodes = tree.counts[0]
    start = np.zeros(n_nodes + 1, np.int64)
    order = np.empty(tree.counts[1], np.int64)
    n = 0
    for node in range(n_nodes):
        start[node] = n
        if tree.node_child[node] < 0:
            it = tree.node_head[node]
            while it >= 0:
                order[n] = it
                n += 1
                it = tree.item_next[it]
    start[n_nodes] = n
    return start, order[:n]


@njit
def _insert_many(tree, xy, ids_out):
    """Insert rows of ``xy``; returns how many were inserted before the item arrays filled.
    The tree is borrowed (engine._jit.borrowed: the caller grows it, never this kernel), so
    that the per-item call does not count its seven arrays' references (a third of the time
    of a 1M-point batch)."""
    tree = borrowed(tree)
    for k in range(xy.shape[0]):
        it = qt_insert(tree, xy[k, 0], xy[k, 1])
        if it < 0:
            return k
        ids_out[k] = it
    return xy.shape[0]


class SpatialIndex:
    """Python-side owner of a quadtree: grows its arrays, inserts batches, runs queries.

    >>> idx = SpatialIndex((0, 0, 1, 1)); ids = idx.insert(np.random.rand(100, 2))
    >>> idx.query_box(0, 0, 0.5, 0.5)  # ids of items in the box
    """

    def __init__(self, bbox, item_capacity=1024, node_capacity=None):
        self.tree = new_tree(bbox, item_capacity, node_capacity)

    def __len__(self):
        return int(self.tree.counts[1])

    def reserve(self, free_items, free_nodes=None):
        """Make sure ``free_items`` more items (and matching nodes) fit without growing."""
        if free_nodes is None:
            free_nodes = free_items
        self.tree = grow_tree(self.tree, free_items, free_nodes)

    def insert(self, xy):
        """Insert points (n, 2); returns their item ids (int64 array)."""
        xy = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 2)
        ids = np.empty(len(xy), np.int64)
        done = 0
        while done < len(xy):
            self.reserve(len(xy) - done)
            k = _insert_many(self.tree, xy[done:], ids[done:])
            done += k
        return ids

    def query_box(self, x0, y0, x1, y1):
        """Ids of items inside the closed box [x0, x1] × [y0, y1]."""
        buf = np.empty(256, np.int64)
        n = qt_query_box(self.tree, x0, y0, x1, y1, buf)
        if n > len(buf):
            buf = np.empty(n, np.int64)
            n = qt_query_box(self.tree, x0, y0, x1, y1, buf)
        return buf[:n].copy()

    def nearest(self, x, y):
        """Id of the nearest item (Euclidean), -1 if empty."""
        return int(qt_nearest(self.tree, float(x), float(y)))
