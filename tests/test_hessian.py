"""Hessian recovery (engine.hessian): exactness, convergence, boundaries, images."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from engine.errors import SourceError
from engine.hessian import hessian_grid, hessian_l2, hessian_lsq, recover_hessian
from engine.operations import boundary_vertices


def jittered_mesh(n, jitter=0.3, seed=0):
    """Delaunay mesh of an (n+1)² grid on [0, 1]², interior points moved by ±jitter·h."""
    rng = np.random.default_rng(seed)
    g = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(g, g)
    p = np.column_stack([X.ravel(), Y.ravel()])
    inner = (p > 0).all(axis=1) & (p < 1).all(axis=1)
    p[inner] += rng.uniform(-jitter / n, jitter / n, (inner.sum(), 2))
    return p, Delaunay(p).simplices.astype(np.int64)


def structured_mesh(n):
    """Type-1 triangulation (all diagonals the same way) of an (n+1)² grid on [0, 1]²."""
    g = np.linspace(0.0, 1.0, n + 1)
    X, Y = np.meshgrid(g, g)
    p = np.column_stack([X.ravel(), Y.ravel()])
    k = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)[:-1, :-1].ravel()
    t = np.concatenate([np.stack([k, k + 1, k + n + 2], 1), np.stack([k, k + n + 2, k + n + 1], 1)])
    return p, t


def quadratic(p):
    x, y = p[:, 0], p[:, 1]
    return 1.0 + 2.0 * x - y + 3.0 * x * x - 1.5 * x * y + 0.7 * y * y, np.array([6.0, -1.5, 1.4])


def test_lsq_exact_for_quadratics_on_unstructured_mesh():
    p, t = jittered_mesh(25)
    u, exact = quadratic(p)
    H, failed = hessian_lsq(p, t, u)
    assert failed == 0
    interior = ~boundary_vertices(t, len(p))
    assert np.abs(H[interior] - exact).max() <= 1e-8
    # boundary vertices use the 2-ring: still exact for a quadratic
    assert np.abs(H[~interior] - exact).max() <= 1e-8


def test_lsq_exact_on_stretched_patches():
    rng = np.random.default_rng(4)
    p = rng.uniform(0, 1, (400, 2))
    p[:, 1] *= 1e-3  # aspect ratio 1000, like a boundary layer
    p[:, 0] += 2.0 * p[:, 1]
    t = Delaunay(p).simplices
    u, exact = quadratic(p)
    H, failed = hessian_lsq(p, t, u)
    assert failed == 0
    assert np.abs(H - exact).max() < 1e-6


def _sin_cos_error(method, n):
    p, t = jittered_mesh(n, seed=n)
    u = np.sin(3 * p[:, 0]) * np.cos(2 * p[:, 1])
    exact = np.column_stack([-9 * u, -6 * np.cos(3 * p[:, 0]) * np.sin(2 * p[:, 1]), -4 * u])
    H, _ = recover_hessian(p, t, u, method)
    interior = ~boundary_vertices(t, len(p))
    e = np.abs(H - exact)[interior]
    return np.sqrt((e**2).mean()), e.max()


def test_lsq_converges_at_first_order_on_sin_cos():
    ns = [20, 40, 80]
    rms, mx = np.array([_sin_cos_error("lsq", n) for n in ns]).T
    rates = np.log2(rms[:-1] / rms[1:])
    # a quadratic fit on irregular patches is first-order accurate for the Hessian: rate about 1
    assert 0.8 < rates.min() and rates.max() < 1.5, (rms, rates)
    assert mx[0] > mx[1] > mx[2] and mx[-1] < 0.3


def test_l2_exact_for_quadratics_inside_a_structured_mesh():
    p, t = structured_mesh(12)
    u, exact = quadratic(p)
    H, _ = hessian_l2(p, t, u)
    deep = (p > 2.5 / 12).all(axis=1) & (p < 1 - 2.5 / 12).all(axis=1)
    assert np.abs(H[deep] - exact).max() < 1e-9
    # boundary vertices take their interior neighbours' mean: finite and of the right size
    bnd = boundary_vertices(t, len(p))
    assert np.isfinite(H[bnd]).all() and np.abs(H[bnd] - exact).max() < 0.6 * np.abs(exact).max()


def test_linear_field_has_zero_hessian_both_methods():
    p, t = jittered_mesh(10)
    u = 3 * p[:, 0] - 2 * p[:, 1] + 5
    for method in ("lsq", "l2"):
        H, _ = recover_hessian(p, t, u, method)
        assert np.abs(H).max() < 1e-9


def test_nan_solution_names_the_vertex():
    p, t = jittered_mesh(5)
    u = np.ones(len(p))
    u[7] = np.nan
    with pytest.raises(SourceError, match=r"1 solution values are NaN or infinite; the first is at vertex 7"):
        hessian_lsq(p, t, u)


def test_unknown_method():
    p, t = jittered_mesh(3)
    from engine.errors import ParameterError

    with pytest.raises(ParameterError, match="--hessian-method"):
        recover_hessian(p, t, np.ones(len(p)), "spline")


def test_grid_hessians_of_a_quadratic_image():
    ny, nx = 40, 50
    j, i = np.mgrid[0:ny, 0:nx].astype(float)
    u = 0.01 * i * i + 0.03 * i * j - 0.02 * j * j  # x = i (columns), y = j (rows, up)
    exact = [0.02, 0.03, -0.04]
    for method in ("fd", "gaussian"):
        H = hessian_grid(u, method, sigma=1.5)
        core = H[8:-8, 8:-8].reshape(-1, 3)
        assert np.abs(core - exact).max() < 1e-6, method


def test_gaussian_scale_smooths_noise():
    rng = np.random.default_rng(0)
    u = rng.normal(size=(60, 60))
    h1 = np.abs(hessian_grid(u, "gaussian", sigma=1.0)).mean()
    h3 = np.abs(hessian_grid(u, "gaussian", sigma=3.0)).mean()
    assert h3 < 0.2 * h1


def test_grid_nan_is_an_error():
    u = np.zeros((5, 6))
    u[2, 3] = np.nan
    with pytest.raises(SourceError, match=r"pixel \(x, y\) = \(3, 2\)"):
        hessian_grid(u)
