"""Barycentric coordinates in a triangle of a P1 mesh: the one formula the point location walk
(engine.fields) and the cross field's P1 interpolation (engine.crossfield_kernel) share.

A module of its own because engine.fields imports engine.crossfield_kernel: the kernel cannot
import it from there.
"""

from ._jit import njit_inline


@njit_inline
def barycentric(verts, tris, t, x, y):
    """(w0, w1, w2) of the point (x, y) in counter-clockwise triangle ``t`` of ``tris`` (rows of
    vertex indices into ``verts``, Euclidean coordinates); all three in [0, 1] inside, summing
    to 1. Inlined where it is called: a call per walk step, passing two arrays, cost about
    0.1 µs of a 0.8 µs P1 evaluation."""
    i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
    x0, y0 = verts[i0, 0], verts[i0, 1]
    x1, y1 = verts[i1, 0], verts[i1, 1]
    x2, y2 = verts[i2, 0], verts[i2, 1]
    det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    w1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det
    w2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det
    return 1.0 - w1 - w2, w1, w2
