"""The compiled kernels alone: spatial index queries against brute force, the seed heap's order,
one integration step against a known curve (through tests/kernel_entry.py)."""

import math

import numpy as np
import pytest
from kernel_entry import (
    box_metric_dist2,
    crossing_and_proximity,
    heap_round_trip,
    one_rk_step,
    query_boxes,
    query_ellipse,
)

from engine.fields import GridField
from engine.placement import new_heap
from engine.spatial import SpatialIndex


def _clustered_points(n=4000, seed=0):
    """Uniform points plus a tight cluster (leaves split deep there) and exact duplicates."""
    rng = np.random.default_rng(seed)
    a = rng.random((n // 2, 2)) * 10
    b = 3.0 + 1e-3 * rng.random((n // 2 - 50, 2))
    return np.concatenate([a, b, np.repeat(a[:5], 10, axis=0)])


def test_box_queries_find_exactly_the_points_in_the_box():
    xy = _clustered_points()
    idx = SpatialIndex((0, 0, 10, 10), item_capacity=16)  # grows on the way
    ids = idx.insert(xy)
    assert np.array_equal(ids, np.arange(len(xy)))
    rng = np.random.default_rng(1)
    lo = rng.random((200, 2)) * 10 - 1
    boxes = np.column_stack([lo, lo + rng.random((200, 2)) * rng.choice([0.01, 1.0, 6.0], (200, 1))])
    boxes[0] = (3.0, 3.0, 3.001, 3.001)  # the cluster
    boxes[1] = (xy[0, 0], xy[0, 1], xy[0, 0], xy[0, 1])  # a degenerate box on duplicated points
    found, off = query_boxes(idx.tree, boxes, 8)  # a small buffer: the re-query path runs
    for b, (x0, y0, x1, y1) in enumerate(boxes):
        want = np.flatnonzero((xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
        assert np.array_equal(found[off[b] : off[b + 1]], want), b
    assert off[2] - off[1] == 11  # the point and its 10 copies


@pytest.mark.parametrize("phi", [0.0, 0.4, 1.3])
def test_ellipse_queries_find_exactly_the_points_within_the_metric_distance(phi):
    xy = _clustered_points(seed=2)
    idx = SpatialIndex((0, 0, 10, 10))
    idx.insert(xy)
    c, s = math.cos(phi), math.sin(phi)
    l1, l2 = 1 / 0.05**2, 1 / 2.0**2  # sizes 0.05 and 2: anisotropy 40
    m11, m12, m22 = l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c
    for px, py, r in ((5.0, 5.0, 1.0), (3.0, 3.0, 0.5), (0.2, 9.9, 2.5)):
        d = xy - (px, py)
        dist = np.sqrt(m11 * d[:, 0] ** 2 + 2 * m12 * d[:, 0] * d[:, 1] + m22 * d[:, 1] ** 2)
        got = query_ellipse(idx.tree, px, py, m11, m12, m22, r, 4)
        inside, border = np.flatnonzero(dist < r * (1 - 1e-12)), np.flatnonzero(np.abs(dist - r) <= 1e-12 * r)
        assert set(inside) <= set(got) <= set(inside) | set(border)


def test_nearest_is_the_closest_point():
    xy = _clustered_points(seed=3)[:3000]
    idx = SpatialIndex((0, 0, 10, 10))
    idx.insert(xy)
    for q in np.random.default_rng(4).random((100, 2)) * 12 - 1:
        d = np.hypot(*(xy - q).T)
        assert d[idx.nearest(*q)] == d.min()


def test_heap_pops_in_key_order_ties_first_in_first_out():
    rng = np.random.default_rng(5)
    keys = rng.choice([0.0, 0.25, 0.5, 1.0], 500) + rng.choice([0.0, 1e-9], 500)
    xs = rng.random(500)
    out, n = heap_round_trip(new_heap(600), keys, xs)
    assert n == 500
    order = np.lexsort((np.arange(500), keys))  # by key, then by push order
    np.testing.assert_array_equal(out[:, 0], keys[order])
    np.testing.assert_array_equal(out[:, 2], order.astype(float))
    np.testing.assert_array_equal(out[:, 1], xs[order])
    # each seed comes back with its family and the metric it was pushed with
    np.testing.assert_array_equal(out[:, 3], order % 2)
    np.testing.assert_array_equal(out[:, 4:], np.stack([order, -order, 2 * order], axis=1).astype(float))
    # a full heap refuses pushes instead of writing past its arrays
    out, n = heap_round_trip(new_heap(100), keys, xs)
    assert n == 100 and (np.diff(out[:, 0]) >= 0).all()


def _circular_field(n=201, side=4.0):
    """Major eigenvector tangent to circles around the origin (sizes 0.1 across, 0.3 along)."""
    x = np.linspace(-side / 2, side / 2, n)
    gx, gy = np.meshgrid(x, x)
    phi = np.arctan2(gy, gx) + np.pi / 2
    c, s = np.cos(phi), np.sin(phi)
    l1, l2 = 1 / 0.1**2, 1 / 0.3**2
    tens = np.stack([l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c], axis=-1)
    return GridField(tens, origin=(x[0], x[0]), spacing=(x[1] - x[0], x[1] - x[0]), name="circles")


def test_one_step_follows_a_circle_and_stops_where_it_must():
    fd = _circular_field().data
    # major family from (1, 0) heading +y: the step stays on the unit circle, arc length ~h
    status, x, y, err, ex, ey = one_rk_step(fd, 0, 1.0, 0.0, 0.0, 1.0, 0.2, 0.5)
    assert status == 0
    assert abs(math.hypot(x, y) - 1.0) < 1e-3 and err < 1e-3
    assert abs(math.atan2(y, x) - 0.2) < 2e-3
    assert abs(ex * x + ey * y) < 1e-3 and ex * -y + ey * x > 0.99  # tangent, same sense
    # minor family: radial, a straight line outwards
    status, x, y, err, ex, ey = one_rk_step(fd, 1, 1.0, 0.0, 1.0, 0.0, 0.2, 0.5)
    assert status == 0 and abs(x - 1.2) < 1e-4 and abs(y) < 1e-4
    # a stage outside the domain: status 1, the point unchanged
    status, x, y, *_ = one_rk_step(fd, 1, 1.9, 0.0, 1.0, 0.0, 0.5, 0.5)
    assert (status, x, y) == (1, 1.9, 0.0)
    # the field turns more than allowed within the step (a long step on a small circle): status 2
    status, *_ = one_rk_step(fd, 0, 0.1, 0.0, 0.0, 1.0, 0.3, math.cos(math.radians(10)))
    assert status == 2


def test_searchsorted_left_is_numpys():
    """engine._jit.searchsorted_left (the kernels' binary search) against np.searchsorted, on
    sorted floats with repeats and on int64 keys, for values inside, between and outside."""
    from engine._jit import searchsorted_left

    rng = np.random.default_rng(3)
    floats = np.sort(np.round(rng.random(200) * 50, 1))
    ints = np.sort(rng.integers(-100, 100, 300)).astype(np.int64)
    for a, values in ((floats, np.r_[floats[::7], -1.0, 99.0, rng.random(50) * 60]), (ints, np.arange(-120, 121))):
        for x in values:
            assert searchsorted_left(a, a.dtype.type(x)) == np.searchsorted(a, x)
    assert searchsorted_left(np.zeros(0), 1.0) == 0


def test_grown_keeps_the_first_rows_in_a_larger_array():
    """engine._jit.grown (the kernels' buffer growth) on 1-D and 2-D arrays of both dtypes."""
    from engine._jit import grown

    a = np.arange(12, dtype=np.int64)
    b = grown(a, 7, 20)
    assert b.shape == (20,) and b.dtype == np.int64 and np.array_equal(b[:7], a[:7])
    c = np.arange(10.0).reshape(5, 2)
    d = grown(c, 3, 8)
    assert d.shape == (8, 2) and d.dtype == np.float64 and np.array_equal(d[:3], c[:3])
    assert grown(np.zeros((0, 2)), 0, 4).shape == (4, 2)


def test_box_metric_distance_is_the_minimum_over_the_whole_boundary():
    """The squared metric distance from a point to a square, measured on the edges facing the
    point only, is the exact minimum over all four edges (each minimised in closed form) and no
    more than dense samples of the boundary give, for points on every side, near the corners
    and inside, in anisotropic rotated metrics."""
    rng = np.random.default_rng(7)

    def q(m, wx, wy):
        return m[0] * wx * wx + 2 * m[1] * wx * wy + m[2] * wy * wy

    def all_edges(m, p, b, s):
        exact, sampled = np.inf, np.inf
        corners = (
            ((b[0], b[1]), (s, 0.0)),
            ((b[0], b[1] + s), (s, 0.0)),
            ((b[0], b[1]), (0.0, s)),
            ((b[0] + s, b[1]), (0.0, s)),
        )
        for (ax, ay), (ux, uy) in corners:
            wx, wy = ax - p[0], ay - p[1]
            uu = q(m, ux, uy)
            uw = m[0] * ux * wx + m[1] * (ux * wy + uy * wx) + m[2] * uy * wy
            t = min(max(-uw / uu, 0.0), 1.0)
            exact = min(exact, q(m, wx + t * ux, wy + t * uy))
            ts = np.linspace(0.0, 1.0, 501)
            sampled = min(sampled, float(np.min(q(m, wx + ts * ux, wy + ts * uy))))
        return exact, sampled

    for _ in range(2000):
        phi, l1, l2 = rng.uniform(0, np.pi), 10 ** rng.uniform(-2, 4), 10 ** rng.uniform(-2, 4)
        c, s_ = np.cos(phi), np.sin(phi)
        m = (l1 * c * c + l2 * s_ * s_, (l1 - l2) * c * s_, l1 * s_ * s_ + l2 * c * c)
        b, side = rng.uniform(-1, 1, 2), rng.uniform(0.1, 1.0)
        p = b + rng.uniform(-1.0, 2.0, 2) * side
        d2 = box_metric_dist2(*m, p[0], p[1], b[0], b[1], side)
        if b[0] <= p[0] <= b[0] + side and b[1] <= p[1] <= b[1] + side:
            assert d2 == 0.0
            continue
        exact, sampled = all_edges(m, p, b, side)
        assert d2 == pytest.approx(exact, rel=1e-9, abs=1e-300)
        assert d2 <= sampled * (1 + 1e-9)


def test_one_query_for_the_crossing_and_proximity_tests_gives_what_two_do():
    """integrate_half collects the proximity test's ball once and runs the crossing test on the
    part of it within the crossing radius: on every step of a saturated family (and on fake
    steps between neighbouring lines, which do cross), the shared query and two separate ones
    give the same crossing verdict, proximity hit and floor flag."""
    from engine.fields import AnalyticField
    from engine.integrate import P_DP
    from engine.params import resolve
    from engine.placement import _param_vector, _Saturation, metric_probes

    field = AnalyticField("eq12", size_scale=0.5)
    p = resolve("default")
    prm = _param_vector(p)
    sat = _Saturation(field, prm, 0)
    probes = metric_probes(field.data, np.asarray(field.bbox, np.float64), p["probe_spacing"], 0)
    xy, tensors = np.ascontiguousarray(probes[:, :2]), np.ascontiguousarray(probes[:, 3:6])
    sat.push(xy, np.zeros(len(xy), np.int64), np.full(len(xy), 0.5), tensors)
    sat.run_heap(lambda *a: None)
    store = sat.stores[0]
    n = int(store.tree.counts[1])
    live = np.flatnonzero((store.item_line[:n] >= 0) & (store.item_back[:n] >= 0))
    assert len(live) > 2000
    r_cross = 1.5 * (2 * p["max_step"])
    rng = np.random.default_rng(3)
    steps = [(int(store.item_back[q]), int(q)) for q in live[::3]]
    # fake steps over a neighbouring line: from a point q across the nearest other line, to
    # the point nearest to q's mirror image in it (a crossing radius up to the proximity one's,
    # so that the neighbour's segment is in the ball)
    fake = []
    pts = store.tree.item_xy
    for q in rng.choice(live, 300, replace=False):
        other = live[store.item_line[live] != store.item_line[q]]
        near = other[np.argmin(np.hypot(*(pts[other] - pts[q]).T))]
        target = 2.0 * pts[near] - pts[q]
        fake.append((int(q), int(live[np.argmin(np.hypot(*(pts[live] - target).T))])))
    crossed_any = hits = 0
    wide = prm.copy()
    wide[P_DP] = 1.2  # a proximity distance past the neighbours' (about 1): hits to compare
    # (the fake steps also with a radius that misses the crossed line: the shared query holds
    # its points, the crossing test must not look at them)
    for (a, b), r in [(s, r_cross) for s in steps] + [(s, r) for s in fake for r in (1.3, 0.5)]:
        for test_prm in (prm, wide):
            shared = crossing_and_proximity(store, 0, a, b, r, test_prm, True)
            apart = crossing_and_proximity(store, 0, a, b, r, test_prm, False)
            assert shared == apart, (a, b)
            crossed_any += shared[0]
            hits += shared[1] >= 0
    assert crossed_any > 20 and hits > 100  # both tests were exercised
