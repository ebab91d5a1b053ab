"""engine.surfaces.connected_components (union-find) against scipy's csgraph (test-only)."""

import numpy as np
import pytest

from engine.surfaces import connected_components, surface_components

csgraph = pytest.importorskip("scipy.sparse.csgraph")
sparse = pytest.importorskip("scipy.sparse")


def _scipy_labels(n, src, dst):
    graph = sparse.coo_matrix((np.ones(len(src), np.int8), (src, dst)), shape=(n, n))
    return csgraph.connected_components(graph, directed=False)


@pytest.mark.parametrize("n,m", [(1, 0), (10, 0), (50, 20), (500, 400), (2000, 1990), (3000, 6000)])
def test_labels_equal_scipy(n, m):
    rng = np.random.default_rng(n + m)
    src, dst = rng.integers(0, n, m), rng.integers(0, n, m)
    count, label = connected_components(n, src, dst)
    ref_count, ref_label = _scipy_labels(n, src, dst)
    assert count == ref_count
    np.testing.assert_array_equal(label, ref_label)  # same numbering: by lowest vertex
    assert label.dtype == np.int32


def test_labels_do_not_depend_on_edge_order_or_direction():
    rng = np.random.default_rng(5)
    src, dst = rng.integers(0, 300, 250), rng.integers(0, 300, 250)
    _, a = connected_components(300, src, dst)
    perm = rng.permutation(250)
    _, b = connected_components(300, dst[perm], src[perm])
    np.testing.assert_array_equal(a, b)


def test_a_long_chain_is_one_component():
    n = 100_000
    order = np.random.default_rng(1).permutation(n)
    count, label = connected_components(n, order[:-1], order[1:])
    assert count == 1 and not label.any()


def test_surface_components_rank_by_size_then_first_face():
    # three triangle strips of 1, 3 and 3 faces (vertex-disjoint), in that face order
    faces = np.array([[0, 1, 2], [3, 4, 5], [4, 5, 6], [5, 6, 7], [8, 9, 10], [9, 10, 11], [10, 11, 12]])
    sid, counts = surface_components(13, faces)
    np.testing.assert_array_equal(sid, [2, 0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(counts, [3, 3, 1])
