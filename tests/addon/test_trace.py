"""Trace Pseudo-Mesh: the curves are the engine's lines for the same metric and parameters."""

import bpy
import numpy as np
import pytest
from conftest import curve_positions, engine_module
from mathutils import Matrix


def _engine_reference(addon, obj, settings):
    """What the engine gives for the mesh's metric with the panel's parameters."""
    mm = addon.addon.attributes.read_metric(obj, settings.metric_attribute)
    fields = engine_module("fields")
    kw = dict(interpolation=settings.interpolation, size_scale=settings.size_scale)
    grid = fields.regular_grid_of(mm.vertices, mm.triangles)
    assert grid is not None  # the eq13 grid mesh is a lattice: traced as a grid field, as its file would be
    shape, origin, spacing = grid
    field = fields.GridField(mm.tensors.reshape(*shape, 3), origin=origin, spacing=spacing, **kw)
    params = addon.addon.tracing.trace_params(settings)
    return engine_module("placement").trace(field, **params)


def test_curves_equal_the_engine_output(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 2.0
    settings.seed = 3
    settings.theta_p = 25.0
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    pm = _engine_reference(addon, eq13_grid, settings)
    assert pm.n_lines > 20
    for family, label in ((0, "major"), (1, "minor")):
        obj = bpy.data.objects[f"eq13 {label}"]
        pos, offsets = curve_positions(obj)
        lines = [pm.line(i) for i in range(pm.n_lines) if pm.family[i] == family and len(pm.line(i))]
        assert list(np.diff(offsets)) == [len(x) for x in lines]
        np.testing.assert_allclose(pos[:, :2], np.concatenate(lines), atol=1e-5)
        assert obj.users_collection[0].name == "eq13 pseudo-mesh"
    assert settings.last_lines == pm.n_lines and settings.last_points == pm.n_points
    assert settings.last_source == "eq13" and settings.last_time > 0
    # eq13 degenerates along curves h1(x) = h2(y): the topology is written too
    assert "eq13 degenerate curves" in bpy.data.objects


def test_trace_is_deterministic_and_replaces_its_collection(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    bpy.ops.metric_pseudomesh.trace()
    first, _ = curve_positions(bpy.data.objects["eq13 major"])
    names = sorted(o.name for o in bpy.data.objects)
    bpy.ops.metric_pseudomesh.trace()
    second, _ = curve_positions(bpy.data.objects["eq13 major"])
    assert sorted(o.name for o in bpy.data.objects) == names
    np.testing.assert_array_equal(first, second)


def test_trace_by_name_follows_the_transform_and_keeps_the_source(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    eq13_grid.matrix_world = Matrix.Translation((10.0, -2.0, 1.0)) @ Matrix.Rotation(0.7, 4, "Z")
    attrs = sorted(a.name for a in eq13_grid.data.attributes)
    metric_before = np.array([d.vector[:] for d in eq13_grid.data.attributes["metric"].data])
    bpy.context.view_layer.objects.active = None
    assert bpy.ops.metric_pseudomesh.trace(source="eq13") == {"FINISHED"}
    bpy.context.view_layer.update()
    major = bpy.data.objects["eq13 major"]
    assert major.parent == eq13_grid
    np.testing.assert_allclose(np.array(major.matrix_world), np.array(eq13_grid.matrix_world), atol=1e-6)
    assert sorted(a.name for a in eq13_grid.data.attributes) == attrs
    np.testing.assert_array_equal(
        np.array([d.vector[:] for d in eq13_grid.data.attributes["metric"].data]), metric_before
    )


def test_paper_preset_and_custom_distances_reach_the_engine(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    params = addon.addon.tracing.trace_params(settings)
    assert params["preset"] == "default" and "d_p" not in params
    settings.preset = "paper"
    settings.override_distances = True
    settings.d_p = 0.6
    settings.d_s = 1.3
    params = addon.addon.tracing.trace_params(settings)
    assert params["preset"] == "paper" and params["d_p"] == pytest.approx(0.6) and params["d_s"] == pytest.approx(1.3)


def test_cancel_leaves_the_scene_unchanged(addon, eq13_grid):
    """The cancel check the modal operator passes stops the engine; nothing is written."""
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 2.0
    job = addon.addon.tracing.TraceJob(bpy.context, eq13_grid, settings)
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) >= 2

    errors = engine_module("errors")
    with pytest.raises(errors.Cancelled):
        job.run(progress=lambda f, m: None, cancel=cancel)
    assert "eq13 pseudo-mesh" not in bpy.data.collections
    assert [o.name for o in bpy.data.objects] == ["eq13"]


def test_progress_is_reported(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    job = addon.addon.tracing.TraceJob(bpy.context, eq13_grid, settings)
    seen = []
    job.run(progress=lambda f, m: seen.append((f, m)))
    assert seen and seen[-1][0] == 1.0
    fractions = [f for f, _ in seen]
    assert all(0.0 <= f <= 1.0 for f in fractions)


def test_background_trace_runs_in_a_thread_and_finishes_in_the_main_thread(addon, eq13_grid):
    """What the modal operator does between timer events (modal handlers need a UI)."""
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    settings.compute_quality = False
    tracing = addon.addon.tracing
    run = tracing.BackgroundTrace(tracing.TraceJob(bpy.context, eq13_grid, settings)).start()
    assert run.wait(timeout=600) and run.error is None
    assert run.fraction == 1.0 and "Esc to cancel" in run.status_text()
    assert "eq13 pseudo-mesh" not in bpy.data.collections  # nothing written from the thread
    run.job.finish(bpy.context, settings)
    assert settings.last_points == len(bpy.data.objects["eq13 major"].data.points) + len(
        bpy.data.objects["eq13 minor"].data.points
    )


def test_quality_stats_are_measured_in_the_worker_thread(addon, eq13_grid, monkeypatch):
    """The panel's spacing and coverage are measured with the trace, in the worker thread; the
    main thread only stores them (they cost more than the trace on real metrics)."""
    import threading

    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    settings.compute_quality = True
    tracing = addon.addon.tracing
    quality = engine_module("quality")
    calls = []
    real = quality.pseudomesh_stats

    results = []

    def recording(*args, **kwargs):
        calls.append((threading.current_thread().name, kwargs.get("measures")))
        results.append(real(*args, **kwargs))
        return results[-1]

    monkeypatch.setattr(quality, "pseudomesh_stats", recording)
    run = tracing.BackgroundTrace(tracing.TraceJob(bpy.context, eq13_grid, settings)).start()
    assert run.wait(timeout=600) and run.error is None
    assert calls == [("metric-pseudomesh-trace", tracing.PANEL_MEASURES)]
    assert run.message == "measuring quality"
    run.job.finish(bpy.context, settings)
    assert len(calls) == 1  # nothing measured in the main thread
    assert 0.7 < settings.last_spacing < 1.4 and 0.5 < settings.last_spacing_band <= 1.0
    assert settings.last_coverage_major > 0.9 and settings.last_coverage_minor > 0.9
    # the band where the metric's sizes grow by at most 1.3 per unit (a grid field has by_growth)
    slow = results[0]["spacing"]["by_growth"][0]
    assert settings.last_band_slow_growth == pytest.approx(slow["share_unit_band"])
    assert settings.last_slow_growth_share == pytest.approx(slow["samples"] / results[0]["spacing"]["samples"])
    assert 0.0 < settings.last_slow_growth_share <= 1.0
    # Quality Stats off: nothing measured, the panel shows none
    settings.compute_quality = False
    job = tracing.TraceJob(bpy.context, eq13_grid, settings)
    job.run()
    job.finish(bpy.context, settings)
    assert len(calls) == 1 and settings.last_spacing == -1.0 and settings.last_coverage_major == -1.0
    assert settings.last_band_slow_growth == -1.0 and settings.last_slow_growth_share == -1.0


def test_a_measured_trace_asks_the_compile_helper_for_the_quality_kernels(addon, eq13_grid, monkeypatch):
    """With Quality Stats on, a Trace asks the first trace's compile helper to compile the
    panel's measures too (engine.warmup.compile_with_tracer); with them off it asks nothing."""
    settings = bpy.context.scene.metric_pseudomesh
    settings.size_scale = 3.0
    warmup = engine_module("warmup")
    asked = []
    monkeypatch.setattr(warmup, "compile_with_tracer", lambda *extras: asked.append(extras))
    tracing = addon.addon.tracing
    for quality_on in (True, False):
        settings.compute_quality = quality_on
        tracing.TraceJob(bpy.context, eq13_grid, settings).run()
    assert asked == [("quality",)]


def test_background_trace_cancel(addon, eq13_grid):
    settings = bpy.context.scene.metric_pseudomesh
    tracing = addon.addon.tracing
    run = tracing.BackgroundTrace(tracing.TraceJob(bpy.context, eq13_grid, settings))
    run.cancel()  # Esc before the first progress report
    run.start()
    assert run.wait(timeout=600)
    assert isinstance(run.error, engine_module("errors").Cancelled)
    assert [o.name for o in bpy.data.objects] == ["eq13"]
