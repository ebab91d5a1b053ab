"""A P1 mesh that is a node lattice (an image or grid imported into Blender) is recognised, so
that it is traced as the grid field the command line makes of the same file."""

import numpy as np

from engine.fields import regular_grid_of
from engine.io import grid_triangles


def _lattice(nx=7, ny=5, x0=-2.0, y0=3.0, dx=0.5, dy=0.25):
    gx, gy = np.meshgrid(x0 + dx * np.arange(nx), y0 + dy * np.arange(ny))
    return np.column_stack([gx.ravel(), gy.ravel()]), grid_triangles(ny, nx)


def test_a_lattice_is_recognised_with_its_origin_and_spacing():
    xy, tris = _lattice()
    shape, origin, spacing = regular_grid_of(xy, tris)
    assert shape == (5, 7)
    np.testing.assert_allclose(origin, (-2.0, 3.0))
    np.testing.assert_allclose(spacing, (0.5, 0.25))
    # float32 coordinates (as Blender stores them) of a 903 × 986 image still make a lattice
    gx, gy = np.meshgrid(np.arange(903.0), np.arange(986.0))
    big = np.column_stack([gx.ravel(), gy.ravel()]).astype(np.float32)
    assert regular_grid_of(big, grid_triangles(986, 903))[0] == (986, 903)


def test_anything_else_is_not_a_lattice():
    xy, tris = _lattice()
    moved = xy.copy()
    moved[17] += (0.01, 0.0)
    assert regular_grid_of(moved, tris) is None
    assert regular_grid_of(xy[::-1], tris) is None  # not in row-major order
    assert regular_grid_of(xy, tris[:-1]) is None  # a cell missing
    odd = tris.copy()
    odd[0] = (0, 2, 8)  # a triangle across two cells
    assert regular_grid_of(xy, odd) is None
    perm = np.random.default_rng(0).permutation(len(xy))
    assert regular_grid_of(xy[perm], np.argsort(perm)[tris]) is None
    assert regular_grid_of(np.zeros((3, 2)), np.zeros((1, 3), int)) is None
