"""Constants of the topology: defaults, the degenerate-point kinds, seeding offsets."""

DEFAULT_MIN_ANISOTROPY = 1e-3  # τ: isotropic where (λ1 − λ2)/(λ1 + λ2) < τ
DEFAULT_UNSTABLE_TOL = 1e-3  # |normalised δ| below this flags a degenerate point unstable
DEFAULT_CELLS_PER_SIZE = 4.0  # background cells per local target size (analytic fields)
MAX_BACKGROUND_CELLS_PER_AXIS = 4096
SEED_OFFSET = 1e-3  # separatrix seeds start this many background cells along their ray
DEFAULT_CANCEL_DISTANCE = 1.0  # metric: wedge/trisector pairs closer than this cancel (seeding)
WEDGE, TRISECTOR = 0, 1
KIND_NAMES = {WEDGE: "wedge", TRISECTOR: "trisector"}
