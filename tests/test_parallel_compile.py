"""engine.warmup.compile_tracer_in_parallel: the first, compiling trace on two cores.

A fresh process on an empty numba cache traces a small P1 field: a helper process compiles the
kernels around the tracer into the cache while this one compiles the tracer, and after the
tracer nothing compiles in this process (the trace loads the helper's kernels); the pseudo-mesh
is the one a trace on the warm cache of the test session gives. On a warm cache, with one CPU,
once the tracer is compiled, or with ``MPM_PARALLEL_COMPILE=0``, no helper starts.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from engine import placement, warmup

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from numba.core import event
compiled = []
class Listener(event.Listener):
    def on_start(self, ev):
        pass
    def on_end(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__qualname__)
event.register("numba:compile", Listener())
from engine import placement, warmup
ran = []
original = warmup._start_helper
warmup._start_helper = lambda *a: ran.append(a) or original(*a)
if len(sys.argv) > 3:
    warmup.compile_with_tracer(*sys.argv[3:])
field = warmup._tiny_field("p1")
pm = placement.trace(field)
if len(sys.argv) > 3:
    from engine.quality import pseudomesh_stats
    pseudomesh_stats(pm, field, measures=("spacing", "coverage"))
np.save(sys.argv[2], pm.points)
after = compiled[compiled.index("trace_lines") + 1:] if "trace_lines" in compiled else compiled
helper = [[a[0], a[1], list(a[2]) if len(a) > 2 else []] for a in ran]
print(json.dumps({"helper": helper, "after_tracer": after, "lines": pm.n_lines}))
"""


def _probe(tmp_path, *extras, **env):
    out = tmp_path / "points.npy"
    res = subprocess.run(
        [sys.executable, "-c", PROBE, str(ROOT), str(out), *extras],
        capture_output=True,
        text=True,
        env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), **env),
        timeout=900,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1]), np.load(out)


def test_first_trace_compiles_on_two_cores_and_loads_the_helpers_kernels(tmp_path):
    if warmup._cpus() < 2:  # the helper is for machines with two cores or more (CI has two)
        raise AssertionError("this test needs two CPUs")
    got, points = _probe(tmp_path)
    assert got["helper"] == [["p1", "linear", []]]
    assert got["after_tracer"] == []  # the helper compiled the rest: loaded from the cache
    want = placement.trace(warmup._tiny_field("p1"))
    assert got["lines"] == want.n_lines > 0
    np.testing.assert_array_equal(points, want.points)

    again, points_again = _probe(tmp_path)  # the cache is warm now: no helper, same lines
    assert again["helper"] == [] and again["after_tracer"] == []
    np.testing.assert_array_equal(points_again, want.points)


def test_the_helper_compiles_the_panels_quality_measures_when_asked(tmp_path):
    """With ``compile_with_tracer("quality")`` (what the Blender add-on asks before a trace it
    measures), the panel's spacing and coverage after the first trace compile nothing either;
    an unknown extra is refused by name."""
    if warmup._cpus() < 2:
        raise AssertionError("this test needs two CPUs")
    got, _ = _probe(tmp_path, "quality")
    assert got["helper"] == [["p1", "linear", ["quality"]]]
    assert got["after_tracer"] == []
    try:
        warmup.compile_with_tracer("alignment")
    except ValueError as exc:
        assert "unknown helper extra(s) ['alignment']" in str(exc)
    else:
        raise AssertionError("an unknown extra was accepted")


def test_helper_only_on_an_empty_cache_with_two_cores_unless_switched_off(monkeypatch, tmp_path):
    from types import SimpleNamespace

    index = tmp_path / "trace_lines.nbi"
    cache = SimpleNamespace(_cache_file=SimpleNamespace(_index_path=str(index)))
    monkeypatch.setattr(placement, "trace_lines", SimpleNamespace(_cache=cache, overloads={}))
    monkeypatch.setattr(warmup, "_cpus", lambda: 2)
    monkeypatch.delenv(warmup.PARALLEL_ENV, raising=False)
    assert warmup._parallel_worthwhile()
    monkeypatch.setenv(warmup.PARALLEL_ENV, "0")
    assert not warmup._parallel_worthwhile()
    monkeypatch.delenv(warmup.PARALLEL_ENV)
    monkeypatch.setattr(warmup, "_cpus", lambda: 1)
    assert not warmup._parallel_worthwhile()
    monkeypatch.setattr(warmup, "_cpus", lambda: 2)
    index.write_bytes(b"")  # the tracer is cached
    assert not warmup._parallel_worthwhile()
    index.unlink()
    monkeypatch.setattr(placement, "trace_lines", SimpleNamespace(_cache=cache, overloads={"sig": 0}))
    assert not warmup._parallel_worthwhile()  # compiled in this process already
