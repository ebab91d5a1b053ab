"""Import Metric (each file in ../shared/data), Export, Smooth, Build Hessian Metric, Hessian tracing."""

import bpy
import numpy as np
import pytest
from conftest import engine_module


def _vectors(mesh, name):
    buf = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.attributes[name].data.foreach_get("vector", buf)
    return buf.reshape(-1, 3).astype(np.float64)


def _scalars(mesh, name):
    buf = np.empty(len(mesh.vertices), np.float32)
    mesh.attributes[name].data.foreach_get("value", buf)
    return buf.astype(np.float64)


def test_import_mmg_supersonic_with_mach_expression(addon, scene, data_dir):
    path = data_dir / "mmg_naca_supersonic" / "naca-multiSols.mesh"
    res = bpy.ops.metric_pseudomesh.import_metric(filepath=str(path), hessian_of="norm(f1)/f4", solution_name="mach")
    assert res == {"FINISHED"}
    obj = bpy.context.active_object
    mesh = obj.data
    assert obj.name == "naca-multiSols" and len(mesh.vertices) == 15102 and len(mesh.polygons) == 30100
    names = {a.name: (a.data_type, a.domain) for a in mesh.attributes}
    assert names["f0"] == ("FLOAT", "POINT") and names["f1"] == ("FLOAT2", "POINT")
    assert names["f8"] == ("FLOAT_VECTOR", "POINT") and names["metric"] == ("FLOAT_VECTOR", "POINT")
    mach = _scalars(mesh, "mach")
    assert mach.min() < 0.05 and 1.3 < np.percentile(mach, 90) < 1.8
    # the metric attribute is the engine's Hessian metric for the same file and expression
    expected = engine_module("sources").load_source(str(path), hessian_of="norm(f1)/f4")
    np.testing.assert_allclose(_vectors(mesh, "metric"), expected.metric, rtol=1e-6)


def test_import_mmg_fluid_only_with_a_domain_expression(addon, scene, data_dir):
    """Domain = f6 (the signed wall distance): the aerofoil's inside is not imported, so it is
    not traced; a bad expression is a report naming it, with the scene unchanged."""
    path = data_dir / "mmg_naca_supersonic" / "naca-multiSols.mesh"
    res = bpy.ops.metric_pseudomesh.import_metric(filepath=str(path), hessian_of="norm(f1)/f4", domain="f6")
    assert res == {"FINISHED"}
    obj = bpy.context.active_object
    expected = engine_module("sources").load_source(str(path), hessian_of="norm(f1)/f4", domain="f6")
    assert len(obj.data.vertices) == len(expected.vertices) < 15102
    assert len(obj.data.polygons) == len(expected.data.triangles) < 30100
    np.testing.assert_allclose(_vectors(obj.data, "metric"), expected.metric, rtol=1e-6)
    co = np.array([v.co[:2] for v in obj.data.vertices])
    # no vertex strictly inside the profile (chord [0, 1], NACA 0012 half-thickness)
    x, y = co[:, 0], co[:, 1]
    xc = np.clip(x, 0.0, 1.0)
    yt = 0.6 * (0.2969 * np.sqrt(xc) - 0.1260 * xc - 0.3516 * xc**2 + 0.2843 * xc**3 - 0.1015 * xc**4)
    assert not ((x > 0.002) & (x < 0.998) & (np.abs(y) < yt - 0.002)).any()
    before = sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)
    with pytest.raises(RuntimeError, match=r"--domain 'f99': unknown field 'f99'"):
        bpy.ops.metric_pseudomesh.import_metric(filepath=str(path), hessian_of="norm(f1)/f4", domain="f99")
    assert (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)) == before


def test_import_mmg_without_choice_warns_and_keeps_fields(addon, scene, data_dir):
    path = data_dir / "mmg_naca_supersonic" / "naca-multiSols.mesh"
    assert bpy.ops.metric_pseudomesh.import_metric(filepath=str(path)) == {"FINISHED"}
    mesh = bpy.context.active_object.data
    assert "metric" not in mesh.attributes
    assert {f"f{i}" for i in range(9)} <= set(mesh.attributes.keys())
    np.testing.assert_allclose(_vectors(mesh, "f8")[0], (2.0, 0.0, 10.0))


def test_import_su2_transonic_default_mach_metric(addon, scene, data_dir):
    path = data_dir / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"
    assert bpy.ops.metric_pseudomesh.import_metric(filepath=str(path)) == {"FINISHED"}
    mesh = bpy.context.active_object.data
    assert len(mesh.vertices) == 5233 and len(mesh.polygons) == 10216
    assert {"Density", "Pressure", "mach", "metric"} <= set(mesh.attributes.keys())
    mm = addon.addon.attributes.read_metric(bpy.context.active_object)
    assert not addon.addon.attributes.non_spd_rows(mm.tensors).any()


def test_import_su2_laminar_quads_are_triangulated(addon, scene, data_dir):
    path = data_dir / "su2_naca0012_laminar" / "mesh_NACA0012_lam_hybrid_v1.su2"
    assert bpy.ops.metric_pseudomesh.import_metric(filepath=str(path)) == {"FINISHED"}
    mesh = bpy.context.active_object.data
    assert len(mesh.vertices) == 8741
    assert len(mesh.polygons) == 9080 + 2 * 4076
    assert "metric" in mesh.attributes


def test_import_riemann_portrait_as_a_pixel_grid(addon, scene, data_dir):
    path = data_dir / "riemann_portrait" / "Georg_Friedrich_Bernhard_Riemann.jpeg"
    assert bpy.ops.metric_pseudomesh.import_metric(filepath=str(path)) == {"FINISHED"}
    mesh = bpy.context.active_object.data
    assert len(mesh.vertices) == 903 * 986 and len(mesh.polygons) == 902 * 985
    assert {"grey", "metric"} <= set(mesh.attributes.keys())
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    assert tuple(co[:, :2].max(axis=0)) == (902.0, 985.0)


def test_import_of_a_bad_file_reports_and_changes_nothing(addon, scene, tmp_path):
    bad = tmp_path / "broken.mesh"
    bad.write_text("MeshVersionFormatted 2\nDimension 2\nVertices\n3\n0 0 0\n")
    before = sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)
    with pytest.raises(RuntimeError, match="broken.mesh"):
        bpy.ops.metric_pseudomesh.import_metric(filepath=str(bad))
    assert (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes)) == before
    with pytest.raises(RuntimeError, match="no such file"):
        bpy.ops.metric_pseudomesh.import_metric(filepath=str(tmp_path / "missing.mesh"))


def test_export_round_trips_through_medit(addon, eq13_grid, tmp_path):
    path = tmp_path / "eq13.sol"
    assert bpy.ops.metric_pseudomesh.export_metric(filepath=str(path)) == {"FINISHED"}
    assert path.is_file() and (tmp_path / "eq13.mesh").is_file()
    data = engine_module("io").read_source(str(tmp_path / "eq13.mesh"))
    mm = addon.addon.attributes.read_metric(eq13_grid)
    np.testing.assert_allclose(data.vertices, mm.vertices, rtol=1e-12)
    (name,) = [k for k in data.fields if data.kinds[k] == "tensor"]
    np.testing.assert_allclose(data.fields[name], mm.tensors, rtol=1e-7)


def test_smooth_metric_writes_a_new_attribute(addon, eq13_grid):
    mesh = eq13_grid.data
    original = _vectors(mesh, "metric")
    assert bpy.ops.metric_pseudomesh.smooth_metric(iterations=10, relax=0.1) == {"FINISHED"}
    np.testing.assert_array_equal(_vectors(mesh, "metric"), original)
    smooth = _vectors(mesh, "metric_smooth")
    mm = addon.addon.attributes.read_metric(eq13_grid)
    expected = engine_module("operations").smooth_mesh(mm.vertices, mm.triangles, mm.tensors, 10, 0.1)
    np.testing.assert_allclose(smooth, expected, rtol=1e-6)
    assert not np.allclose(smooth, original)
    with pytest.raises(RuntimeError, match="must differ"):
        bpy.ops.metric_pseudomesh.smooth_metric(output="metric")


def _quadratic_grid(scene):
    """eq13-sized grid with u = x² + 3y² (exact Hessian diag(2, 6))."""
    bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=3)
    obj = bpy.context.active_object
    co = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3).astype(np.float64)
    u = co[:, 0] ** 2 + 3 * co[:, 1] ** 2
    addon_attr = obj.data.attributes.new("u", "FLOAT", "POINT")
    addon_attr.data.foreach_set("value", u.astype(np.float32))
    return obj, co


def test_build_hessian_metric_is_exact_on_a_quadratic(addon, scene):
    obj, co = _quadratic_grid(scene)
    s = scene.metric_pseudomesh
    s.source_kind = "HESSIAN"
    s.solution_attribute = "u"
    s.hessian_c, s.hessian_hmin, s.hessian_hmax = 0.5, 0.01, 10.0
    assert bpy.ops.metric_pseudomesh.hessian_metric(output="hmetric") == {"FINISHED"}
    m = _vectors(obj.data, "hmetric")
    interior = (co[:, 0] > 0.5) & (co[:, 0] < 6.5) & (co[:, 1] > 0.5) & (co[:, 1] < 8.5)
    # C·|λ(H)| = 0.5·(2, 6) = (1, 3); float32 storage of u limits the accuracy
    np.testing.assert_allclose(m[interior], np.tile([1.0, 0.0, 3.0], (interior.sum(), 1)), atol=2e-3)


def test_trace_from_a_hessian_attribute_and_quality_stats(addon, scene):
    _quadratic_grid(scene)
    s = scene.metric_pseudomesh
    s.source_kind = "HESSIAN"
    s.solution_attribute = "u"
    s.hessian_c, s.hessian_hmin, s.hessian_hmax = 2.0, 0.01, 10.0
    assert bpy.ops.metric_pseudomesh.trace() == {"FINISHED"}
    assert s.last_lines > 10
    assert "Hessian" in s.last_message
    assert 0.7 < s.last_spacing < 1.4 and s.last_spacing_band > 0.5
    assert s.last_coverage_major > 0.9 and s.last_coverage_minor > 0.9


def test_trace_with_smoothing_changes_the_metric_not_the_mesh(addon, eq13_grid):
    s = bpy.context.scene.metric_pseudomesh
    s.size_scale = 3.0
    s.smooth_iterations = 5
    job = addon.addon.tracing.TraceJob(bpy.context, eq13_grid, s)
    job.run()
    raw = addon.addon.attributes.read_metric(eq13_grid).tensors
    # the eq13 grid mesh is a lattice: traced as a grid field over its nodes
    assert type(job.field).__name__ == "GridField"
    assert not np.allclose(job.field.tensors.reshape(-1, 3), raw)
    assert any("smoothing" in n for n in job.notes)


def test_trace_with_gradation_bounds_the_metrics_growth(addon, eq13_grid):
    """The panel's Gradation grades the metric before tracing (after smoothing): no edge of the
    source mesh grows faster than it; 0 is off, a factor of 1 or less is refused, named."""
    ops = engine_module("operations")
    tracing = addon.addon.tracing
    s = bpy.context.scene.metric_pseudomesh
    s.size_scale = 3.0
    xy, tris, _, compute = tracing.source_arrays(eq13_grid, s)
    raw, notes = compute()
    edges = ops.mesh_edges(tris)
    assert ops.edge_growth(xy, edges, raw).max() > 1.05 and not any("gradation" in n for n in notes)
    s.gradation = 1.05
    graded, notes = tracing.source_arrays(eq13_grid, s)[3]()
    assert ops.edge_growth(xy, edges, graded).max() <= 1.05 * (1 + 1e-6)
    assert (graded[:, 0] >= raw[:, 0] * (1 - 1e-9)).all()  # gradation only refines
    job = tracing.TraceJob(bpy.context, eq13_grid, s)
    job.run()
    assert any(n.startswith("gradation 1.05") for n in job.notes) and job.pm.n_lines > 0
    s.gradation = 0.8
    with pytest.raises(
        engine_module("errors").ParameterError, match=r"Gradation must be 0 \(off\) or a factor above 1, got 0.8"
    ):
        tracing.TraceJob(bpy.context, eq13_grid, s)
    s.gradation = 0.0
