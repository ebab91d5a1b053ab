"""engine._jit.lazy_cache_loads: a process with a warm numba cache loads the engine's kernels
without installing numba's registries in its target context (the typing and lowering of every
numpy function, needed only for a real compilation) and without walking their symbols (the
names they define come with the cache entry, and match the module's), and a kernel compiled
after those loads, calling a loaded one (so linking its bitcode), still compiles and runs."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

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
from engine.placement import trace_lines

def library(kernel):
    return next(iter(kernel.overloads.values())).library

def names_known(lib):
    names = set(engine._jit._defined_names(lib._shared_module))
    return bool(names) and names <= lib._codegen._engine._defined_symbols

defined = library(trace_lines)._codegen._engine._defined_symbols
print("symbols walked", sum(walks), "of", len(defined))
print("names known", names_known(library(trace_lines)), names_known(library(_metric_many)))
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
print("nrt from cache", engine._jit.NRT_STATE["from_cache"])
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
    assert lines[6] == "nrt from cache True"  # numba's NRT module: loaded, not compiled again


NRT_SCRIPT = r"""
import numba
import numpy as np
import engine._jit
from numba.core.registry import cpu_target
from numba.core.runtime import rtsys

rtsys.initialize(cpu_target.target_context)


@numba.njit
def allocate(n):  # allocates and frees through the NRT module's functions
    a = np.arange(n)
    return a.sum()


print(engine._jit.NRT_STATE["from_cache"], allocate(10))
"""


def test_nrt_module_is_cached_and_a_bad_file_is_compiled_again(tmp_path):
    """:func:`engine._jit._cached_nrt_library`: the first process compiles numba's NRT module
    and writes it, the next loads it, and after the file is damaged the next compiles and
    rewrites it; kernels that allocate work in all three (a fresh, otherwise empty cache)."""
    import numba

    from engine._jit import NUMBA_LAZY_LOAD_VERSION

    if numba.__version__ != NUMBA_LAZY_LOAD_VERSION:
        pytest.skip(f"numba {numba.__version__}: the patch is for {NUMBA_LAZY_LOAD_VERSION} only")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path))

    def run():
        out = subprocess.run([sys.executable, "-c", NRT_SCRIPT], env=env, cwd=ROOT, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[-3000:]
        return out.stdout.split()

    assert run() == ["False", "45"]
    (saved,) = tmp_path.glob("*/nrt-*.bin")
    assert run() == ["True", "45"]
    saved.write_bytes(saved.read_bytes()[:100])  # truncated
    assert run() == ["False", "45"]
    assert run() == ["True", "45"]
