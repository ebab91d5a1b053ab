"""Same inputs, same output, in every process (the developers' guide): a first run, which
compiles the kernels, and a later one, which loads them from numba's cache, trace the same
pseudo-mesh from a real metric, in the environment users run (numpy's SIMD loops on).

Before 25ccfed they did not: the SU2 transonic metric (the Hessian of the Mach number) took its
eigenvectors from numpy's arctan2/cos/sin on columns of an (n, 3) array, whose SIMD and libm
loops differ in the last bit and were picked by the process's state, so the first run traced
695 lines and every later one 696 (engine.eigen.eigen_decompose now uses square roots only).
"""

import subprocess
import sys

import numpy as np
import pytest
from helpers import ROOT, engine_env

sys.path.insert(0, str(ROOT))
from scripts.shared_data import shared_data_dir  # noqa: E402

SU2 = shared_data_dir() / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"


def _trace(out, cache):
    cmd = [sys.executable, "-m", "engine", "trace", str(SU2), "--hessian-of", "mach", "-o", str(out), "--quiet"]
    res = subprocess.run(
        cmd, cwd=ROOT, env=engine_env(NUMBA_CACHE_DIR=str(cache)), capture_output=True, text=True, timeout=900
    )
    assert res.returncode == 0, res.stderr[-3000:]
    with np.load(out) as z:
        return {k: z[k] for k in z.files if k != "meta"}  # meta: the timings


def test_a_compiling_run_and_a_cached_run_trace_the_same_lines(tmp_path):
    if not SU2.exists():
        pytest.fail(f"shared data not found: {SU2}")
    cold = _trace(tmp_path / "cold.npz", tmp_path / "cache")  # an empty cache: compiles
    warm = _trace(tmp_path / "warm.npz", tmp_path / "cache")  # loads what the first one cached
    assert len(cold["offsets"]) == len(warm["offsets"]) and len(cold["offsets"]) > 500  # 534 lines
    assert sorted(cold) == sorted(warm) and "degenerate_points" in cold  # the topology's arrays too
    for name in cold:
        np.testing.assert_array_equal(cold[name], warm[name], err_msg=name)
