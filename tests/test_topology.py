"""Metric topology (issue 4): degenerate points, separatrices, degenerate curves, isotropic regions."""

import json

import helpers
import numpy as np
import pytest

from engine import topology as T
from engine.errors import ParameterError
from engine.fields import AnalyticField, GridField, MetricField, P1Field, h1_eq13, h2_eq13
from engine.io import grid_triangles

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------------------------
# test fields
# ----------------------------------------------------------------------------------------------
class FunctionField(MetricField):
    """A metric given by a numpy function of (x, y) on a rectangle (the "analytic" path)."""

    def __init__(self, fn, bbox, name="function"):
        self.fn = fn
        self.bbox = np.asarray(bbox, dtype=np.float64)
        self.name = name

    def inside(self, xy):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        x0, y0, x1, y1 = self.bbox
        return (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)

    def metric(self, xy):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        m = self.fn(xy[:, 0], xy[:, 1])
        m[~self.inside(xy)] = np.nan
        return m


def tensors_from_deviator(a, b, t):
    """Rows (m11, m12, m22) of M = t·I + [[a, b], [b, −a]]."""
    return np.stack([t + a, b, t - a], axis=1)


def rotated_linear(x, y, p0, alpha, ax, ay, bx, by, t=10.0):
    """Deviator linear about p0 with gradients (ax, ay, bx, by), then the field rotated by alpha:
    M'(p) = R M(Rᵀ (p − p0)) Rᵀ, i.e. the deviator turns by 2·alpha."""
    c, s = np.cos(alpha), np.sin(alpha)
    dx, dy = x - p0[0], y - p0[1]
    xr, yr = c * dx + s * dy, -s * dx + c * dy
    a = ax * xr + ay * yr
    b = bx * xr + by * yr
    c2, s2 = np.cos(2 * alpha), np.sin(2 * alpha)
    return tensors_from_deviator(c2 * a - s2 * b, s2 * a + c2 * b, t + 0 * x)


def grid_mesh(x0, x1, y0, y1, nx, ny, jitter=0.0, seed=1):
    return helpers.grid_mesh(nx, ny, (x0, y0, x1, y1), jitter, seed)


P0 = np.array([0.3141592653589, -0.2718281828459])  # off every vertex of the meshes below
TRISECTOR_GRAD = (1.0, 0.0, 0.0, -1.0)  # a = x, b = −y
WEDGE1_GRAD = (1.0, 0.0, 0.0, 1.0)  # a = x, b = y: one separatrix
WEDGE3_GRAD = (1.0, 0.0, 0.0, 3.0)  # a = x, b = 3y: three radial directions
# major rays (degrees) of the unrotated fields, from f(θ) = b̂ cos 2θ − â sin 2θ = 0, â cos 2θ + b̂ sin 2θ > 0
MAJOR_RAYS = {TRISECTOR_GRAD: [0.0, 120.0, 240.0], WEDGE1_GRAD: [0.0], WEDGE3_GRAD: [0.0, 30.0, 330.0]}
KIND = {TRISECTOR_GRAD: T.TRISECTOR, WEDGE1_GRAD: T.WEDGE, WEDGE3_GRAD: T.WEDGE}


def linear_fields(grad, alpha):
    """The same linear-deviator field as P1 (jittered mesh), grid and analytic function field."""
    fn = lambda x, y: rotated_linear(x, y, P0, alpha, *grad)  # noqa: E731
    V, tris = grid_mesh(-1, 1, -1, 1, 12, 11, jitter=0.2)
    p1 = P1Field(V, tris, fn(V[:, 0], V[:, 1]), name="p1-linear")
    Vg, _ = grid_mesh(-1, 1, -1, 1, 10, 9)
    grid = GridField(fn(Vg[:, 0], Vg[:, 1]).reshape(9, 10, 3), origin=(-1, -1), spacing=(2 / 9, 2 / 8))
    func = FunctionField(fn, (-1, -1, 1, 1))
    return {"p1": p1, "grid": grid, "function": func}


def ray_angles_deg(rows, family):
    sel = rows[rows[:, 2] == family]
    return np.sort(np.mod(np.degrees(np.arctan2(sel[:, 4], sel[:, 3])), 360.0))


def angular_match(found, expected):
    """Largest angular distance (degrees) between sorted sets of directions, matched cyclically."""
    found = np.sort(np.mod(found, 360.0))
    expected = np.sort(np.mod(expected, 360.0))
    assert len(found) == len(expected), (found, expected)
    best = np.inf
    for shift in range(len(found)):
        d = np.abs((np.roll(found, shift) - expected + 180.0) % 360.0 - 180.0)
        best = min(best, d.max())
    return best


def family_direction_error(field, rows, rho=1e-3):
    """Per seed row: |sin| of the angle between its direction and its family's eigenvector at
    a point a distance rho along the ray (a separatrix ray is an eigenvector direction)."""
    p = rows[:, :2] + rho * rows[:, 3:5]  # rows start on the ray already
    m = field.metric(p)
    a = 0.5 * (m[:, 0] - m[:, 2])
    phi = 0.5 * np.arctan2(m[:, 1], a)
    e = np.where(rows[:, 2:3] == 0, np.stack([np.cos(phi), np.sin(phi)], 1), np.stack([-np.sin(phi), np.cos(phi)], 1))
    return np.abs(e[:, 0] * rows[:, 4] - e[:, 1] * rows[:, 3])


# ----------------------------------------------------------------------------------------------
# isolated degenerate points
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("grad", [TRISECTOR_GRAD, WEDGE1_GRAD, WEDGE3_GRAD])
@pytest.mark.parametrize("alpha_deg", [0.0, 17.0, 73.5])
@pytest.mark.parametrize("kind", ["p1", "grid", "function"])
def test_linear_point_location_kind_and_separatrices_follow_rotation(grad, alpha_deg, kind):
    alpha = np.radians(alpha_deg)
    field = linear_fields(grad, alpha)[kind]
    topo = T.compute_topology(field)
    pts = topo["degenerate_points"]
    assert pts.shape == (1, 2)
    assert np.hypot(*(pts[0] - P0)) <= 1e-9
    assert topo["degenerate_kind"].tolist() == [KIND[grad]]
    assert topo["degenerate_unstable"].tolist() == [0]
    rows = topo["separatrix_seeds"]
    start = rows[:, :2] - pts[0]
    assert np.all(np.hypot(*start.T) <= 1e-3 * 0.25)  # a 1000th of a background cell
    assert np.abs(start[:, 0] * rows[:, 4] - start[:, 1] * rows[:, 3]).max() <= 1e-15
    assert np.all((start * rows[:, 3:5]).sum(axis=1) > 0)  # on the ray, not behind the point
    expected = np.array(MAJOR_RAYS[grad]) + alpha_deg
    assert angular_match(ray_angles_deg(rows, 0), expected) <= 1e-6
    # every major ray has the opposite minor ray
    assert angular_match(ray_angles_deg(rows, 1), expected + 180.0) <= 1e-6
    assert np.allclose(np.hypot(rows[:, 3], rows[:, 4]), 1.0)
    assert family_direction_error(field, rows).max() <= 1e-6


def test_trisector_major_separatrices_at_0_120_240():
    field = linear_fields(TRISECTOR_GRAD, 0.0)["p1"]
    rows = T.compute_topology(field)["separatrix_seeds"]
    assert np.allclose(ray_angles_deg(rows, 0), [0.0, 120.0, 240.0], atol=1e-9)
    assert np.allclose(ray_angles_deg(rows, 1), [60.0, 180.0, 300.0], atol=1e-9)


def test_separatrix_root_search_keeps_the_90_degree_root_when_b_y_is_zero():
    # a = y, b = x: b_y = 0, the cubic in tan θ degenerates; θ = 90° is a root
    out = np.empty(3)
    n = T.separatrix_angles(0.0, 1.0, 1.0, 0.0, out)
    roots = np.sort(np.degrees(out[:n]))
    # f(θ) = cos θ cos 2θ − sin θ sin 2θ = cos 3θ: roots 30°, 90°, 150°
    assert np.allclose(roots, [30.0, 90.0, 150.0], atol=1e-9)


def test_separatrix_roots_match_a_dense_scan_for_random_gradients():
    rng = np.random.default_rng(11)
    th = np.linspace(0.0, np.pi, 100001)[:-1]
    c, s = np.cos(th), np.sin(th)
    out = np.empty(3)
    for ax, ay, bx, by in rng.normal(size=(300, 4)):
        f = (bx * c + by * s) * np.cos(2 * th) - (ax * c + ay * s) * np.sin(2 * th)
        fe = np.append(f, -f[0])  # f(π) = −f(0)
        expected = th[np.flatnonzero(np.sign(fe[1:]) != np.sign(fe[:-1]))]
        n = T.separatrix_angles(ax, ay, bx, by, out)
        assert n in (1, 3)
        assert n == len(expected)
        assert np.abs(np.sort(out[:n]) - expected).max() <= 4e-5
        # three roots for a trisector (δ < 0); a wedge has one or three
        if ax * by - ay * bx < 0:
            assert n == 3


def sine_field(t=3.0):
    """Deviator (a, b) = (sin x, sin y): zeros at (kπ, lπ), δ = cos x cos y: a wedge where k + l is
    even, a trisector where it is odd."""
    return lambda x, y: tensors_from_deviator(np.sin(x), np.sin(y), t + 0 * x)


SINE_BOX = (-0.5, -0.5, 2 * np.pi + 0.5, np.pi + 0.5)
SINE_POINTS = np.array([(k * np.pi, l * np.pi) for k in range(3) for l in range(2)])
SINE_KINDS = np.array([(k + l) % 2 for k in range(3) for l in range(2)])  # 0 wedge, 1 trisector


def match_points(found, expected):
    """Index of the nearest found point for every expected point, and the distances."""
    d = np.hypot(found[None, :, 0] - expected[:, None, 0], found[None, :, 1] - expected[:, None, 1])
    j = np.argmin(d, axis=1)
    return j, d[np.arange(len(expected)), j]


@pytest.mark.parametrize("kind,tol", [("function", 1e-9), ("p1", 2e-3), ("grid", 2e-3)])
def test_several_points_of_both_kinds(kind, tol):
    fn = sine_field()
    if kind == "function":
        field = FunctionField(fn, SINE_BOX)
    elif kind == "p1":
        V, tris = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 151, 81, jitter=0.2)
        field = P1Field(V, tris, fn(V[:, 0], V[:, 1]))
    else:
        V, _ = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 151, 81)
        field = GridField(
            fn(V[:, 0], V[:, 1]).reshape(81, 151, 3),
            origin=SINE_BOX[:2],
            spacing=((SINE_BOX[2] - SINE_BOX[0]) / 150, (SINE_BOX[3] - SINE_BOX[1]) / 80),
        )
    topo = T.compute_topology(field)
    pts, kinds = topo["degenerate_points"], topo["degenerate_kind"]
    assert len(pts) == 6
    j, d = match_points(pts, SINE_POINTS)
    assert len(set(j.tolist())) == 6
    assert d.max() <= tol
    assert np.array_equal(kinds[j], SINE_KINDS)
    # separatrices: 3 + 3 rays per trisector; wedges of sin/sin (a_x = ±b_y) have one root
    per_point = np.bincount(topo["separatrix_point"], minlength=6)[j]
    assert np.array_equal(per_point, np.where(SINE_KINDS == 1, 6, 2))
    assert family_direction_error(field, topo["separatrix_seeds"], rho=1e-4).max() <= 2e-3


def test_isolation_is_the_metric_distance_to_the_nearest_point_and_filters_seeds():
    fn = sine_field()  # t = 3: h = 1/√3 at the points, π apart
    V, tris = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 151, 81, jitter=0.2)
    field = P1Field(V, tris, fn(V[:, 0], V[:, 1])).with_size_scale(3.0)  # h = √3
    topo = T.compute_topology(field)
    assert np.allclose(topo["degenerate_isolation"], np.pi / np.sqrt(3.0), rtol=2e-3)
    assert np.allclose(T.compute_topology(field.with_size_scale(1.0))["degenerate_isolation"], 4.0)  # capped
    assert len(T.separatrix_seeds(field, topo=topo, min_isolation=1.5)[0]) == 24
    assert len(T.separatrix_seeds(field, topo=topo, min_isolation=2.0)[0]) == 0
    with pytest.raises(ParameterError, match="min_isolation"):
        T.separatrix_seeds(field, topo=topo, min_isolation=-1)


def test_isolation_equals_the_brute_force_nearest_neighbour_on_clusters():
    """point_isolation's boxes (small first, then the full reach) give exactly the brute-force
    nearest distance in units of h, capped at the reach: dense clusters (the noise of an image
    metric), sparse points, and points beyond the reach of every other."""
    rng = np.random.default_rng(5)
    centres = rng.uniform(0, 10, (40, 2))
    pts = np.concatenate(
        [centres[rng.integers(0, 40, 3000)] + rng.normal(0, 0.01, (3000, 2)), rng.uniform(0, 10, (300, 2))]
    )
    pts = np.concatenate([pts, [[30.0, 30.0], [-20.0, 5.0]]])  # alone: capped at the reach
    h = 0.2  # a constant metric
    field = P1Field(
        np.array([[-30.0, -30.0], [40.0, -30.0], [40.0, 40.0], [-30.0, 40.0]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
        np.tile([1 / h**2, 0.0, 1 / h**2], (4, 1)),
    )
    got = T.point_isolation(field, pts)
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    want = np.minimum(d.min(axis=1) / h, 4.0)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    # every box settles some points: nearer than 1/8, 1/2, the reach, and none within it
    assert [int(((want >= a) & (want < b)).sum() > 0) for a, b in ((0, 0.125), (0.125, 0.5), (0.5, 4), (4, 5))] == [
        1
    ] * 4


def pair_field(eps, t=1.0, b_of=lambda x, y: y):
    """Deviator a = x² − eps², b = b_of(x, y) on [−3, 3]², trace t: zeros at (±eps, 0), h = 1/√t.
    With b = y, δ = 2x: a wedge at +eps and a trisector at −eps; with b = x·y, δ = 2x²: two wedges."""
    fn = lambda x, y: tensors_from_deviator(x * x - eps * eps, b_of(x, y), t + 0 * x)  # noqa: E731
    return FunctionField(fn, (-3.0, -3.0, 3.0, 3.0))


@pytest.mark.parametrize("eps,cancelled", [(0.3, True), (0.45, True), (0.55, False), (1.5, False)])
def test_close_wedge_trisector_pairs_cancel_and_are_not_seeded(eps, cancelled):
    field = pair_field(eps)  # h = 1: the pair is 2·eps metric units apart
    topo = T.compute_topology(field)
    pts, kinds = topo["degenerate_points"], topo["degenerate_kind"]
    order = np.argsort(pts[:, 0])
    assert np.abs(pts[order] - [[-eps, 0.0], [eps, 0.0]]).max() < 1e-9
    assert kinds[order].tolist() == [T.TRISECTOR, T.WEDGE]
    partner = topo["degenerate_partner"]
    seeds, _ = T.separatrix_seeds(field, topo=topo)
    if cancelled:
        assert sorted(partner.tolist()) == [0, 1] and partner[partner[0]] == 0
        assert len(seeds) == 0 and T.topology_summary(topo)["cancelled_pairs"] == 1
    else:
        assert partner.tolist() == [-1, -1] and len(seeds) == len(topo["separatrix_seeds"]) > 0
    # the paper's seeding: nothing cancels
    paper, _ = T.separatrix_seeds(field, cancel_distance=0.0)
    assert len(paper) == len(topo["separatrix_seeds"])


def test_points_of_the_same_kind_never_cancel():
    field = pair_field(0.2, b_of=lambda x, y: x * y)
    topo = T.compute_topology(field)
    assert topo["degenerate_kind"].tolist() == [T.WEDGE, T.WEDGE]
    assert topo["degenerate_partner"].tolist() == [-1, -1]


def test_cancellation_is_greedy_closest_first_and_scales_with_the_metric():
    # four points on a line: T at −1.2, W at −0.5, T at 0.3, W at 1.5 (δ alternates); h = 1/√t
    roots = np.array([-1.2, -0.5, 0.3, 1.5])
    fn = lambda x, y: tensors_from_deviator(np.prod([x - r for r in roots], axis=0), y, 1.0 + 0 * x)  # noqa: E731
    field = FunctionField(fn, (-3.0, -3.0, 3.0, 3.0))
    topo = T.compute_topology(field)
    order = np.argsort(topo["degenerate_points"][:, 0])
    assert np.abs(topo["degenerate_points"][order, 0] - roots).max() < 1e-9
    partner = topo["degenerate_partner"]
    rank = np.empty(4, int)
    rank[order] = np.arange(4)
    # gaps 0.7, 0.8, 1.2 metric units: (−1.2, −0.5) first; (0.3, 1.5) is 1.2 apart: kept
    assert [rank[partner[order[k]]] if partner[order[k]] >= 0 else -1 for k in range(4)] == [1, 0, -1, -1]
    # the same field with sizes twice as large (M/4): every gap is below one unit, two pairs cancel
    big = FunctionField(lambda x, y: 0.25 * fn(x, y), (-3.0, -3.0, 3.0, 3.0))
    p2 = T.cancel_pairs(big, topo["degenerate_points"], topo["degenerate_kind"])
    assert [rank[p2[order[k]]] if p2[order[k]] >= 0 else -1 for k in range(4)] == [1, 0, 3, 2]
    with pytest.raises(ParameterError, match="cancel distance"):
        T.cancel_pairs(field, topo["degenerate_points"], topo["degenerate_kind"], -1.0)


def _greedy_all_pairs(field, xy, kinds, c):
    """Reference: greedy closest-first matching over every opposite-kind pair closer than c."""
    m = field.metric(xy)
    h = 1.0 / np.sqrt(0.5 * (m[:, 0] + m[:, 2]))
    i, j = np.triu_indices(len(xy), 1)
    d = 0.5 * np.hypot(*(xy[i] - xy[j]).T) * (1.0 / h[i] + 1.0 / h[j])
    keep = (kinds[i] != kinds[j]) & (d < c)
    partner = np.full(len(xy), -1)
    for k in np.argsort(d[keep], kind="stable"):
        a, b = i[keep][k], j[keep][k]
        if partner[a] < 0 and partner[b] < 0:
            partner[a], partner[b] = b, a
    return partner


@pytest.mark.parametrize("c", [0.3, 1.0, 2.5])
def test_cancellation_in_distance_bands_equals_greedy_over_all_pairs(c):
    # a clustered cloud (noise-like) in the graded isotropic metric of Eq. 11: many pairs per
    # point, distances spread over every band of CANCEL_BANDS
    rng = np.random.default_rng(3)
    centres = rng.uniform([0.5, 0.5], [6.5, 8.5], (40, 2))
    xy = np.clip(centres[rng.integers(0, 40, 600)] + rng.normal(0.0, 0.15, (600, 2)), 0.0, [7.0, 9.0])
    kinds = np.where(rng.random(600) < 0.5, T.WEDGE, T.TRISECTOR)
    field = AnalyticField("eq11")
    partner = T.cancel_pairs(field, xy, kinds, c)
    assert (partner >= 0).sum() > 100
    assert partner.tolist() == _greedy_all_pairs(field, xy, kinds, c).tolist()


def test_poincare_index_agrees_with_delta_classification():
    fn = sine_field()
    V, tris = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 61, 31, jitter=0.25, seed=7)
    field = P1Field(V, tris, fn(V[:, 0], V[:, 1]))
    bg = T.background_for(field)
    index = T.poincare_index(bg)
    pts, grad, cell = T.locate_degenerate_points(field, bg)
    kind, _, _ = T.classify(grad)
    assert len(pts) == 6
    assert np.array_equal(index[cell], np.where(kind == T.WEDGE, 0.5, -0.5))
    others = np.ones(len(index), bool)
    others[cell] = False
    assert np.all(index[others] == 0.0)
    # many random linear fields: the index of the one triangle agrees with the sign of δ
    rng = np.random.default_rng(3)
    tri_v = np.array([[0.0, 0.0], [1.0, 0.1], [0.2, 0.9]])
    agree = 0
    for _ in range(200):
        g = rng.normal(size=4)
        q = rng.dirichlet([1, 1, 1]) @ tri_v
        f = P1Field(tri_v, [[0, 1, 2]], rotated_linear(tri_v[:, 0], tri_v[:, 1], q, 0.0, *g))
        b = T.background_for(f)
        p, gr, c = T.locate_degenerate_points(f, b)
        assert len(p) == 1 and np.hypot(*(p[0] - q)) <= 1e-9
        k, _, _ = T.classify(gr)
        assert T.poincare_index(b)[0] == (0.5 if k[0] == T.WEDGE else -0.5)
        agree += 1
    assert agree == 200


def test_unstable_points_are_flagged_and_not_seeded():
    # a = x, b = 1e-5·x + 1e-6·y: δ tiny compared with |∇a|²
    fn = lambda x, y: rotated_linear(x, y, P0, 0.0, 1.0, 0.0, 1e-5, 1e-6)  # noqa: E731
    V, tris = grid_mesh(-1, 1, -1, 1, 12, 11, jitter=0.2)
    field = P1Field(V, tris, fn(V[:, 0], V[:, 1]))
    topo = T.compute_topology(field)
    assert topo["degenerate_unstable"].tolist() == [1]
    assert abs(topo["degenerate_delta"][0]) < T.DEFAULT_UNSTABLE_TOL
    seeds, arrays = T.separatrix_seeds(field)
    assert len(seeds) == 0 and len(arrays["separatrix_seeds"]) > 0
    seeds_all, _ = T.separatrix_seeds(field, include_unstable=True)
    assert len(seeds_all) == len(arrays["separatrix_seeds"])


def test_log_interpolated_p1_points_are_exact_zeros_of_the_log_deviator():
    fn = sine_field(t=4.0)
    V, tris = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 41, 21, jitter=0.2)
    field = P1Field(V, tris, fn(V[:, 0], V[:, 1]), interpolation="log")
    pts = T.compute_topology(field)["degenerate_points"]
    assert len(pts) == 6
    m = field.metric(pts)
    aniso = np.hypot(0.5 * (m[:, 0] - m[:, 2]), m[:, 1]) / (0.5 * (m[:, 0] + m[:, 2]))
    assert aniso.max() <= 1e-12


def test_seeds_are_deterministic():
    field = FunctionField(sine_field(), SINE_BOX)
    s1, t1 = T.separatrix_seeds(field)
    s2, t2 = T.separatrix_seeds(field)
    assert np.array_equal(s1, s2)
    assert set(t1) == set(t2)
    for k in t1:
        assert np.array_equal(t1[k], t2[k])
    assert s1.shape == (6 * 3 + 2 * 3, 5)


# ----------------------------------------------------------------------------------------------
# degenerate curves
# ----------------------------------------------------------------------------------------------
def eq13_sizes(points):
    h1 = np.array([h1_eq13(x) for x in points[:, 0]])
    h2 = np.array([h2_eq13(y) for y in points[:, 1]])
    return h1, h2


def test_eq13_degenerate_curves_are_accurate_and_complete():
    field = AnalyticField("eq13")
    topo = T.compute_topology(field)
    assert len(topo["degenerate_points"]) == 0
    pts, off = topo["degenerate_curves_points"], topo["degenerate_curves_offsets"]
    assert len(off) >= 2 and off[0] == 0 and off[-1] == len(pts) and np.all(np.diff(off) >= 2)
    h1, h2 = eq13_sizes(pts)
    assert np.all(np.abs(h1 - h2) <= 1e-3 * np.minimum(h1, h2))
    # complete: every sign change of h1(x) − h2(y) on a fine probe grid is near a curve
    xs, ys = np.linspace(0, 7, 281), np.linspace(0, 9, 361)
    H1 = np.array([h1_eq13(x) for x in xs])
    H2 = np.array([h2_eq13(y) for y in ys])
    D = H1[None, :] - H2[:, None]
    jj, ii = np.nonzero(np.sign(D[:, 1:]) != np.sign(D[:, :-1]))
    probe = np.stack([0.5 * (xs[ii] + xs[ii + 1]), ys[jj]], axis=1)
    dist = np.array([np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1]).min() for q in probe])
    seg = np.hypot(*np.diff(pts, axis=0).T).max()
    assert dist.max() <= 0.025 + seg
    # the paper's Fig. 7: the curve passes through the diagonal points where h1 = h2 by symmetry
    for q in [(1.0, 1.0), (6.0, 8.0)]:
        assert np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1]).min() <= seg


def distance_to_polylines(p, pts, offsets):
    """Euclidean distance from each point p (n, 2) to the nearest segment of the polylines."""
    best = np.full(len(p), np.inf)
    for c in range(len(offsets) - 1):
        q = pts[offsets[c] : offsets[c + 1]]
        a, ab = q[:-1], q[1:] - q[:-1]
        t = ((p[:, None, :] - a[None]) * ab[None]).sum(2) / np.maximum((ab**2).sum(1), 1e-300)[None]
        foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
        best = np.minimum(best, np.hypot(*(p[:, None, :] - foot).transpose(2, 0, 1)).min(axis=1))
    return best


def test_eq13_lines_end_cleanly_at_the_degenerate_curves():
    """Paper §4.1 (Fig. 6): across h1(x) = h2(y) the major family swaps directions; the paper's lines
    were stopped early there by perpendicular lines of the same family (proximity). Here they run
    up to the curve and stop on the anisotropy (separatrices start there: seed_end), and proximity stops are
    rare."""
    from engine.placement import trace
    from engine.stops import STOP_ANISOTROPY, STOP_DIRECTION, STOP_DOMAIN, STOP_PROXIMITY, STOP_SEED_END

    field = AnalyticField("eq13")
    pm = trace(field, seed=0)
    cp, co = pm.extras["degenerate_curves_points"], pm.extras["degenerate_curves_offsets"]
    assert len(co) - 1 >= 1
    ends = np.concatenate([pm.points[pm.offsets[:-1]], pm.points[pm.offsets[1:] - 1]])
    why = np.concatenate([pm.stop_reason[:, 0], pm.stop_reason[:, 1]])
    m = field.metric(ends)
    h = 1.0 / np.sqrt(np.maximum(m[:, 0], m[:, 2]))  # the smaller size at each end
    d = distance_to_polylines(ends, cp, co) / h
    near = d < 1.0
    assert near.sum() >= 0.5 * len(ends)  # the curves are where lines end
    clean = np.isin(why, [STOP_ANISOTROPY, STOP_DIRECTION, STOP_DOMAIN, STOP_SEED_END])
    assert clean[near].mean() >= 0.95, dict(zip(*np.unique(why[near], return_counts=True)))
    # a line that stops on the anisotropy does so at a curve, not before it
    aniso = why == STOP_ANISOTROPY
    assert aniso.any() and d[aniso].max() <= 0.5
    assert (why == STOP_PROXIMITY).mean() <= 0.05


def test_rotated_diagonal_p1_metric_has_exact_degenerate_curves():
    # b ≡ 0 on a P1 mesh: M = diag(1 + x², 1 + y²)·(…); a = 0 on |x| = |y|
    V, tris = grid_mesh(-1, 1, -1, 1, 23, 19, jitter=0.2)
    m = np.stack([1.5 + V[:, 0] ** 2, 0 * V[:, 0], 1.5 + V[:, 1] ** 2], axis=1)
    field = P1Field(V, tris, m)
    topo = T.compute_topology(field)
    pts = topo["degenerate_curves_points"]
    assert len(pts) > 20 and len(topo["degenerate_points"]) == 0
    mm = field.metric(pts)
    assert np.abs(mm[:, 0] - mm[:, 2]).max() <= 1e-12 * mm[:, 0].max()
    assert np.abs(np.abs(pts[:, 0]) - np.abs(pts[:, 1])).max() <= 0.05


def test_the_rim_of_an_exactly_isotropic_area_is_not_a_degenerate_curve():
    # isotropic (a = b = 0 exactly) for x <= 0.5, a deviator turning with y beyond
    V, tris = grid_mesh(0, 1, 0, 1, 21, 21)
    x, y = V[:, 0], V[:, 1]
    w = np.maximum(x - 0.5, 0.0)
    field = P1Field(V, tris, tensors_from_deviator(-w * (1 + y), w * (0.3 + y * y), 2.0 + 0 * x))
    topo = T.compute_topology(field)
    assert len(topo["degenerate_curves_offsets"]) == 1
    assert float(topo["isotropic_area_share"]) == pytest.approx(0.5, abs=0.03)


def test_no_curves_for_generic_or_uniformly_anisotropic_fields():
    for field in (AnalyticField("eq12"), FunctionField(sine_field(), SINE_BOX)):
        topo = T.compute_topology(field)
        assert len(topo["degenerate_curves_offsets"]) == 1
        assert len(topo["degenerate_curves_points"]) == 0


# ----------------------------------------------------------------------------------------------
# isotropic regions
# ----------------------------------------------------------------------------------------------
def test_eq11_is_one_isotropic_region_covering_the_domain_with_a_message():
    topo = T.compute_topology(AnalyticField("eq11"))
    pts, off = topo["isotropic_regions_points"], topo["isotropic_regions_offsets"]
    assert len(off) == 2
    assert float(topo["isotropic_area_share"]) == pytest.approx(1.0, abs=1e-12)
    assert T.ring_areas(pts, off)[0] == pytest.approx(63.0, rel=1e-12)
    assert np.array_equal(pts[0], pts[-1])
    msg = T.isotropy_message(topo)
    assert msg and "--eps" in msg and "smooth" in msg and "isotropic everywhere" in msg


def test_eq12_has_no_isotropic_region_and_no_message():
    topo = T.compute_topology(AnalyticField("eq12", eps=0.01))
    assert len(topo["isotropic_regions_offsets"]) == 1
    assert float(topo["isotropic_area_share"]) == 0.0
    assert T.isotropy_message(topo) is None
    # with a threshold above its anisotropy (about 0.00995) it is isotropic everywhere
    topo = T.compute_topology(AnalyticField("eq12", eps=0.01), min_anisotropy=0.02)
    assert float(topo["isotropic_area_share"]) == pytest.approx(1.0)


def annulus_field(r1, r2, k=0.5, t=2.0):
    """Isotropic exactly where r1 < ρ < r2 (ρ the distance to the origin), anisotropic elsewhere."""

    def fn(x, y):
        rho = np.hypot(x, y)
        a = k * (np.maximum(r1 - rho, 0.0) + np.maximum(rho - r2, 0.0))
        return tensors_from_deviator(a, 0.3 * a, t + 0 * x)

    return fn


@pytest.mark.parametrize("kind", ["function", "p1"])
def test_isotropic_annulus_rings_orientation_and_area_share(kind):
    r1, r2, tau = 0.3, 0.7, 1e-3
    fn = annulus_field(r1, r2)
    if kind == "function":
        field = FunctionField(fn, (-1, -1, 1, 1))
    else:
        V, tris = grid_mesh(-1, 1, -1, 1, 161, 161, jitter=0.2)
        field = P1Field(V, tris, fn(V[:, 0], V[:, 1]))
    topo = T.compute_topology(field, min_anisotropy=tau)
    pts, off = topo["isotropic_regions_points"], topo["isotropic_regions_offsets"]
    areas = T.ring_areas(pts, off)
    assert len(areas) == 2
    outer, inner = areas.max(), areas.min()
    # the threshold band widens the annulus by τ·t / (k·√(1 + 0.3²)) on each side
    w = tau * 2.0 / (0.5 * np.hypot(1, 0.3))
    # (P1: the interpolant of the kinked |ρ − r| is above it within a cell, so the band is narrower)
    rel = 2e-3 if kind == "function" else 1e-2
    assert outer == pytest.approx(np.pi * (r2 + w) ** 2, rel=rel)
    assert inner == pytest.approx(-np.pi * (r1 - w) ** 2, rel=2.5 * rel)
    share = float(topo["isotropic_area_share"])
    assert share == pytest.approx((outer + inner) / 4.0, rel=1e-9)
    # ring vertices sit on r/t = τ
    on = pts[np.hypot(pts[:, 0], pts[:, 1]) < 0.99]
    m = field.metric(on)
    aniso = np.hypot(0.5 * (m[:, 0] - m[:, 2]), m[:, 1]) / (0.5 * (m[:, 0] + m[:, 2]))
    assert np.abs(aniso - tau).max() <= 1e-9
    msg = T.isotropy_message(topo)
    assert msg is not None and f"{100 * share:.1f}%" in msg


def test_isotropic_region_touching_the_boundary_is_closed_along_it():
    # r/t = max(x − 0.25, 0) on [0, 1]²: isotropic (< 0.01) for x < 0.26, one CCW ring of area 0.26
    fn = lambda x, y: tensors_from_deviator(np.maximum(x - 0.25, 0.0), 0 * x, 1.0 + 0 * x)  # noqa: E731
    field = FunctionField(fn, (0, 0, 1, 1))
    topo = T.compute_topology(field, min_anisotropy=1e-2)
    pts, off = topo["isotropic_regions_points"], topo["isotropic_regions_offsets"]
    assert len(off) == 2
    assert T.ring_areas(pts, off)[0] == pytest.approx(0.26, rel=1e-9)
    assert float(topo["isotropic_area_share"]) == pytest.approx(0.26, rel=1e-9)
    assert len(pts) <= 8  # straight boundary runs are simplified


def test_structured_grid_neighbours_match_the_generic_ones():
    from engine.fields import triangle_neighbours

    for nx, ny in [(2, 2), (3, 2), (5, 4), (7, 9)]:
        assert np.array_equal(T.grid_neighbours(nx, ny), triangle_neighbours(grid_triangles(ny, nx)))


def test_the_graded_background_does_not_refine_with_the_size_scale():
    """M/s² has the eigenvectors and degenerate points of M: the background that finds them is
    the same at every size scale (at 0.25 it had 16 times the nodes), its tensors the scaled ones."""
    base = T.graded_background(AnalyticField("eq13"))
    for s in (0.25, 3.0):
        bg = T.graded_background(AnalyticField("eq13", size_scale=s))
        assert np.allclose(bg.nodes, base.nodes, rtol=1e-12, atol=0) and np.array_equal(bg.triangles, base.triangles)
        assert np.allclose(bg.tensors * s * s, base.tensors)
    curves = T.compute_topology(AnalyticField("eq13"))["degenerate_curves_points"]
    scaled = T.compute_topology(AnalyticField("eq13", size_scale=0.25))["degenerate_curves_points"]
    assert len(curves) > 100 and scaled.shape == curves.shape and np.allclose(scaled, curves)


def test_bad_parameters_raise_parameter_errors():
    field = AnalyticField("eq12")
    with pytest.raises(ParameterError, match="min_anisotropy"):
        T.compute_topology(field, min_anisotropy=0.0)
    with pytest.raises(ParameterError, match="min_anisotropy"):
        T.compute_topology(field, min_anisotropy=1.5)
    with pytest.raises(ParameterError, match="cells per size"):
        T.graded_background(field, cells_per_size=0)


def test_inputs_are_not_modified():
    V, tris = grid_mesh(-1, 1, -1, 1, 12, 11, jitter=0.2)
    m = rotated_linear(V[:, 0], V[:, 1], P0, 0.3, *TRISECTOR_GRAD)
    field = P1Field(V, tris, m)
    before = [a.copy() for a in (field.vertices, field.triangles, field.tensors)]
    T.compute_topology(field)
    for a, b in zip(before, (field.vertices, field.triangles, field.tensors)):
        assert np.array_equal(a, b)


# ----------------------------------------------------------------------------------------------
# command line
# ----------------------------------------------------------------------------------------------
def run_cli(*args, tmp_path):
    return helpers.run_engine(*args, cwd=tmp_path)


def test_cli_topology_writes_the_npz_arrays(tmp_path):
    out = tmp_path / "eq13.npz"
    r = run_cli("topology", "eq13", "-o", str(out), tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    with np.load(out) as z:
        for key, dtype in [
            ("degenerate_points", np.float64),
            ("degenerate_kind", np.int8),
            ("degenerate_curves_points", np.float64),
            ("degenerate_curves_offsets", np.int64),
            ("isotropic_regions_points", np.float64),
            ("isotropic_regions_offsets", np.int64),
        ]:
            assert z[key].dtype == dtype, key
        assert z["degenerate_points"].shape == (0, 2)
        assert len(z["degenerate_curves_offsets"]) - 1 == summary["degenerate_curves"] >= 1
        meta = json.loads(str(z["meta"]))
        assert meta["source"]["name"] == "eq13"


def test_cli_eq11_reports_the_isotropy_message(tmp_path):
    out = tmp_path / "eq11.npz"
    r = run_cli("topology", "eq11", "-o", str(out), tmp_path=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["isotropic_area_share"] == pytest.approx(1.0)
    assert any("--eps" in m for m in summary["messages"])


def test_cli_errors_exit_2_without_output(tmp_path):
    out = tmp_path / "x.npz"
    r = run_cli("topology", "eq13", "-o", str(out), "--min-anisotropy", "2", tmp_path=tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("error:") and "min_anisotropy" in r.stderr
    assert not out.exists()
    r = run_cli("topology", "eq13", "-o", str(tmp_path / "nodir" / "x.npz"), tmp_path=tmp_path)
    assert r.returncode == 2 and "does not exist" in r.stderr


# ----------------------------------------------------------------------------------------------
# separatrices in the pseudo-mesh (engine.placement.trace)
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sine_p1_traces():
    from engine.placement import trace

    fn = sine_field()
    V, tris = grid_mesh(SINE_BOX[0], SINE_BOX[2], SINE_BOX[1], SINE_BOX[3], 61, 31, jitter=0.2)
    field = P1Field(V, tris, fn(V[:, 0], V[:, 1])).with_size_scale(0.3)
    return field, trace(field, seed=3), trace(field, seed=3)


def _separatrix_lengths(pm):
    sep = np.flatnonzero(pm.line_origin == 1)
    return sep, pm.arclength[pm.offsets[sep + 1] - 1] - pm.arclength[pm.offsets[sep]]


def _seeds_of_lines(pm, lines, seeds):
    """Row of ``seeds`` (x, y, family, dx, dy) each line of ``lines`` starts from: same family,
    same start, leaving along the seed's direction (asserted)."""
    rows = []
    for i in lines:
        line = pm.line(i)
        assert len(line) >= 2
        first = line[1] - line[0]
        step = np.hypot(*first)
        d0 = np.hypot(*(seeds[:, :2] - line[0]).T)
        cosang = (seeds[:, 3:5] @ first) / step
        k = int(np.argmax(np.where((seeds[:, 2] == pm.family[i]) & (d0 <= 1e-9), cosang, -2.0)))
        assert d0[k] <= 1e-9 and cosang[k] >= np.cos(np.radians(5.0))
        rows.append(k)
    return np.array(rows, np.int64)


def test_separatrices_shorter_than_min_line_length_are_dropped(sine_p1_traces):
    """min_line_length drops every shorter line, separatrices too: with it at 0 all 24 half-lines
    are drawn, four of them 0.06-unit stubs that stop at once; by default exactly those go."""
    from engine.placement import trace

    field, pm, _ = sine_p1_traces
    seeds, _ = T.separatrix_seeds(field)
    every = trace(field, seed=3, min_line_length=0.0)
    sep_all, len_all = _separatrix_lengths(every)
    assert len(sep_all) == len(seeds) == 24
    short = set(_seeds_of_lines(every, sep_all[len_all < 0.5], seeds).tolist())
    assert len(short) == 4
    sep, lengths = _separatrix_lengths(pm)
    assert lengths.min() >= 0.5 == pm.params["min_line_length"]
    drawn = set(_seeds_of_lines(pm, sep, seeds).tolist())
    assert drawn == set(range(len(seeds))) - short


def test_separatrix_lines_start_at_their_point_along_their_direction(sine_p1_traces):
    field, pm, _ = sine_p1_traces
    seeds, topo = T.separatrix_seeds(field)
    assert len(seeds) == 24
    assert np.array_equal(pm.extras["degenerate_points"], topo["degenerate_points"])
    sep = np.flatnonzero(pm.line_origin == 1)
    assert len(sep) == len(seeds) - 4  # the four shorter than min_line_length (the test above)
    points = topo["degenerate_points"]
    owner = topo["separatrix_point"]
    rows = _seeds_of_lines(pm, sep, seeds)  # same family, same start, leaving along its direction
    for i, k in zip(sep, rows):
        line = pm.line(i)
        # within one step of its degenerate point
        assert np.hypot(*(line[0] - points[owner[k]])) <= np.hypot(*(line[1] - line[0]))
    assert len(set(rows.tolist())) == len(sep)


def test_seeding_from_separatrices_is_deterministic(sine_p1_traces):
    _, a, b = sine_p1_traces
    assert np.array_equal(a.points, b.points)
    assert np.array_equal(a.offsets, b.offsets)
    assert np.array_equal(a.line_origin, b.line_origin)
    assert (a.line_origin == 1).sum() == 20


# ----------------------------------------------------------------------------------------------
# crossings of degenerate curves (issue 16: Fig. 7's X at (3.5, 4.5) was a V over a ^)
# ----------------------------------------------------------------------------------------------
def test_eq13_degenerate_curves_cross_where_they_meet():
    topo = T.compute_topology(AnalyticField("eq13"))
    pts = topo["degenerate_curves_points"]
    for q in [(3.5, 4.5), (5.0, 7.0), (2.0, 2.0)]:
        d = np.hypot(pts[:, 0] - q[0], pts[:, 1] - q[1])
        assert (d <= 1e-3).sum() >= 2, f"the curves do not meet at {q}: nearest vertices {np.sort(d)[:3]}"
    h1, h2 = eq13_sizes(pts)
    assert np.all(np.abs(h1 - h2) <= 1e-3 * np.minimum(h1, h2))  # still on h1 = h2


def _hyperbola_grid(c):
    """A grid metric whose deviator is (x·y − c, 0): degenerate curves x·y = c (the axes for c = 0)."""
    from engine.fields import GridField

    xs = -1.03 + 0.1 * np.arange(21)
    ys = -0.97 + 0.1 * np.arange(21)
    X, Y = np.meshgrid(xs, ys)
    a = X * Y - c
    return GridField(np.stack([2.0 + a, np.zeros_like(a), 2.0 - a], axis=-1), origin=(xs[0], ys[0]), spacing=(0.1, 0.1))


def test_crossing_curves_are_joined_and_a_real_gap_is_kept():
    pts, off = T.degenerate_curves(_hyperbola_grid(0.0))
    assert np.hypot(pts[:, 0], pts[:, 1]).min() <= 1e-6  # the axes cross at the origin
    assert np.all(np.abs(pts[:, 0] * pts[:, 1]) <= 1e-9)
    c = 0.003  # branches 2·√(2c) ≈ 0.15 apart (1.5 cells)
    pts, off = T.degenerate_curves(_hyperbola_grid(c))
    assert np.all(np.abs(pts[:, 0] * pts[:, 1] - c) <= 1e-9)  # nothing moved off the curves
    assert np.hypot(pts[:, 0], pts[:, 1]).min() >= 0.9 * np.sqrt(2 * c)
