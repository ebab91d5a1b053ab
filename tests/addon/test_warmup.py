"""The background compile: progress, waiting, and a first Trace that compiles nothing."""

import threading

import bpy
from conftest import engine_module
from numba.core import event


class _Compiles(event.Listener):
    def __init__(self):
        self.names = []

    def on_start(self, ev):
        pass

    def on_end(self, ev):
        self.names.append(getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__name__", "?"))


def test_engine_warm_up_reports_progress_to_ready():
    seen = []
    seconds = engine_module("warmup").warm_up(progress=lambda f, m: seen.append((f, m)))
    assert list(seconds) == list(engine_module("warmup").STAGES)
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and 0.0 <= fractions[0] and fractions[-1] == 1.0
    assert seen[-1][1] == "ready"


def test_trace_after_warm_up_compiles_nothing(addon, scene):
    """What a user gets: enable (warm-up in a thread), then the default eq13 grid and Trace."""
    warmup = addon.addon.warmup
    warmup.start()
    assert warmup.start() is False  # once per session
    warmup.wait()
    assert warmup.ready() and warmup.status()[2] is None and warmup.status_text() == ""
    assert bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13") == {"FINISHED"}
    compiles = _Compiles()
    event.register("numba:compile", compiles)
    try:
        assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    finally:
        event.unregister("numba:compile", compiles)
    assert compiles.names == []
    assert scene.metric_pseudomesh.last_points > 1000


def test_a_trace_started_while_compiling_waits_with_progress(addon, scene, monkeypatch):
    """A trace job run during the warm-up waits for it and reports the compile's progress."""
    warmup = addon.addon.warmup
    gate = threading.Event()
    job = dict(
        warmup._job, thread=threading.Thread(target=gate.wait), fraction=0.4, message="trace", ready=threading.Event()
    )
    monkeypatch.setattr(warmup, "_job", job)
    job["thread"].start()
    assert warmup.running() and warmup.status_text() == "Compiling engine… 40%"
    assert bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=3) == {"FINISHED"}
    s = scene.metric_pseudomesh
    s.size_scale = 3.0
    tracing = addon.addon.tracing
    run = tracing.BackgroundTrace(tracing.TraceJob(bpy.context, bpy.context.active_object, s)).start()
    assert not run.wait(timeout=0.5)  # held by the "compile"
    assert "compiling the engine" in run.message and run.fraction == 0.4
    job["ready"].set()
    gate.set()
    assert run.wait(timeout=300) and run.error is None and run.job.pm.n_lines > 0
