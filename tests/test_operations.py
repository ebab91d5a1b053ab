"""Metric operations (engine.operations): Eq. 5, normalisation, Eq. 14, gradation, intersection."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from engine import operations as ops
from engine.errors import MetricError, ParameterError


def rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def rows(mats):
    m = np.asarray(mats).reshape(-1, 2, 2)
    return np.column_stack([m[:, 0, 0], m[:, 0, 1], m[:, 1, 1]])


def mats(r):
    r = np.asarray(r)
    return np.stack([np.stack([r[:, 0], r[:, 1]], -1), np.stack([r[:, 1], r[:, 2]], -1)], -2)


def psd(a, ref, tol=1e-9):
    """All rows of a (rows) positive semi-definite, tolerance relative to the rows of ref."""
    scale = np.abs(ref).max(axis=1)
    return (a[:, 0] >= -tol * scale) & (a[:, 2] >= -tol * scale) & (a[:, 0] * a[:, 2] - a[:, 1] ** 2 >= -tol * scale**2)


def mesh(n=12, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 1, (n * n, 2))
    return p, Delaunay(p).simplices.astype(np.int64)


# ---------------------------------------------------------------------------- Eq. 5
def test_eq5_on_known_hessians():
    R = rot(0.3)
    H = rows([R @ np.diag([4.0, -1.0]) @ R.T, np.diag([1e6, 0.0]), np.diag([0.0, 0.0])])
    M = ops.metric_from_hessian(H, C=2.0, hmin=0.01, hmax=10.0)
    np.testing.assert_allclose(mats(M)[0], R @ np.diag([8.0, 2.0]) @ R.T, atol=1e-12)
    np.testing.assert_allclose(mats(M)[1], np.diag([1e4, 1e-2]), rtol=1e-12)  # clamped to hmin⁻², hmax⁻²
    np.testing.assert_allclose(mats(M)[2], np.diag([1e-2, 1e-2]), rtol=1e-12)


def test_c_from_error():
    assert ops.c_from_error(0.01) == pytest.approx(2.0 / 9.0 / 0.01)
    with pytest.raises(ParameterError):
        ops.c_from_error(-1)


def test_eq5_parameter_errors():
    H = np.array([[1.0, 0.0, 1.0]])
    with pytest.raises(ParameterError, match="--hmin 2 is larger than --hmax 1"):
        ops.metric_from_hessian(H, 1.0, 2.0, 1.0)
    with pytest.raises(ParameterError, match="--C"):
        ops.metric_from_hessian(H, 0.0, 0.1, 1.0)


def test_normalisation_reaches_the_target_complexity():
    p, t = mesh(20)
    x, y = p[:, 0], p[:, 1]
    H = np.column_stack([2 + 40 * x * x, 3 * x * y, 1 + 10 * y])
    areas = ops.vertex_areas(p, t)
    for p_norm in (1.0, 2.0, np.inf):
        M = ops.normalise_to_complexity(H, areas, 500.0, p_norm)
        assert ops.complexity(M, areas) == pytest.approx(500.0, rel=1e-9)
    # doubling N halves the sizes (M × 2)
    M1 = ops.normalise_to_complexity(H, areas, 500.0)
    M2 = ops.normalise_to_complexity(H, areas, 1000.0)
    np.testing.assert_allclose(M2, 2 * M1, rtol=1e-12)
    # scale invariance: the same metric for c·u
    np.testing.assert_allclose(ops.normalise_to_complexity(7 * H, areas, 500.0), M1, rtol=1e-9)


# ---------------------------------------------------------------------------- smoothing, Eq. 14
def test_smoothing_keeps_a_constant_field_constant():
    p, t = mesh()
    M = np.tile([3.0, 0.4, 1.5], (len(p), 1))
    S = ops.smooth_mesh(p, t, M, 25, 0.5)
    np.testing.assert_allclose(S, M, rtol=1e-13)


def test_smoothing_one_step_is_eq14_and_contracts():
    p, t = mesh(seed=3)
    rng = np.random.default_rng(3)
    M = np.column_stack([rng.uniform(1, 5, len(p)), rng.uniform(-0.5, 0.5, len(p)), rng.uniform(1, 5, len(p))])
    before = M.copy()
    S = ops.smooth_mesh(p, t, M, 1, 0.3)
    assert np.array_equal(M, before)  # input untouched
    edges = ops.mesh_edges(t)
    i = 17
    nb = np.concatenate([edges[edges[:, 0] == i, 1], edges[edges[:, 1] == i, 0]])
    w = 1.0 / np.hypot(*(p[nb] - p[i]).T)
    expected = M[i] + 0.3 * (w[:, None] * (M[nb] - M[i])).sum(0) / w.sum()
    np.testing.assert_allclose(S[i], expected, rtol=1e-13)
    # moves toward the neighbourhood mean: the distance to the weighted mean shrinks by 1 - ω
    mean = (w[:, None] * M[nb]).sum(0) / w.sum()
    np.testing.assert_allclose(np.abs(S[i] - mean), 0.7 * np.abs(M[i] - mean), rtol=1e-12)
    # the spread (max - min) never grows and the result stays SPD
    S10 = ops.smooth_mesh(p, t, M, 10, 0.3)
    assert (np.ptp(S10, axis=0) < np.ptp(M, axis=0)).all()
    assert (np.linalg.eigvalsh(mats(S10)) > 0).all()


def test_smoothing_on_a_pixel_grid():
    g = np.tile([1.0, 0.0, 1.0], (5, 6, 1))
    g[2, 3] = [5.0, 0.0, 5.0]
    s = ops.smooth_grid(g, 1, 0.2)
    assert s[2, 3, 0] == pytest.approx(5.0 + 0.2 * (1.0 - 5.0))
    for j, i in ((1, 3), (3, 3), (2, 2), (2, 4)):
        # node with 4 neighbours, one of them the bump: + ω (5-1)/4
        assert s[j, i, 0] == pytest.approx(1.0 + 0.2 * 4.0 / 4)
    assert s[0, 0, 0] == 1.0
    assert ops.smooth_grid(np.ones((4, 4, 3)), 7, 0.1).tolist() == np.ones((4, 4, 3)).tolist()


def test_smoothing_parameter_checks():
    p, t = mesh(4)
    M = np.tile([1.0, 0.0, 1.0], (len(p), 1))
    with pytest.raises(ParameterError, match="--relax"):
        ops.smooth_mesh(p, t, M, 3, 1.5)
    with pytest.raises(ParameterError, match="--smooth"):
        ops.smooth_mesh(p, t, M, -1, 0.1)


# ---------------------------------------------------------------------------- intersection
def test_intersection():
    A = rows([np.diag([1.0, 4.0])])
    B = rows([np.diag([4.0, 1.0])])
    np.testing.assert_allclose(ops.intersect(A, B), rows([np.diag([4.0, 4.0])]), rtol=1e-12)
    rng = np.random.default_rng(0)
    n = 200
    ra = rows([rot(a) @ np.diag(rng.uniform(0.1, 10, 2)) @ rot(a).T for a in rng.uniform(0, 3, n)])
    rb = rows([rot(a) @ np.diag(rng.uniform(0.1, 10, 2)) @ rot(a).T for a in rng.uniform(0, 3, n)])
    I = ops.intersect(ra, rb)
    # contained in both unit balls: I - A and I - B positive semi-definite, and symmetric in A, B
    assert psd(I - ra, I).all() and psd(I - rb, I).all()
    np.testing.assert_allclose(I, ops.intersect(rb, ra), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ops.intersect(ra, ra), ra, rtol=1e-10)
    # nested: A ≤ 2A gives 2A
    np.testing.assert_allclose(ops.intersect(ra, 2 * ra), 2 * ra, rtol=1e-10)


# ---------------------------------------------------------------------------- gradation
def test_gradation_bounds_growth_along_edges():
    n = 30
    x = np.linspace(0, 1, n)
    p = np.column_stack([x, np.zeros(n)])
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], 1)
    h = np.full(n, 0.5)
    h[0] = 0.001
    M = np.column_stack([h**-2, np.zeros(n), h**-2])
    G, sweeps = ops.gradation(p, edges, M, 1.3)
    hg = G[:, 0] ** -0.5
    assert hg[0] == pytest.approx(0.001)
    assert (np.diff(hg) > 0).all() and hg[-1] <= 0.5 + 1e-12
    # at every edge the growth factor is at most 1 + ℓ_M ln(hgrad)
    ell = (x[1] - x[0]) / hg[:-1]
    assert (hg[1:] <= hg[:-1] * (1 + ell * np.log(1.3)) * (1 + 1e-9)).all()
    # sizes only shrink
    assert (hg <= h + 1e-15).all()


def test_gradation_leaves_a_graded_metric_alone():
    p, t = mesh(8)
    M = np.tile([4.0, 1.0, 3.0], (len(p), 1))
    G, sweeps = ops.gradation(p, ops.mesh_edges(t), M, 1.3)
    assert np.array_equal(G, M) and sweeps == 1
    with pytest.raises(ParameterError, match="--hgrad"):
        ops.gradation(p, ops.mesh_edges(t), M, 0.9)


def test_edge_growth_is_the_size_change_per_metric_unit():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    edges = np.array([[0, 1], [1, 0], [0, 2]])
    # sizes along x: 0.1 at vertex 0, 0.2 at vertex 1 (lengths 10 and 5); along y 0.1 at both
    M = np.array([[100.0, 0.0, 100.0], [25.0, 0.0, 100.0], [100.0, 0.0, 100.0]])
    g = ops.edge_growth(p, edges, M)
    # ℓ_fine / ℓ_coarse = 1 + ℓ_fine ln β: 2 = 1 + 10 ln β
    np.testing.assert_allclose(g, [np.exp(0.1), np.exp(0.1), 1.0])
    tris = np.array([[0, 1, 2]])
    np.testing.assert_allclose(ops.triangle_growth(p, tris, M), [np.exp(0.1)])
    # scaling every size by k scales the metric lengths by 1/k: growth per unit changes
    np.testing.assert_allclose(ops.edge_growth(p, edges[:1], M / 4.0), [np.exp(0.2)])


def test_edge_growth_sees_a_size_across_the_edge_change_along_it():
    """The size across an edge doubling along its 10 metric units is a growth of e^0.1 per unit,
    as the size along it doing so (what gradation bounds: every direction), in either order."""
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    across = np.array([[100.0, 0.0, 100.0], [100.0, 0.0, 25.0]])  # size along x 0.1; across 0.1 -> 0.2
    for edges in (np.array([[0, 1]]), np.array([[1, 0]])):
        np.testing.assert_allclose(ops.edge_growth(p, edges, across), [np.exp(0.1)])
    G, _ = ops.gradation(p, np.array([[0, 1]]), across, 1.05)
    assert ops.edge_growth(p, np.array([[0, 1]]), G)[0] <= 1.05 * (1 + 1e-9)
    assert G[1, 2] > across[1, 2]  # graded across, not along


def test_growth_bins_hold_their_tops():
    from engine.quality import growth_bin

    g = [1.0, 1.2, 1.3, 1.3 * (1 + 1e-7), 1.3 * (1 + 1e-5), 2.0, 3.9, 4.0, 4.1, 1e300, np.nan]
    assert growth_bin(g).tolist() == [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, -1]


def test_gradation_bounds_edge_growth():
    rng = np.random.default_rng(3)
    p, t = mesh(12)
    n = len(p)
    R = [rot(a) for a in rng.uniform(0, np.pi, n)]
    h1, h2 = np.exp(rng.uniform(np.log(0.005), np.log(0.2), (2, n)))
    M = rows([r @ np.diag([a**-2, b**-2]) @ r.T for r, a, b in zip(R, h1, h2)])
    edges = ops.mesh_edges(t)
    before = ops.edge_growth(p, edges, M)
    assert before.max() > 2.0  # random sizes: steep
    for hgrad in (1.3, 2.0):
        G, _ = ops.gradation(p, edges, M, hgrad)
        after = ops.edge_growth(p, edges, G)
        assert after.max() <= hgrad * (1 + 1e-6)
        assert (after >= 1.0).all()
        # the size scale s divides metric lengths by s: the traced metric G / s² grows by up to
        # hgrad^s per its unit (what --hgrad and the add-on's Gradation mean before --size-scale)
        for s in (0.5, 2.0):
            scaled = ops.edge_growth(p, edges, G / s**2)
            assert scaled.max() <= hgrad**s * (1 + 1e-6) and scaled.max() >= hgrad**s * (1 - 1e-3)


# ---------------------------------------------------------------------------- clamping, fix_spd
def test_clamp_sizes_and_anisotropy():
    R = rot(0.7)
    M = rows([R @ np.diag([1e6, 1.0]) @ R.T])
    C = ops.clamp(M, hmin=0.01, hmax=0.5)
    np.testing.assert_allclose(np.linalg.eigvalsh(mats(C))[0], [4.0, 1e4], rtol=1e-9)
    A = ops.clamp(M, max_anisotropy=10)
    np.testing.assert_allclose(np.linalg.eigvalsh(mats(A))[0], [1e4, 1e6], rtol=1e-9)
    np.testing.assert_allclose(mats(A)[0] @ R[:, 0], 1e6 * R[:, 0], rtol=1e-9)  # direction kept


def test_fix_spd():
    M = np.array([[1.0, 0.0, 1.0], [1.0, 2.0, 1.0], [-1.0, 0.0, 3.0]])
    F, changed = ops.fix_spd(M, 0.01)
    assert changed == 2
    assert np.array_equal(F[0], M[0])
    assert (np.linalg.eigvalsh(mats(F)) >= 0.01 - 1e-12).all()
    np.testing.assert_allclose(np.linalg.eigvalsh(mats(F))[1], [0.01, 3.0], rtol=1e-12)
    with pytest.raises(MetricError, match="NaN"):
        ops.fix_spd(np.array([[np.nan, 0, 1.0]]), 0.01)


def test_graph_helpers():
    t = np.array([[0, 1, 2], [0, 2, 3]])
    assert ops.mesh_edges(t).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]]
    assert ops.boundary_vertices(t, 5).tolist() == [True, True, True, True, False]
    assert len(ops.grid_edges(3, 4)) == 3 * 3 + 2 * 4
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    np.testing.assert_allclose(ops.vertex_areas(v, t), [1 / 3, 1 / 6, 1 / 3, 1 / 6])


def test_grid_smoothing_equals_edge_smoothing():
    rng = np.random.default_rng(5)
    g = rng.uniform(1, 3, (6, 7, 3))
    ny, nx = g.shape[:2]
    j, i = np.mgrid[0:ny, 0:nx]
    v = np.column_stack([2.0 * i.ravel(), 0.5 * j.ravel()])
    a = ops.smooth_grid(g, 4, 0.3, spacing=(2.0, 0.5))
    b = ops.smooth(v, ops.grid_edges(ny, nx), g.reshape(-1, 3), 4, 0.3).reshape(ny, nx, 3)
    np.testing.assert_allclose(a, b, rtol=1e-13)
