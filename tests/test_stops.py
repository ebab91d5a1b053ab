"""engine.stops (issue 12): one distinct, stable code per reason a line end stopped."""

import numpy as np

from engine.fields import GridField
from engine.placement import trace
from engine.pseudomesh import ORIGIN_SEPARATRIX
from engine.stops import STOP_REASONS, StopReason


def test_codes_are_stable_and_distinct():
    # the values go into files: never renumber, only add
    assert {r.name: int(r) for r in StopReason} == {
        "DOMAIN": 0,
        "ANISOTROPY": 1,
        "PROXIMITY": 2,
        "LOOP": 3,
        "LENGTH": 4,
        "CANCELLED": 5,
        "DIRECTION": 6,
        "STEP": 7,
        "SEED_END": 8,
        "STORE_FULL": 9,
    }
    assert len(set(STOP_REASONS.values())) == len(StopReason)


def test_a_separatrix_starts_with_a_seed_end_and_nothing_else_does():
    """A wedge/trisector pair at (±0.1, 0) (test_engine's field), seeded with cancel_distance 0:
    every separatrix starts at its point (seed_end, formerly reported as anisotropy)."""
    n = 81
    xs, ys = np.meshgrid(np.linspace(-2, 2, n), np.linspace(-2, 2, n))
    a, b = (xs**2 - 0.01) / 8.0, ys / 8.0
    grid = np.stack([4.0 + a, b, 4.0 - a], axis=-1)
    field = GridField(grid, origin=(-2.0, -2.0), spacing=(4.0 / (n - 1), 4.0 / (n - 1)))
    pm = trace(field, cancel_distance=0.0)
    sep = pm.line_origin == ORIGIN_SEPARATRIX
    assert sep.sum() >= 4
    start = pm.stop_reason[sep, 0]
    # a separatrix starts at its degenerate point, unless the crossing cut took its start away
    assert np.isin(start, [StopReason.SEED_END, StopReason.PROXIMITY]).all()
    assert (start == StopReason.SEED_END).mean() >= 0.75
    points = pm.extras["degenerate_points"]
    for i in np.flatnonzero(sep)[start == StopReason.SEED_END]:
        first = pm.line(i)[0]
        assert np.hypot(*(points - first).T).min() < 0.05
    # no other end is a seed end
    assert not (pm.stop_reason[~sep] == StopReason.SEED_END).any()
    assert not (pm.stop_reason[sep, 1] == StopReason.SEED_END).any()
    assert set(np.unique(pm.stop_reason)) <= set(STOP_REASONS)
    assert pm.stop_counts()["seed_end"] == int((start == StopReason.SEED_END).sum())


def test_rejected_seeds_are_counted_by_reason():
    """Seeds that make no line have a SeedRejection; trace counts them per reason."""
    from engine.fields import AnalyticField
    from engine.stops import SEED_REJECTIONS, SeedRejection

    assert sorted(SEED_REJECTIONS) == [int(r) for r in SeedRejection] == [0, 1, 2, 3]
    pm = trace(AnalyticField("eq13"), seed=0)
    rejected = pm.timings["seeds_rejected"]
    assert set(rejected) == {"outside", "isotropic", "too_close", "too_short"}
    # most candidates lie within d_accept of a line: the common rejection
    assert rejected["too_close"] > pm.n_lines and rejected["isotropic"] == 0
    # each rejection ends a popped seed (or a separatrix start) that made no line
    assert sum(rejected.values()) + pm.n_lines <= pm.timings["seeds_popped"] + (pm.line_origin == 1).sum()
    assert sum(rejected.values()) > 0.5 * pm.timings["seeds_popped"]
    # the counts go into the file's meta (under timings)
    assert pm.meta()["timings"]["seeds_rejected"] == rejected
