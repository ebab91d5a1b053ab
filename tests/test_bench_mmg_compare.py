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
