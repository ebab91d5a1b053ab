"""Constants of the tensor surfaces: the defaults, the six axis permutations."""

import numpy as np

DEFAULTS = dict(
    resolution=64,
    families=(0, 1, 2),
    seed=0,
    min_alignment=0.7,
    max_edge_advance=0.45,
    min_faces=8,
    min_extent=4.0,
    coarse_sweeps=300,
    sweeps=20,
)

_PERMS = np.array([[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]], np.int64)
