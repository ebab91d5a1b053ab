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


def test_growth_of_samples_and_the_picture(tmp_path):
    """Each point gets its triangle's size growth (NaN outside the mesh); the picture is a PNG."""
    from engine.fields import P1Field
    from engine.io import grid_triangles
    from engine.pseudomesh import PseudoMesh

    n = 11
    g = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(g, g)
    verts = np.c_[X.ravel(), Y.ravel()]
    h = 0.05 + verts[:, 0]  # sizes growing by e per metric unit everywhere
    field = P1Field(verts, grid_triangles(n, n), np.c_[h**-2, np.zeros(n * n), h**-2])
    got, per_triangle = D.growth_of_samples(field, np.array([[0.5, 0.5], [2.0, 0.5]]))
    np.testing.assert_allclose(got[0], np.e)
    assert np.isnan(got[1]) and per_triangle.shape == (len(field.triangles),)
    x = np.linspace(0.1, 0.9, 9)
    pts = np.r_[np.c_[x, np.full(9, 0.3)], np.c_[x, np.full(9, 0.7)]]
    pm = PseudoMesh(pts, np.array([0, 9, 18]), np.array([0, 0]), field.bbox, stop_reason=np.zeros((2, 2), np.int64))
    sxy, stan, _, lr = D.spacing_sides(pm, field)
    path = tmp_path / "gaps.png"
    D.picture(str(path), "test", field, pm, sxy, stan, lr, (0.0, 1.0, 0.0, 1.0))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
