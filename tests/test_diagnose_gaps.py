"""scripts/diagnose_gaps.py: its metric distances (the script itself runs on the shared data)."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import diagnose_gaps as D  # noqa: E402


def test_nearest_segment_distance_is_metric_and_clamped_to_the_segment():
    a, b = np.array([[-1.0, 0.0], [5.0, 5.0]]), np.array([[1.0, 0.0], [6.0, 5.0]])
    mid = np.array([[0.0, 1.0], [0.0, 1.0], [3.0, 0.0]])
    m = np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 4.0], [1.0, 0.0, 1.0]])  # the second: unit = 1/2 in y
    np.testing.assert_allclose(D.nearest_segment_distance(mid, m, a, b), [1.0, 2.0, 2.0])


def test_nearest_end_picks_the_nearest_in_the_metric_not_in_euclid():
    ends = np.array([[1.0, 0.0], [0.0, 0.8]])
    dist, arg = D.nearest_end(np.zeros((2, 2)), np.array([[1.0, 0.0, 1.0], [1.0, 0.0, 4.0]]), ends)
    np.testing.assert_allclose(dist, [0.8, 1.0])
    assert list(arg) == [1, 0]  # in the second metric (0, 0.8) is 1.6 away
