"""Bad input gives an operator report (never a traceback) and leaves the scene unchanged."""

import bpy
import numpy as np
import pytest
from conftest import make_active, scene_state


def _grid(scene, name="grid", z=None, faces=True):
    mesh = bpy.data.meshes.new(name)
    verts = [(x, y, 0.0 if z is None else z(x, y)) for y in range(3) for x in range(3)]
    quads = (
        [(j * 3 + i, j * 3 + i + 1, j * 3 + i + 4, j * 3 + i + 3) for j in range(2) for i in range(2)] if faces else []
    )
    mesh.from_pydata(verts, [], quads)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    make_active(obj)
    return obj


def _metric(obj, values, name="metric", data_type="FLOAT_VECTOR"):
    attr = obj.data.attributes.new(name, data_type, "POINT")
    attr.data.foreach_set("vector" if data_type != "FLOAT" else "value", np.asarray(values, np.float32).ravel())


def _fails(op, match, **kw):
    before = scene_state()
    with pytest.raises(RuntimeError, match=match):
        op(**kw)
    assert scene_state() == before


OPS_ON_METRIC = [
    lambda: bpy.ops.metric_pseudomesh.trace,
    lambda: bpy.ops.metric_pseudomesh.smooth_metric,
    lambda: bpy.ops.metric_pseudomesh.add_glyphs,
]


@pytest.mark.parametrize("get_op", OPS_ON_METRIC)
def test_no_active_object(addon, scene, get_op):
    bpy.context.view_layer.objects.active = None
    _fails(get_op(), "no source object")


@pytest.mark.parametrize("get_op", OPS_ON_METRIC)
def test_not_a_mesh(addon, scene, get_op):
    empty = bpy.data.objects.new("an empty", None)
    scene.collection.objects.link(empty)
    make_active(empty)
    _fails(get_op(), r"'an empty' is not a mesh \(its type is EMPTY\)")


@pytest.mark.parametrize("get_op", OPS_ON_METRIC)
def test_missing_attribute(addon, scene, get_op):
    obj = _grid(scene)
    _metric(obj, np.tile([1, 0, 1], 9), name="other")
    _fails(get_op(), r"has no attribute 'metric'; point FLOAT_VECTOR attributes it has: other")


@pytest.mark.parametrize("get_op", OPS_ON_METRIC)
def test_wrongly_typed_attribute(addon, scene, get_op):
    obj = _grid(scene)
    _metric(obj, np.ones(9), data_type="FLOAT")
    _fails(get_op(), "attribute 'metric' is FLOAT on the POINT domain; expected FLOAT_VECTOR")


def test_non_spd_values_are_counted(addon, scene):
    obj = _grid(scene)
    vals = np.tile([1.0, 0.0, 1.0], (9, 1))
    vals[[2, 5, 7]] = (1.0, 3.0, 1.0)  # indefinite
    _metric(obj, vals)
    for op in (bpy.ops.metric_pseudomesh.trace, bpy.ops.metric_pseudomesh.smooth_metric):
        _fails(op, r"3 of 9 tensors are not symmetric positive-definite .*first is vertex 2")


def test_nan_values_are_reported_even_with_clamping(addon, scene):
    obj = _grid(scene)
    vals = np.tile([1.0, 0.0, 1.0], (9, 1))
    vals[4] = (np.nan, 0.0, 1.0)
    _metric(obj, vals)
    scene.metric_pseudomesh.clamp_spd = True
    _fails(bpy.ops.metric_pseudomesh.trace, r"1 of 9 tensors .*cannot be clamped.*vertex 4")


def test_non_planar_mesh(addon, scene):
    obj = _grid(scene, z=lambda x, y: 0.3 if (x, y) == (1, 1) else 0.0)
    _metric(obj, np.tile([1, 0, 1], 9))
    _fails(bpy.ops.metric_pseudomesh.trace, r"not planar in its local XY plane: vertex 4 is 0.3 off")


def test_mesh_without_faces(addon, scene):
    obj = _grid(scene, faces=False)
    _metric(obj, np.tile([1, 0, 1], 9))
    _fails(bpy.ops.metric_pseudomesh.trace, "has no faces")


def test_unknown_named_source(addon, scene):
    _fails(bpy.ops.metric_pseudomesh.trace, "no object named 'nope'", source="nope")


def test_solution_attribute_missing_for_hessian(addon, scene):
    obj = _grid(scene)
    _metric(obj, np.tile([1, 0, 1], 9))
    scene.metric_pseudomesh.source_kind = "HESSIAN"
    scene.metric_pseudomesh.solution_attribute = "mach"
    _fails(bpy.ops.metric_pseudomesh.trace, "has no attribute 'mach'; it has no point FLOAT attribute")
    _fails(bpy.ops.metric_pseudomesh.hessian_metric, "has no attribute 'mach'")


@pytest.mark.parametrize("op_name", ["smooth_metric", "hessian_metric", "export_metric"])
def test_non_planar_mesh_for_the_other_readers(addon, scene, op_name, tmp_path):
    obj = _grid(scene, z=lambda x, y: 0.3 if (x, y) == (1, 1) else 0.0)
    _metric(obj, np.tile([1, 0, 1], 9))
    _metric(obj, np.arange(9.0), name="u", data_type="FLOAT")
    scene.metric_pseudomesh.solution_attribute = "u"
    kw = {"filepath": str(tmp_path / "out.sol")} if op_name == "export_metric" else {}
    _fails(getattr(bpy.ops.metric_pseudomesh, op_name), "not planar in its local XY plane: vertex 4", **kw)
    assert not list(tmp_path.iterdir())


def test_export_to_a_missing_folder_is_a_report(addon, scene, tmp_path):
    obj = _grid(scene)
    _metric(obj, np.tile([1, 0, 1], 9))
    path = tmp_path / "no such folder" / "out.sol"
    _fails(
        bpy.ops.metric_pseudomesh.export_metric,
        r"no such folder.*(does not exist|No such file or directory)",
        filepath=str(path),
    )


def test_source_removed_during_an_interactive_trace(addon, scene):
    """The modal Trace writes in the main thread after the engine: a vanished source is a report."""
    obj = _grid(scene)
    _metric(obj, np.tile([4.0, 0, 4.0], 9))
    settings = scene.metric_pseudomesh
    job = addon.addon.tracing.TraceJob(bpy.context, obj, settings)
    job.run()
    bpy.data.objects.remove(obj)
    before = scene_state()
    with pytest.raises(addon.addon.attributes.MeshInputError, match="'grid' was removed or renamed during the trace"):
        job.finish(bpy.context, settings)
    assert scene_state() == before and settings.last_source == ""


def test_glyphs_warn_about_non_spd_tensors(addon, scene, capsys):
    obj = _grid(scene)
    vals = np.tile([1.0, 0.0, 1.0], (9, 1))
    vals[[1, 8]] = (1.0, 3.0, 1.0)
    _metric(obj, vals)
    assert bpy.ops.metric_pseudomesh.add_glyphs() == {"FINISHED"}
    assert "2 of 9 tensors are not symmetric positive-definite; they get no glyph" in capsys.readouterr().out


def test_invoke_in_background_mode_runs_synchronously(addon, scene):
    """What a batch render gets from the UI call path: no modal handler, the result at once."""
    bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=2)
    scene.metric_pseudomesh.size_scale = 3.0
    scene.metric_pseudomesh.compute_quality = False
    assert bpy.app.background
    assert bpy.ops.metric_pseudomesh.trace("INVOKE_DEFAULT") == {"FINISHED"}
    assert (
        scene.metric_pseudomesh.last_points
        == len(bpy.data.objects["eq13 major"].data.points) + len(bpy.data.objects["eq13 minor"].data.points)
        > 0
    )


def test_export_over_a_folder_is_a_plain_report(addon, scene, tmp_path, capsys):
    obj = _grid(scene)
    _metric(obj, np.tile([1, 0, 1], 9))
    (tmp_path / "out.sol").mkdir()
    _fails(bpy.ops.metric_pseudomesh.export_metric, r"out.sol", filepath=str(tmp_path / "out.sol"), write_mesh=False)
    assert "unexpected" not in capsys.readouterr().out
