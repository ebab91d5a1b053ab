"""Same-family crossings (issue 15 §3): a line never crosses itself or a line of its family."""

import math

import numpy as np

from engine.crossings import family_crossings
from engine.fields import GridField
from engine.pseudomesh import PseudoMesh
from engine.quality import pseudomesh_stats


def make_pm(lines, families, box=(0.0, 0.0, 1.0, 1.0)):
    pts = np.concatenate([np.asarray(line, float) for line in lines])
    offsets = np.concatenate([[0], np.cumsum([len(line) for line in lines])])
    return PseudoMesh(pts, offsets, np.asarray(families), box)


def count(pm):
    fc = family_crossings(pm)
    return len(fc.seg_a), int(fc.same_line.sum())


def test_two_crossing_lines_of_one_family():
    pm = make_pm([[(0.1, 0.1), (0.5, 0.5), (0.9, 0.9)], [(0.1, 0.9), (0.4, 0.6), (0.9, 0.1)]], [0, 0])
    assert count(pm) == (1, 0)
    fc = family_crossings(pm)
    assert np.allclose(fc.xy, [[0.5, 0.5]])  # at a vertex of the first line: counted once


def test_random_multiscale_lines_match_brute_force():
    """Random walks whose steps range over four orders of magnitude (the index's length classes
    and the per-class query pruning): the same crossings as a test of every segment pair."""
    from engine.crossings import line_segments

    rng = np.random.default_rng(7)
    lines, fams = [], []
    for i in range(60):
        step = 10.0 ** rng.uniform(-4, 0) * 0.05
        p0 = rng.uniform(0.2, 0.8, 2)
        ang = np.cumsum(rng.normal(0, 0.6, 30)) + rng.uniform(0, 2 * np.pi)
        pts = p0 + np.cumsum(step * np.column_stack([np.cos(ang), np.sin(ang)]), axis=0)
        lines.append(np.vstack([p0, pts]))
        fams.append(i % 2)
    pm = make_pm(lines, fams, box=(-1.0, -1.0, 2.0, 2.0))
    segs = line_segments(pm)
    fc = family_crossings(pm)
    got = set(zip(fc.seg_a.tolist(), fc.seg_b.tolist()))
    want = set()
    P = segs.points
    for a in range(len(segs.start)):
        for b in range(a + 1, len(segs.start)):
            if segs.family[a] != segs.family[b]:
                continue
            if segs.line[a] == segs.line[b] and abs(segs.rank[a] - segs.rank[b]) <= 1:
                continue
            ka, kb = segs.start[a], segs.start[b]
            d, e, w = P[ka + 1] - P[ka], P[kb + 1] - P[kb], P[kb] - P[ka]
            den = d[0] * e[1] - d[1] * e[0]
            if den == 0.0:
                continue  # random walks: no collinear pairs
            s_, u_ = (w[0] * e[1] - w[1] * e[0]) / den, (w[0] * d[1] - w[1] * d[0]) / den
            if not (0.0 <= s_ < 1.0 and 0.0 <= u_ < 1.0):
                continue
            n_a, n_b = segs.n_seg[segs.line[a]] - 1, segs.n_seg[segs.line[b]] - 1
            at_end = (segs.rank[a] == 0 and s_ <= 1e-6) or (segs.rank[a] == n_a and s_ >= 1 - 1e-6)
            at_end |= (segs.rank[b] == 0 and u_ <= 1e-6) or (segs.rank[b] == n_b and u_ >= 1 - 1e-6)
            if not at_end:
                want.add((a, b))
    assert len(want) > 20 and got == want
    assert list(zip(fc.seg_a, fc.seg_b)) == sorted(got)


def test_lines_of_different_families_may_cross():
    pm = make_pm([[(0.1, 0.1), (0.9, 0.9)], [(0.1, 0.9), (0.9, 0.1)]], [0, 1])
    assert count(pm) == (0, 0)


def test_a_small_loop_is_a_self_crossing():
    loop = [(0.1, 0.5), (0.5, 0.5), (0.6, 0.6), (0.55, 0.7), (0.5, 0.6), (0.52, 0.4), (0.55, 0.2)]
    pm = make_pm([loop], [1])
    assert count(pm) == (1, 1)


def test_touching_ends_and_closed_loops_are_not_crossings():
    # a line cut where it met another (its end on the other's interior), a polyline with many
    # consecutive segments, and a closed loop whose last point is its first
    t = np.linspace(0, 2 * math.pi, 40)
    circle = np.stack([0.5 + 0.2 * np.cos(t), 0.5 + 0.2 * np.sin(t)], axis=1)
    circle[-1] = circle[0]
    wiggle = [(0.05 + 0.02 * k, 0.05 + 0.01 * (k % 2)) for k in range(40)]
    pm = make_pm([[(0.1, 0.95), (0.9, 0.95)], [(0.5, 0.8), (0.5, 0.9), (0.5, 0.95)], circle, wiggle], [0, 0, 0, 0])
    assert count(pm) == (0, 0)


def test_collinear_overlap_counts():
    pm = make_pm([[(0.1, 0.2), (0.6, 0.2)], [(0.4, 0.2), (0.9, 0.2)]], [0, 0])
    assert count(pm) == (1, 0)


def test_stats_report_crossings():
    tens = np.tile([100.0, 0.0, 100.0], (2, 2, 1))
    field = GridField(tens, origin=(0, 0), spacing=(1, 1), name="constant")
    pm = make_pm([[(0.1, 0.1), (0.9, 0.9)], [(0.1, 0.9), (0.9, 0.1)], [(0.1, 0.5), (0.9, 0.5)]], [0, 0, 1])
    st = pseudomesh_stats(pm, field, probes=500)
    assert st["crossings"]["same_family"] == 1
    assert st["crossings"]["per_family"]["major"] == {"self": 0, "other_line": 1}
    assert st["crossings"]["lines_involved"] == 2


def test_traced_eq13_has_no_same_family_crossing():
    from engine.fields import AnalyticField
    from engine.placement import trace

    field = AnalyticField("eq13")
    pm = trace(field)
    assert count(pm) == (0, 0)


def test_cut_keeps_the_longer_piece_of_the_later_line():
    from engine.crossings import cut_family_crossings

    pm = make_pm([[(0.1, 0.5), (0.9, 0.5)], [(0.3, 0.4), (0.3, 0.45), (0.3, 0.9)]], [0, 0])
    stops = np.zeros((2, 2), np.int8)
    arc = np.array([0.0, 8.0, 0.0, 0.5, 5.0])
    pts, off, fam, st, org, ar, n = cut_family_crossings(
        pm.points, pm.offsets, pm.family, stops, np.zeros(2, np.int8), arc, pm.bbox, 2
    )
    assert n == 1
    np.testing.assert_allclose(pts[:2], [(0.1, 0.5), (0.9, 0.5)])  # the earlier line: intact
    np.testing.assert_allclose(pts[off[1] :], [(0.3, 0.5), (0.3, 0.9)])  # the later: from the crossing on
    assert st[1].tolist() == [2, 0] and ar[off[1]] == 0.0
    cut = PseudoMesh(pts, off, fam, pm.bbox)
    assert count(cut) == (0, 0)  # a touch, not a crossing


def unit_grid(h=0.1):
    n = int(round(1 / h))
    xs = (np.arange(n) + 0.5) * h
    lines = [[(x, 0.0), (x, 1.0)] for x in xs] + [[(0.0, y), (1.0, y)] for y in xs]
    return make_pm(lines, [0] * n + [1] * n)


def test_cell_density_of_a_perfect_unit_grid_is_one():
    from engine.crossings import cell_density, density_agreement, density_cells

    h = 1.0 / 40.0  # the 8 x 8 map cells hold 5 x 5 unit cells each
    field = GridField(np.tile([h**-2, 0.0, h**-2], (2, 2, 1)), origin=(0, 0), spacing=(1, 1), name="c")
    pm = unit_grid(h)
    cells = density_cells(field)
    assert len(cells.area) == 64 and np.allclose(cells.area, 25.0)
    dm = cell_density(pm, field, cells)
    assert dm.count.sum() == 1600 and math.isclose(dm.density_global, 1.0, rel_tol=1e-9)
    assert density_agreement(dm, None, 0.3) == 1.0 and density_agreement(dm, dm, 0.0) == 1.0
    st = pseudomesh_stats(pm, field, probes=500)
    assert st["cell_density"]["crossings"] == 1600
    assert math.isclose(st["cell_density"]["global"], 1.0, rel_tol=1e-9)
    assert st["cell_density"]["share_within_tol"] == 1.0
    assert st["crossings"]["same_family"] == 0


def _band_mesh(n=40, band=(0.5, 0.51), dense=1e4):
    """P1 field on [0, 1]² (an n × n lattice cut in triangles, plus a column of vertices on
    the edges of a thin band) whose √det M is ``dense`` inside the band x ∈ ``band`` and 1
    elsewhere: a feature far thinner than any map cell."""
    from engine.fields import P1Field

    xs = np.unique(np.concatenate([np.linspace(0, 1, n + 1), band]))
    X, Y = np.meshgrid(xs, np.linspace(0, 1, n + 1))
    v = np.stack([X.ravel(), Y.ravel()], axis=1)
    nx = len(xs)
    tris = []
    for j in range(n):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i
            tris += [(a, b, c), (a, c, d)]
    inside = (v[:, 0] >= band[0] - 1e-12) & (v[:, 0] <= band[1] + 1e-12)
    s = np.where(inside, dense, 1.0)
    tens = np.stack([s, np.zeros(len(v)), s], axis=1)  # √det M = s
    return P1Field(v, np.array(tris), tens, name="band")


def test_metric_area_samples_carry_a_p1_fields_metric_area():
    from engine.crossings import metric_area_samples

    field = _band_mesh()
    xy, w = metric_area_samples(field)
    assert len(xy) == 16 * len(field.triangles)
    assert math.isclose(w.sum(), field.unit_cells(), rel_tol=1e-12)
    # every sample inside its triangle's bounding box, i.e. inside the domain
    assert (xy >= 0).all() and (xy <= 1).all()
    assert metric_area_samples(GridField(np.tile([1.0, 0.0, 1.0], (2, 2, 1)), (0, 0), (1, 1))) is None


def test_density_cells_keep_a_thin_feature_s_metric_area():
    """The cells that hold the band get its metric area (against a 1000 × 1000 midpoint rule on
    them); the former 4 × 4 midpoint rule per cell missed the band or counted it 6 × over."""
    from engine.crossings import density_cells

    field = _band_mesh()
    cells = density_cells(field)
    assert math.isclose(cells.area.sum(), field.unit_cells(), rel_tol=1e-9)
    hit = np.flatnonzero((cells.corner[:, 0] < 0.505) & (cells.corner[:, 0] + cells.size[:, 0] > 0.505))
    assert len(hit)
    u = (np.arange(1000) + 0.5) / 1000
    for k in hit:
        X, Y = np.meshgrid(cells.corner[k, 0] + u * cells.size[k, 0], cells.corner[k, 1] + u * cells.size[k, 1])
        t = field.metric(np.stack([X.ravel(), Y.ravel()], axis=1))
        exact = np.sqrt(t[:, 0] * t[:, 2] - t[:, 1] ** 2).mean() * cells.size[k].prod()
        assert math.isclose(cells.area[k], exact, rel_tol=0.02), (k, cells.area[k], exact)


def test_density_cells_are_coarse_where_the_metric_is():
    """A metric of 4 unit cells in all gets one map cell, not a fixed 8 × 8 grid of 1/16 unit cell
    each (the cells' counts would be noise)."""
    from engine.crossings import density_cells

    field = GridField(np.tile([4.0, 0.0, 4.0], (2, 2, 1)), origin=(0, 0), spacing=(1, 1), name="coarse")
    cells = density_cells(field)
    assert len(cells.area) == 1 and math.isclose(cells.area[0], 4.0, rel_tol=1e-9)


def test_in_cells_counts_no_point_beyond_the_cells():
    from engine.crossings import _in_cells

    corner = np.array([[0.0, 0.0], [1.0, 0.0]])
    size = np.ones((2, 2))
    pts = np.array([[0.5, 0.5], [1.5, 0.5], [2.0, 0.5], [2.5, 0.5], [-0.5, 0.5], [0.5, 1.5]])
    assert _in_cells(pts, corner, size).tolist() == [1.0, 2.0]  # (2, 0.5): the far edge


def test_more_crossings_than_the_first_buffer_holds():
    """30 horizontal and 30 vertical lines of one family, each of 12 segments: 900 crossings,
    all of them found (the kernel's first buffers hold 64: the search is asked again)."""
    t = np.linspace(0.02, 0.98, 13)
    c = np.linspace(0.05, 0.95, 30) + 0.001  # off the vertices
    lines = [np.column_stack([t, np.full(13, y)]) for y in c] + [np.column_stack([np.full(13, x), t]) for x in c]
    pm = make_pm(lines, [0] * 60)
    fc = family_crossings(pm)
    assert len(fc.seg_a) == 900 and not fc.same_line.any()
    gx, gy = np.meshgrid(c, c)
    assert np.allclose(np.sort(fc.xy[:, 0] * 10 + fc.xy[:, 1]), np.sort((gx * 10 + gy).ravel()))


def test_leaf_order_lists_every_item_once_by_its_leaf():
    from engine.spatial import SpatialIndex, leaf_order

    rng = np.random.default_rng(3)
    xy = np.concatenate([rng.random((3000, 2)), 0.5 + 1e-4 * rng.random((500, 2))])  # a dense cluster
    index = SpatialIndex((0.0, 0.0, 1.0, 1.0))
    index.insert(xy)
    tree = index.tree
    start, order = leaf_order(tree)
    assert sorted(order.tolist()) == list(range(len(xy)))
    for node in range(int(tree.counts[0])):
        ids = order[start[node] : start[node + 1]]
        if tree.node_child[node] >= 0:
            assert len(ids) == 0
            continue
        x0, y0, side = tree.node_box[node]
        inside = (xy[ids, 0] >= x0) & (xy[ids, 0] <= x0 + side) & (xy[ids, 1] >= y0) & (xy[ids, 1] <= y0 + side)
        assert inside.all() and len(ids) == tree.node_count[node]
