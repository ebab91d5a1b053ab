"""Undo works for every operator that changes the scene: one Ctrl-Z restores the state before it.

Blender's undo system starts disabled in background mode; two ``ed.undo_push`` calls initialise
it and give ``ed.undo`` a step to go back to. Operators are called as the UI calls them, with
their own undo push (``op("EXEC_DEFAULT", True)``): a call from Python pushes no step by default,
and ``ed.undo`` over changes that no step recorded is not an undo in Blender (memfile undo then
keeps the data blocks it believes unchanged; with a new Geometry-Nodes group on an existing
object that is a use-after-free in bpy 5.0.1, with Blender's own operators too). Memfile undo
reloads the data blocks, so the tests hold names, never Python references, across an undo. Export Metric and Clear Compiled Kernels
change nothing in the scene (files, the cache folder) and push no undo step.
"""

import bpy
import numpy as np
import pytest
from conftest import scene_state


def _state():
    """scene_state() plus attribute values, modifiers, the camera and the Metric settings' last run."""
    values = {}
    for mesh in bpy.data.meshes:
        for attr in mesh.attributes:
            if attr.domain == "POINT" and attr.data_type == "FLOAT_VECTOR" and not attr.name.startswith("."):
                buf = np.empty(len(mesh.vertices) * 3, np.float32)
                attr.data.foreach_get("vector", buf)
                values[(mesh.name, attr.name)] = buf.tobytes()
    modifiers = {o.name: [m.name for m in o.modifiers] for o in bpy.data.objects}
    s = bpy.context.scene.metric_pseudomesh
    camera = bpy.context.scene.camera.name if bpy.context.scene.camera else None
    return scene_state(), values, modifiers, (s.last_source, s.last_lines, s.last_points), camera


def _undo_point():
    """Make sure the undo system is running and the current state is an undo step."""
    bpy.ops.ed.undo_push(message="test: before")
    bpy.ops.ed.undo_push(message="test: before")
    assert bpy.ops.ed.undo.poll()


def _run_and_undo(op, **kwargs):
    """Run ``op``, check it changed the scene, undo once and check the scene is as before."""
    _undo_point()
    before = _state()
    assert op("EXEC_DEFAULT", True, **kwargs) == {"FINISHED"}  # undo push, as a click does
    after = _state()
    assert after != before, "the operator should change the scene"
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert _state() == before
    return after


@pytest.fixture
def small_grid(scene):
    res = bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=2)
    assert res == {"FINISHED"}
    s = scene.metric_pseudomesh
    s.size_scale = 3.0
    s.compute_quality = False
    return bpy.context.active_object.name


def test_undo_add_analytic_metric(addon, scene):
    after = _run_and_undo(bpy.ops.metric_pseudomesh.add_analytic_metric, metric="eq11", cells_per_unit=2)
    assert "eq11" in after[0][0]
    assert "eq11" not in bpy.data.objects


def test_undo_trace(addon, small_grid):
    after = _run_and_undo(bpy.ops.metric_pseudomesh.trace)
    assert f"{small_grid} major" in after[0][0]
    assert f"{small_grid} pseudo-mesh" not in bpy.data.collections
    assert bpy.context.scene.metric_pseudomesh.last_source == ""


def test_undo_trace_rerun_brings_back_the_first_run(addon, small_grid):
    s = bpy.context.scene.metric_pseudomesh
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    first = len(bpy.data.objects[f"{small_grid} major"].data.points)
    s.size_scale = 4.0
    _run_and_undo(bpy.ops.metric_pseudomesh.trace)
    assert len(bpy.data.objects[f"{small_grid} major"].data.points) == first


def test_undo_clear(addon, small_grid):
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    _run_and_undo(bpy.ops.metric_pseudomesh.clear)
    assert f"{small_grid} major" in bpy.data.objects


def test_undo_smooth_metric(addon, small_grid):
    _run_and_undo(bpy.ops.metric_pseudomesh.smooth_metric, iterations=3)
    assert "metric_smooth" not in bpy.data.objects[small_grid].data.attributes


def test_undo_hessian_metric(addon, small_grid):
    obj = bpy.data.objects[small_grid]
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    obj.data.attributes.new("u", "FLOAT", "POINT").data.foreach_set("value", co[:, 0] ** 2 + co[:, 1] ** 2)
    s = bpy.context.scene.metric_pseudomesh
    s.solution_attribute = "u"
    _run_and_undo(bpy.ops.metric_pseudomesh.hessian_metric, output="hmetric")
    assert "hmetric" not in bpy.data.objects[small_grid].data.attributes


def test_undo_add_glyphs(addon, small_grid):
    _run_and_undo(bpy.ops.metric_pseudomesh.add_glyphs)
    assert f"{small_grid} glyphs" not in bpy.data.objects
    assert "Metric Glyphs" not in bpy.data.node_groups


IN_PLACE_CHILD = r"""
import os
import sys
sys.path.insert(0, sys.argv[1])
import bpy
import conftest
conftest.load_addon_package().register()
bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=2)
bpy.ops.ed.undo_push(message="before")
bpy.ops.ed.undo_push(message="before")
for _ in range(3):     # add, undo, redo, undo: each step re-evaluates the glyphs
    assert bpy.ops.metric_pseudomesh.add_glyphs("EXEC_DEFAULT", True, in_place=True) == {"FINISHED"}
    bpy.context.view_layer.update()
    print("ADDED", [m.name for m in bpy.data.objects["eq13"].modifiers], flush=True)
    assert bpy.ops.ed.undo() == {"FINISHED"}
    bpy.context.view_layer.update()
    print("UNDONE", [m.name for m in bpy.data.objects["eq13"].modifiers], flush=True)
    assert bpy.ops.ed.redo() == {"FINISHED"}
    bpy.context.view_layer.update()
    print("REDONE", [m.name for m in bpy.data.objects["eq13"].modifiers], flush=True)
    assert bpy.ops.ed.undo() == {"FINISHED"}
    bpy.context.view_layer.update()
print("DONE", flush=True)
os._exit(0)     # bpy 4.2 crashes in static destructors at exit (see conftest.py)
"""


def test_undo_add_glyphs_in_place_is_clean():
    """Add Glyphs (in place) adds a Geometry-Nodes modifier to the existing metric object; undo
    removes it, redo brings it back, three times over, with nothing freed twice. A child process
    (a crash ends it) with a short timeout: a crash or a hang fails within seconds, never hangs
    the suite."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    proc = subprocess.run(
        [sys.executable, "-c", IN_PLACE_CHILD, str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )
    report = f"exit {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    assert proc.returncode == 0, report
    lines = proc.stdout.splitlines()
    assert lines.count("ADDED ['Metric Glyphs']") == 3, report
    assert lines.count("UNDONE []") == 3, report
    assert lines.count("REDONE ['Metric Glyphs']") == 3, report
    assert lines[-1] == "DONE", report


def test_undo_import_metric(addon, small_grid, tmp_path):
    path = tmp_path / "grid.sol"
    assert bpy.ops.metric_pseudomesh.export_metric(filepath=str(path)) == {"FINISHED"}
    _run_and_undo(bpy.ops.metric_pseudomesh.import_metric, filepath=str(tmp_path / "grid.mesh"))
    assert [o.name for o in bpy.data.objects] == [small_grid]


def test_undo_frame_for_render(addon, small_grid):
    _run_and_undo(bpy.ops.metric_pseudomesh.frame_for_render, resolution=64, samples=1)
    assert "Metric camera" not in bpy.data.objects


def test_undo_tensor_surfaces(addon, scene):
    _run_and_undo(bpy.ops.metric_pseudomesh.tensor_surfaces, resolution=12)
    assert "Tensor Surfaces" not in bpy.data.collections


def test_every_scene_changing_operator_has_undo(addon):
    no_undo = {"metric_pseudomesh.export_metric", "metric_pseudomesh.clear_numba_cache"}
    for cls in addon.addon.classes():
        idname = getattr(cls, "bl_idname", "")
        if not issubclass(cls, bpy.types.Operator) or idname in no_undo:
            continue
        assert "UNDO" in cls.bl_options, idname
