"""engine.filters.correlate1d against scipy.ndimage.correlate1d (mode 'reflect'), which the
engine used before; scipy is a test-only dependency."""

import numpy as np
import pytest

from engine.filters import correlate1d, kernel_symmetry, reflect_pad
from engine.hessian import gaussian_kernels, hessian_grid

ndimage = pytest.importorskip("scipy.ndimage")


def _relative_error(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1e-300)


@pytest.mark.parametrize("sigma", [0.3, 0.7, 1.0, 1.5, 2.5, 6.0])
@pytest.mark.parametrize("axis", [0, 1])
def test_gaussian_kernels_match_scipy(sigma, axis):
    u = np.random.default_rng(3).normal(size=(37, 53))
    for w in gaussian_kernels(sigma):
        got = correlate1d(u, w, axis)
        ref = ndimage.correlate1d(u, w, axis=axis, mode="reflect")
        assert _relative_error(got, ref) <= 1e-12
        assert np.array_equal(got, ref)  # same operations in the same order: bit-identical


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_kernels_wider_than_the_line_reflect_repeatedly(n):
    """Lines shorter than the kernel radius: the reflection repeats (period 2n), as in scipy."""
    u = np.random.default_rng(n).normal(size=(4, n))
    for w in gaussian_kernels(4.0):  # radius 16
        assert np.array_equal(correlate1d(u, w, 1), ndimage.correlate1d(u, w, axis=1, mode="reflect"))


@pytest.mark.parametrize("length", [1, 2, 4, 5, 6, 9])
def test_general_kernels_match_scipy(length):
    """Asymmetric and even-length kernels follow scipy's generic loop (and its centring)."""
    rng = np.random.default_rng(length)
    u = rng.normal(size=(11, 23, 7))
    w = rng.normal(size=length)
    for axis in range(3):
        got = correlate1d(u, w, axis)
        ref = ndimage.correlate1d(u, w, axis=axis, mode="reflect")
        assert _relative_error(got, ref) <= 1e-12


def test_kernel_symmetry_classes():
    assert kernel_symmetry([1.0, 2.0, 1.0]) == 1
    assert kernel_symmetry([-1.0, 0.0, 1.0]) == -1
    assert kernel_symmetry([1.0, 2.0, 3.0]) == 0
    assert kernel_symmetry([1.0, 1.0]) == 0  # even lengths use the generic loop
    assert kernel_symmetry([5.0]) == 1


def test_reflect_pad_is_half_sample_symmetric():
    a = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(reflect_pad(a, 4, 5, 0), [3, 3, 2, 1, 1, 2, 3, 3, 2, 1, 1, 2])


def test_hessian_grid_equals_the_scipy_filters():
    """hessian_grid's Gaussian branch, rebuilt here with scipy's correlate1d, bit for bit."""
    rng = np.random.default_rng(7)
    u = rng.normal(size=(64, 90))
    sigma, dx, dy = 1.7, 0.5, 2.0
    w0, w1, w2 = gaussian_kernels(sigma)
    c = lambda a, w, axis: ndimage.correlate1d(a, w, axis=axis, mode="reflect")
    ref = np.stack(
        [c(c(u, w2, 1), w0, 0) / (dx * dx), c(c(u, w1, 1), w1, 0) / (dx * dy), c(c(u, w2, 0), w0, 1) / (dy * dy)],
        axis=-1,
    )
    got = hessian_grid(u, "gaussian", sigma=sigma, spacing=(dx, dy))
    assert np.array_equal(got, ref)
