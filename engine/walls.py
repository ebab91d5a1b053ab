"""Walls of a P1 metric's domain and the metric distance from them (issue 15 §5: "within 10
metric units of a wall").

A *wall* is the boundary of a hole in the mesh: an aerofoil inside its far field. The triangles
are counter-clockwise (:class:`engine.fields.P1Field` orients them), so a boundary loop, its edges
taken as in their triangles, runs counter-clockwise around the outer boundary (positive signed
area) and clockwise around a hole (negative): the walls are the loops of negative area. A domain
without holes (a mesh that also fills the aerofoil, a rectangle) has none.

The distance is the metric length of the shortest path along mesh edges from a wall vertex (each
edge e measured as √(eᵀ M̄ e), M̄ the mean of its two vertices' tensors): Dijkstra's algorithm,
an upper bound of the true metric distance that is close to it on meshes fine enough for their
metric (an edge of a unit mesh is one unit long). Interpolated linearly inside the triangles.
"""

import numpy as np

from ._jit import njit
from .node_heap import TIES_ANY, heap_pop, heap_push

WALL_BAND = 10.0  # metric units: the boundary-layer band the wall measures look at


def boundary_edges(tris):
    """(B, 2) edges used by one triangle only, oriented as in their triangle."""
    t = np.asarray(tris, np.int64).reshape(-1, 3)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    lo, hi = np.minimum(e[:, 0], e[:, 1]), np.maximum(e[:, 0], e[:, 1])
    key = lo * (int(t.max(initial=0)) + 1) + hi
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    return e[cnt[inv] == 1]


def boundary_loops(triangles):
    """Boundary loops of a counter-clockwise triangulation: a list of vertex arrays, each in
    the order of its edges (as in their triangles). A vertex where two loops touch is followed
    along the first of its outgoing boundary edges."""
    b = boundary_edges(triangles)
    nxt = {}
    for a, c in b.tolist():
        nxt.setdefault(a, []).append(c)
    loops, used = [], set()
    for a, c in b.tolist():
        if (a, c) in used:
            continue
        loop = [a]
        u, v = a, c
        while (u, v) not in used:
            used.add((u, v))
            loop.append(v)
            u = v
            v = next((w for w in nxt.get(u, ()) if (u, w) not in used), None)
            if v is None:
                break
        if loop[-1] == loop[0]:
            loop.pop()
        loops.append(np.array(loop, np.int64))
    return loops


def _signed_area(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def wall_vertices(field):
    """Vertices (int64 array) on the walls of a P1 field: its holes' boundary loops."""
    v = field.vertices
    walls = [loop for loop in boundary_loops(field.triangles) if len(loop) >= 3 and _signed_area(v[loop]) < 0]
    return np.unique(np.concatenate(walls)) if walls else np.zeros(0, np.int64)


@njit
def _metric_dijkstra(ptr, adj, verts, tens, sources, dist):
    """Shortest metric path lengths along edges from any source vertex (``dist`` (N,), inf where
    unreached); each edge e measured in the mean of its end tensors."""
    n = dist.shape[0]
    for i in range(n):
        dist[i] = np.inf
    cap = adj.shape[0] + sources.shape[0] + 1
    hq = np.empty(cap)
    hn = np.empty(cap, np.int64)
    hp = np.empty(cap, np.int64)
    done = np.zeros(n, np.bool_)
    size = 0
    for s in sources:
        dist[s] = 0.0
        size = heap_push(hq, hn, hp, size, 0.0, s, s, TIES_ANY)
    while size > 0:
        v, _, size = heap_pop(hq, hn, hp, size, TIES_ANY)
        if done[v]:
            continue
        done[v] = True
        for k in range(ptr[v], ptr[v + 1]):
            j = adj[k]
            if done[j]:
                continue
            ex, ey = verts[j, 0] - verts[v, 0], verts[j, 1] - verts[v, 1]
            m11 = 0.5 * (tens[v, 0] + tens[j, 0])
            m12 = 0.5 * (tens[v, 1] + tens[j, 1])
            m22 = 0.5 * (tens[v, 2] + tens[j, 2])
            d = dist[v] + np.sqrt(max(m11 * ex * ex + 2.0 * m12 * ex * ey + m22 * ey * ey, 0.0))
            if d < dist[j] and size < cap:
                dist[j] = d
                size = heap_push(hq, hn, hp, size, -d, j, v, TIES_ANY)


def wall_distance(field):
    """Metric distance (N,) of every vertex of P1 ``field`` from its walls (see the module
    docstring), in the field's metric (its size scale included); None when it has no wall."""
    src = wall_vertices(field)
    if not len(src):
        return None
    t = field.triangles
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    e = np.unique(np.concatenate([e, e[:, ::-1]]), axis=0)  # both directions, sorted by source
    n = len(field.vertices)
    ptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(e[:, 0], minlength=n), out=ptr[1:])
    tens = np.ascontiguousarray(field.tensors, np.float64) * float(field.data.fparams[0])
    dist = np.empty(n)
    _metric_dijkstra(ptr, np.ascontiguousarray(e[:, 1]), field.vertices, tens, src, dist)
    return dist


def wall_distance_at(field, xy, dist=None):
    """Metric distance from the walls at points ``xy`` (n, 2): (n,), NaN outside the domain;
    None when ``field`` is not a P1 field or has no wall."""
    from .fields import P1Field

    if not isinstance(field, P1Field):
        return None
    if dist is None:
        dist = wall_distance(field)
    if dist is None:
        return None
    return field.interpolate(dist, xy)
