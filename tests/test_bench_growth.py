"""scripts/bench_growth.py: its clean growth metric, and the script on two rates."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bench_growth as G  # noqa: E402


@pytest.mark.parametrize("beta", [1.3, 4.0])
def test_the_size_across_grows_by_beta_per_unit_along_the_minor_lines(beta):
    """The metric's growth (engine.quality.growth_at: in the direction that changes most, here
    the size across the minor lines) is β per metric unit along x inside the ramps; the size
    across stays under half the size along, so the minor lines run along x everywhere."""
    from engine.eigen import anisotropy
    from engine.quality import growth_at

    field = G.growth_field(beta)
    ny, nx = field.shape
    x0, x1 = 0.0, G.UNITS * G.H_T
    y = 0.5 * G.ACROSS * 0.5 * G.H_T / beta**G.AMPLITUDE
    # inside the ramps (away from the triangle wave's corners, a cell either side)
    ramp = np.array([0.75, 1.5, 2.25, 3.75, 4.5, 5.25]) * G.H_T
    xy = np.column_stack([np.concatenate([ramp, ramp + 6 * G.H_T]), np.full(12, y)])
    # per cell edge of ℓ = 0.025 units: 1 + ℓ ln β_e = β^ℓ, so β_e = e^((β^ℓ − 1)/ℓ), 2.5 % over β = 4
    np.testing.assert_allclose(growth_at(field, xy), beta, rtol=0.03)
    m = field.metric(np.column_stack([np.linspace(x0, x1, 200), np.full(200, y)]))
    h_n = 1.0 / np.sqrt(m[:, 2])
    assert h_n.max() <= 0.5 * G.H_T * (1 + 1e-9) and np.allclose(m[:, 1], 0.0)
    nodes = 1.0 / np.sqrt(field.tensors[0, :, 2])  # the size across at the grid's nodes
    assert nodes.max() / nodes.min() == pytest.approx(beta**G.AMPLITUDE, rel=1e-6)
    # diagonal with m11 (along x) the smaller eigenvalue: the minor lines run along x
    # everywhere, far from isotropic (no degenerate point)
    assert (m[:, 0] < m[:, 2]).all() and (anisotropy(m) > 0.5).all()


def test_the_script_prints_a_row_per_rate_with_the_straight_family_in_band():
    res = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench_growth.py"), "--betas", "1.1", "4", "--seeds", "0", "--no-mmg"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    rows = [line.split("|") for line in res.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert [float(r[0]) for r in rows] == [1.1, 4.0]
    minor = [float(r[1].strip(" %")) for r in rows]
    major = [float(r[2].strip(" %")) for r in rows]
    assert all(m >= 99.0 for m in major) and minor[0] >= 99.0 and 0.0 < minor[1] <= 100.0
