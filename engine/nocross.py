"""The tracer's no-crossing rule (issue 15 §3): a step that crosses a same-family segment ends
the line.

The proximity stop (:func:`engine.integrate.proximity_hit`) looks for same-family points within
d_p inside a cone about the normal, and with ``proximity_tolerance`` > 0 a line may stay too
close for a while before it stops. A line that meets another at a shallow angle can therefore
pass *through* it within that tolerance and go on on the other side (measured on MMG supersonic:
31 crossings, 1°–16° apart, mostly in near-isotropic regions; SU2 transonic 5, SU2 laminar 1).
This exact test closes that hole: every accepted step is intersected with the stored
same-family segments near it.
"""

from ._jit import njit_inline
from .spatial import query_ellipse_into


@njit_inline
def step_crosses(store, family, a, b, m11, m12, m22, r, r_ball, buf):
    """Does the step from item ``a`` to item ``b`` (just added) cross a stored segment of the
    same family? Segments are (item_back[q] → q) of live items; those sharing an end with the
    step (a or b) are its neighbours and are skipped (``store``: an engine.integrate.ItemStore).

    Candidates are the items within metric distance ``r`` of b (metric M = M(b), the same
    (m11, m12, m22)); callers pass r ≥ step length + the longest segment (metric units), so a
    crossing segment has an end in the ball. The query collects the items of the larger ball
    ``r_ball`` ≥ r about b (the one the proximity test then reads from ``buf``,
    :func:`engine.integrate.proximity_hit_in_ball`: one traversal of the tree for both) and
    tests those within ``r`` (the query's own test). Returns (1 crosses or 0 does not, the
    number of items of the ball in ``buf``, the buffer: a larger one when ``buf`` was too small).
    """
    item_xy, item_back, item_line, item_fam = store.tree.item_xy, store.item_back, store.item_line, store.item_fam
    bx, by = item_xy[b, 0], item_xy[b, 1]
    n, buf = query_ellipse_into(store.tree, bx, by, m11, m12, m22, r_ball, buf)
    r2 = r * r
    ax, ay = item_xy[a, 0], item_xy[a, 1]
    dx, dy = bx - ax, by - ay
    for j in range(n):
        q = buf[j]
        if q == a or q == b or item_line[q] < 0 or item_fam[q] != family:
            continue
        p = item_back[q]
        if p < 0 or p == a or p == b or item_line[p] < 0:
            continue
        qx, qy = item_xy[q, 0], item_xy[q, 1]
        wx, wy = qx - bx, qy - by
        if not (m11 * wx * wx + 2.0 * m12 * wx * wy + m22 * wy * wy <= r2):
            continue  # outside the ball of radius r (the same test as the query's)
        px, py = item_xy[p, 0], item_xy[p, 1]
        ex, ey = qx - px, qy - py
        den = dx * ey - dy * ex
        if den == 0.0:
            continue
        wx, wy = px - ax, py - ay
        s = (wx * ey - wy * ex) / den
        u = (wx * dy - wy * dx) / den
        if 0.0 <= s <= 1.0 and 0.0 <= u <= 1.0:
            return 1, n, buf
    return 0, n, buf
