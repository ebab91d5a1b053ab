"""engine._jit.lazy_cache_loads: a process with a warm numba cache loads the engine's kernels
without installing numba's registries in its target context (the typing and lowering of every
numpy function, needed only for a real compilation), and a kernel compiled after those loads
still compiles and runs."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import numpy as np
from engine.fields import AnalyticField
from engine.placement import trace
from numba.core.registry import cpu_target

pm = trace(AnalyticField("eq13"))
print("lines", pm.n_lines)
print("registries loaded", bool(cpu_target.target_context._registries))
import numba
from engine._jit import borrowed
from engine.fields import metric_at_cold

@numba.njit
def first_row(fd, x, y):  # compiled now, after the cached loads: calls a loaded kernel
    hint = np.zeros(1, np.int64)
    return metric_at_cold(borrowed(fd), x, y, hint)

f = AnalyticField("eq13")
ok, m11, m12, m22 = first_row(f.data, 1.0, 2.0)
print("compiled after", bool(ok) and np.allclose([m11, m12, m22], f.metric(np.array([[1.0, 2.0]]))[0]))
print("registries loaded", bool(cpu_target.target_context._registries))
"""


def _run():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout.splitlines()


def test_warm_cache_trace_loads_no_registry_and_later_compiles_work():
    import numba

    from engine._jit import NUMBA_LAZY_LOAD_VERSION, lazy_cache_loads

    assert lazy_cache_loads() is (numba.__version__ == NUMBA_LAZY_LOAD_VERSION)
    _run()  # fills the cache if it was empty (then this run compiled, and loaded the registries)
    lines = _run()
    assert lines[0] == "lines 249"
    assert lines[1] == "registries loaded False"  # the warm-cache trace: only cached loads
    assert lines[2] == "compiled after True"
    assert lines[3] == "registries loaded True"  # that compilation refreshed the context itself
