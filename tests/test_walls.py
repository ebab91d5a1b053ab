"""engine.walls (a P1 domain's holes and the metric distance from them) and the point location
P1Field.locate / interpolate it reads through."""

import numpy as np
import pytest

from engine.fields import P1Field
from engine.io import grid_triangles
from engine.walls import WALL_BAND, boundary_loops, wall_distance, wall_distance_at, wall_vertices


def _square_with_hole(n=41, size=4.0, hole=(1.5, 2.5), scale=1.0):
    """A lattice over [0, size]² without the triangles inside the square ``hole`` × ``hole``,
    metric scale·I (sizes 1/√scale)."""
    x = np.linspace(0.0, size, n)
    X, Y = np.meshgrid(x, x)
    v = np.stack([X.ravel(), Y.ravel()], axis=1)
    t = grid_triangles(n, n)
    c = v[t].mean(axis=1)
    inside = (c > hole[0]).all(axis=1) & (c < hole[1]).all(axis=1)
    tens = np.tile([scale, 0.0, scale], (len(v), 1))
    return P1Field(v, t[~inside], tens, name="holed")


def test_boundary_loops_and_walls_of_a_holed_square():
    field = _square_with_hole()
    loops = boundary_loops(field.triangles)
    assert sorted(len(lp) for lp in loops) == [40, 160]  # the hole's 4 × 10 edges, the outside's 4 × 40
    wall = wall_vertices(field)
    xy = field.vertices[wall]
    assert len(wall) == 40
    assert np.allclose(np.minimum(np.abs(xy - 1.5), np.abs(xy - 2.5)).min(axis=1), 0.0)
    assert ((xy >= 1.5 - 1e-12) & (xy <= 2.5 + 1e-12)).all()


def test_a_domain_without_hole_has_no_wall():
    x = np.linspace(0.0, 1.0, 5)
    X, Y = np.meshgrid(x, x)
    field = P1Field(np.stack([X.ravel(), Y.ravel()], 1), grid_triangles(5, 5), np.tile([1.0, 0.0, 1.0], (25, 1)))
    assert len(wall_vertices(field)) == 0
    assert wall_distance(field) is None
    assert wall_distance_at(field, np.array([[0.5, 0.5]])) is None


def test_wall_distance_is_metric_length_along_the_mesh():
    """Metric 4·I (size 0.5): a vertex 1 Euclidean unit straight out from the hole's side is 2
    metric units away, along lattice edges exactly; 0 on the wall; diagonal paths are an upper
    bound (at most the L1 length)."""
    field = _square_with_hole(scale=4.0)
    d = wall_distance(field)
    v = field.vertices
    on_wall = wall_vertices(field)
    assert np.allclose(d[on_wall], 0.0)
    k = np.flatnonzero(np.isclose(v[:, 0], 3.5) & np.isclose(v[:, 1], 2.0))[0]
    assert d[k] == pytest.approx(2.0, rel=1e-12)
    corner = np.flatnonzero(np.isclose(v[:, 0], 0.0) & np.isclose(v[:, 1], 0.0))[0]
    euclid = np.hypot(1.5, 1.5)
    assert 2.0 * euclid - 1e-9 <= d[corner] <= 2.0 * 3.0 + 1e-9
    # interpolated between vertices; NaN in the hole and outside
    got = wall_distance_at(field, np.array([[3.45, 2.0], [2.0, 2.0], [9.0, 9.0]]), d)
    assert got[0] == pytest.approx(1.9, rel=1e-9)
    assert np.isnan(got[1:]).all()
    assert WALL_BAND == 10.0


def test_locate_and_interpolate_are_exact_for_linear_data():
    field = _square_with_hole()
    rng = np.random.default_rng(0)
    pts = rng.random((200, 2)) * 4.0
    tri, w = field.locate(pts)
    q = 3.0 * field.vertices[:, 0] - 2.0 * field.vertices[:, 1] + 1.0
    got = field.interpolate(q, pts)
    inside = tri >= 0
    in_hole = ((pts > 1.5) & (pts < 2.5)).all(axis=1)
    assert (inside == ~in_hole).all()
    assert np.allclose(got[inside], 3.0 * pts[inside, 0] - 2.0 * pts[inside, 1] + 1.0)
    assert np.isnan(got[~inside]).all() and (w[~inside] == 0).all()
    assert np.allclose(w[inside].sum(axis=1), 1.0)


def test_stats_report_spacing_and_coverage_near_the_wall():
    from engine.placement import trace
    from engine.quality import pseudomesh_stats

    field = _square_with_hole(scale=100.0)  # sizes 0.1: the hole's sides are 10 units long
    st = pseudomesh_stats(trace(field), field, probes=2000)
    near_s, near_c = st["spacing"]["near_wall"], st["coverage"]["near_wall"]
    assert near_s["wall_band"] == WALL_BAND and near_c["wall_band"] == WALL_BAND
    assert 0 < near_s["samples"] < st["spacing"]["samples"]  # the band is 1 unit wide: not all
    assert 0 < near_c["probes"] < st["coverage"]["probes"]
    assert near_c["major"] > 0.9 and near_c["minor"] > 0.9
