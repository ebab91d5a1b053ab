"""1-D correlation of an image along one axis with half-sample-symmetric borders (numpy only).

:func:`correlate1d` computes what ``scipy.ndimage.correlate1d(a, w, axis, mode="reflect")``
computes, with the same floating-point operations in the same order, so the two agree bit for
bit (scipy's x86-64 and Windows builds do not fuse multiply-adds):

- the line is extended by r = len(w) // 2 samples on each side by half-sample symmetric
  reflection (``d c b a | a b c d | d c b a``, repeated for kernels wider than the line);
- out[i] = Σ_k w[k] · in[i + k − r] (a correlation: the kernel is not flipped);
- an odd kernel that is symmetric (|w[r+k] − w[r−k]| ≤ DBL_EPSILON for all k) is evaluated as
  w[r]·in[i] + Σ_{k=r..1} (in[i−k] + in[i+k])·w[r−k], an antisymmetric one with
  (in[i−k] − in[i+k]), and any other kernel as w[-1]·in[i+r'] + Σ in[i+k−r]·w[k] in tap order.

Kernels are dimensionless weights per sample; the result has the units of the input.
"""

import numpy as np

DBL_EPSILON = np.finfo(np.float64).eps


def kernel_symmetry(w):
    """+1 for a symmetric odd kernel, -1 for an antisymmetric one, 0 otherwise.

    Symmetric: |w[r+k] − w[r−k]| ≤ DBL_EPSILON for k = 1..r (antisymmetric: |w[r+k] + w[r−k]|).
    """
    w = np.asarray(w, dtype=np.float64)
    if len(w) % 2 == 0:
        return 0
    r = len(w) // 2
    left, right = w[r - 1 :: -1] if r else w[:0], w[r + 1 :]
    if np.all(np.abs(right - left) <= DBL_EPSILON):
        return 1
    if np.all(np.abs(right + left) <= DBL_EPSILON):
        return -1
    return 0


def reflect_pad(a, before, after, axis):
    """``a`` extended along ``axis`` by half-sample symmetric reflection, repeated as needed."""
    n = a.shape[axis]
    # the reflected line is periodic with period 2n: index j of the extension -> j mod 2n folded
    j = np.arange(-before, n + after) % (2 * n)
    j = np.where(j < n, j, 2 * n - 1 - j)
    return np.take(a, j, axis=axis)


def correlate1d(a, w, axis):
    """Correlate float array ``a`` with kernel ``w`` along ``axis`` ('reflect' borders); float64.

    Bit-identical to the reference in the module docstring (origin 0) for float64 data.
    """
    a = np.asarray(a, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64).ravel()
    if len(w) == 0:
        raise ValueError("correlate1d: empty kernel")
    axis = axis % a.ndim
    size1 = len(w) // 2
    size2 = len(w) - size1 - 1
    p = np.moveaxis(reflect_pad(a, size1, size2, axis), axis, 0)
    n = a.shape[axis]

    def tap(offset):  # in[i + offset] for every output i (offset in [-size1, size2])
        return p[size1 + offset : size1 + offset + n]

    symmetry = kernel_symmetry(w)
    if symmetry:
        out = tap(0) * w[size1]
        for k in range(size1, 0, -1):
            pair = tap(-k) + tap(k) if symmetry > 0 else tap(-k) - tap(k)
            out += pair * w[size1 - k]
    else:
        out = tap(size2) * w[size1 + size2]
        for k in range(-size1, size2):
            out += tap(k) * w[size1 + k]
    return np.ascontiguousarray(np.moveaxis(out, 0, axis))
