"""engine._jit._inner_code_on_demand: functions only compiled code calls get no machine code.

Each check runs in fresh processes on an empty numba cache: a kernel module in a temporary
folder with one ``njit_inner`` function (it allocates, so it carries NRT calls and an
environment) called by two entry kernels.

1. compiling: the inner function's library is linked into its caller but neither optimised nor
   turned into machine code (flagged, no object code, its symbol unknown to the JIT engine),
   and the caller computes the right values;
2. a second process loads the caller from the cache (same values, nothing compiled), then
   compiles the other caller, which links the inner function from the cache (stored as IR:
   not compiled again) and computes the right values too.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

KERNELS = """
import numpy as np
from engine._jit import njit, njit_inner

@njit_inner
def scaled_cumsum(x, s):
    out = np.empty(x.shape[0])
    acc = 0.0
    for i in range(x.shape[0]):
        acc += s * x[i]
        out[i] = acc
    return out

@njit
def first_caller(x):
    return scaled_cumsum(x, 2.0)[-1]

@njit
def second_caller(x):
    return scaled_cumsum(x, 3.0).sum()
"""

PROBE = """
import json, sys
sys.path[:0] = [sys.argv[1], sys.argv[2]]
from numba.core import event
compiled = []
class Listener(event.Listener):
    def on_start(self, ev):
        pass
    def on_end(self, ev):
        f = ev.data["dispatcher"].py_func
        if f.__module__ == "jit_inner_kernels":  # not numba's own helpers (np.sum's)
            compiled.append(f.__name__)
event.register("numba:compile", Listener())
import numpy as np
import jit_inner_kernels as k
from engine import _jit
x = np.arange(1.0, 6.0)
out = {"patched": bool(_jit.lazy_cache_loads())}
out["first"] = float(k.first_caller(x))
if sys.argv[3] == "second":
    out["second"] = float(k.second_caller(x))
lib = next(iter(k.scaled_cumsum.overloads.values())).library
out["inner_flagged"] = bool(getattr(lib, "_engine_inner", False))
out["inner_object_code"] = getattr(lib, "_compiled_object", None) is not None
engine = lib.codegen._engine
fn = next(f.name for f in lib._get_module_for_linking().functions if "scaled_cumsum" in f.name and not f.is_declaration)
out["inner_symbol_in_engine"] = bool(engine.get_function_address(fn))
out["compiled"] = compiled
print(json.dumps(out))
"""


def _probe(tmp_path, cache, mode):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    res = subprocess.run(
        [sys.executable, "-c", PROBE, str(tmp_path), str(ROOT), mode],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_inner_functions_get_no_machine_code_and_link_from_the_cache(tmp_path):
    (tmp_path / "jit_inner_kernels.py").write_text(textwrap.dedent(KERNELS))
    cache = tmp_path / "cache"
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    first = _probe(tmp_path, cache, "first")
    assert first["patched"]
    assert first["first"] == 2.0 * sum(x)
    assert first["inner_flagged"] and not first["inner_object_code"]
    assert not first["inner_symbol_in_engine"]
    assert "scaled_cumsum" in first["compiled"] and "first_caller" in first["compiled"]

    again = _probe(tmp_path, cache, "second")
    assert again["first"] == 2.0 * sum(x)
    assert again["second"] == 3.0 * sum(sum(x[: i + 1]) for i in range(len(x)))
    # first_caller loaded, scaled_cumsum linked from its cached IR: only second_caller compiled
    assert again["compiled"] == ["second_caller"]
    assert again["inner_flagged"] and not again["inner_object_code"]
