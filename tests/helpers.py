"""Helpers shared by the tests: the project root, the engine's command line in a subprocess, a
triangulated node grid. Imported as ``helpers`` (pytest puts ``tests/`` on ``sys.path``; see
``conftest.py``)."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from engine.io import grid_triangles

ROOT = Path(__file__).resolve().parents[1]


def engine_env(**extra):
    """The environment of an engine subprocess: this checkout on ``PYTHONPATH``, the project's
    numba cache unless the caller set one."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), **extra)
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    return env


def _dispatched_cpu_features():
    """The CPU extensions numpy picks at run time on this machine (above its compiled baseline)."""
    from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


# x86-64 extensions glibc's libm chooses its sin/cos/exp/log variants by (glibc >= 2.33 names)
GLIBC_MASKED_HWCAPS = ("AVX", "AVX2", "FMA", "FMA4", "AVX512F", "AVX512DQ", "AVX512VL")


def pinned_environment():
    """The environment of a subprocess whose floating point must depend on the code, not on the
    CPU (the golden outputs, the figure references): numba compiles for a generic x86-64, numpy
    and OpenBLAS take their baseline paths, glibc's libm its SSE2 variants. Without it a machine
    with AVX-512 and one with AVX2 + FMA round libm's exp/log/pow differently in the last place,
    and a tracer turns one ulp into other lines.

    Its own numba cache (``<cache>/generic-cpu``): kernels compiled for the host are not reused.
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cache = Path(env.get("NUMBA_CACHE_DIR") or ROOT / ".numba_cache")
    env["NUMBA_CACHE_DIR"] = str(cache / "generic-cpu")
    env["NUMBA_CPU_NAME"] = "generic"  # and, with it, no NUMBA_CPU_FEATURES
    env.pop("NUMBA_CPU_FEATURES", None)
    env["NPY_DISABLE_CPU_FEATURES"] = " ".join(_dispatched_cpu_features())
    env["OPENBLAS_CORETYPE"] = "Prescott"
    env["GLIBC_TUNABLES"] = "glibc.cpu.hwcaps=" + ",".join("-" + c for c in GLIBC_MASKED_HWCAPS)
    return env


def run_engine(*args, cwd=ROOT, timeout=600, check=False):
    """``python -m engine ARGS`` in a subprocess: the CompletedProcess (text output captured).
    With ``check`` a non-zero exit fails the test with the command and its stderr."""
    cmd = [sys.executable, "-m", "engine", *map(str, args)]
    proc = subprocess.run(cmd, cwd=cwd, env=engine_env(), capture_output=True, text=True, timeout=timeout)
    if check:
        assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr[-3000:]}"
    return proc


def grid_mesh(nx, ny, bbox=(0.0, 0.0, 1.0, 1.0), jitter=0.0, seed=1):
    """(vertices (nx·ny, 2), counter-clockwise triangles) of an nx × ny node grid over ``bbox``
    (xmin, ymin, xmax, ymax); interior nodes moved by up to ``jitter`` cells (seeded)."""
    x0, y0, x1, y1 = bbox
    X, Y = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    V = np.stack([X.ravel(), Y.ravel()], axis=1)
    if jitter:
        rng = np.random.default_rng(seed)
        hx, hy = (x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1)
        interior = (V[:, 0] > x0) & (V[:, 0] < x1) & (V[:, 1] > y0) & (V[:, 1] < y1)
        V[interior] += rng.uniform(-jitter, jitter, (interior.sum(), 2)) * [hx, hy]
    return V, grid_triangles(ny, nx)
