"""engine._jit.lazy_cache_loads: a process with a warm numba cache loads the engine's kernels
without installing numba's registries in its target context (the typing and lowering of every
numpy function, needed only for a real compilation) and without walking their symbols (the
names they define come with the cache entry, and match the module's), and a kernel compiled
after those loads, calling a loaded one (so linking its bitcode), still compiles and runs."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import numpy as np
import engine._jit
from numba.core.codegen import JitEngine
walks = []
walk = JitEngine._load_defined_symbols
JitEngine._load_defined_symbols = lambda self, mod: (walks.append(len(engine._jit._defined_names(mod))), walk(self, mod))[1]
from engine.fields import AnalyticField
from engine.placement import trace
from numba.core.registry import cpu_target

pm = trace(AnalyticField("eq13"))
print("lines", pm.n_lines)
print("registries loaded", bool(cpu_target.target_context._registries))
from engine.fields import _metric_many, metric_at_cold
from engine.placement import saturate

def library(kernel):
    return next(iter(kernel.overloads.values())).library

def names_known(lib):
    names = set(engine._jit._defined_names(lib._shared_module))
    return bool(names) and names <= lib._codegen._engine._defined_symbols

defined = library(saturate)._codegen._engine._defined_symbols
print("symbols walked", sum(walks), "of", len(defined))
print("names known", names_known(library(saturate)), names_known(library(_metric_many)))
import numba
from engine._jit import borrowed

@numba.njit
def first_row(fd, x, y):  # compiled now, after the cached loads: calls loaded kernels
    hint = np.zeros(1, np.int64)
    ok, m11, m12, m22 = metric_at_cold(borrowed(fd), x, y, hint)
    out = np.empty((1, 3))
    inside = np.empty(1, np.bool_)
    _metric_many(fd, np.array([[x, y]]), out, inside)  # links a loaded kernel's bitcode
    return ok and inside[0], m11, m12, m22, out[0, 1]

f = AnalyticField("eq13")
ok, m11, m12, m22, again = first_row(f.data, 1.0, 2.0)
print("compiled after", bool(ok) and again == m12 and np.allclose([m11, m12, m22], f.metric(np.array([[1.0, 2.0]]))[0]))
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
    from engine.fields import AnalyticField
    from engine.placement import trace

    assert lines[0] == f"lines {trace(AnalyticField('eq13')).n_lines}"  # the same trace as in this process
    assert lines[1] == "registries loaded False"  # the warm-cache trace: only cached loads
    walked, _, defined = lines[2].split()[2:]
    assert int(walked) * 10 < int(defined)  # warm: the loads' (nearly empty) final modules alone
    assert lines[3] == "names known True True"  # the cache's names: those the module defines
    assert lines[4] == "compiled after True"
    assert lines[5] == "registries loaded True"  # that compilation refreshed the context itself
