"""scripts/bench_mmg_compare.py's unit/MMG bound: a perfect unit pseudo-mesh against MMG's map."""

import numpy as np

from engine.crossings import DensityCells, DensityMap, density_agreement
from scripts.bench_mmg_compare import unit_density


def test_unit_density_agrees_where_the_reference_is_within_the_tolerance_of_one():
    cells = DensityCells(np.zeros((5, 2)), np.ones((5, 2)), np.array([1.0, 2.0, 3.0, 4.0, 5.0]))
    pm = DensityMap(cells, np.zeros(5), np.array([0.3, 2.0, np.nan, 1.1, 0.9]), 1.0)
    mmg = DensityMap(cells, np.zeros(5), np.array([0.78, 0.76, 1.0, 1.42, 1.44]), 1.0)
    unit = unit_density(pm)
    np.testing.assert_array_equal(unit.density, [1.0, 1.0, np.nan, 1.0, 1.0])
    # |1 - d| <= 0.3 d  <=>  d in [1/1.3, 1/0.7] = [0.769, 1.429]: cells 0 and 3 of areas 1, 2, 4, 5
    assert density_agreement(unit, mmg, 0.3) == (1.0 + 4.0) / (1.0 + 2.0 + 4.0 + 5.0)


def test_edge_bands_by_growth_put_every_edge_in_its_triangles_bin():
    """Sizes h = 0.05 + x grow by e per metric unit (bin 2-4) everywhere: all of a mesh's edges
    are in that bin, with the band of all its edges."""
    from engine.fields import P1Field
    from engine.io import grid_triangles
    from engine.quality import UNIT_BAND
    from scripts.bench_mmg_compare import edge_bands_by_growth, edge_lengths

    n = 21
    g = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(g, g)
    verts = np.c_[X.ravel(), Y.ravel()]
    h = 0.05 + verts[:, 0]
    metric = np.c_[h**-2, np.zeros(len(h)), h**-2]
    tris = grid_triangles(n, n)
    mesh = (verts, tris, metric)
    rows = edge_bands_by_growth(mesh, P1Field(verts, tris, metric))
    _, length = edge_lengths(mesh)
    band = np.mean((length >= UNIT_BAND[0]) & (length <= UNIT_BAND[1]))
    assert [r[0] for r in rows] == [0.0, 0.0, 1.0, 0.0]
    assert rows[2][1] == band and 0.0 < band < 1.0
    assert all(r[1] != r[1] for k, r in enumerate(rows) if k != 2)  # NaN: no edge there
