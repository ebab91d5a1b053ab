"""Writing a pseudo-mesh into Blender (addon/curves.py), on a pseudo-mesh built by hand."""

import bpy
import numpy as np
from conftest import curve_positions, engine_module, make_active
from mathutils import Matrix


def _pseudomesh(addon):
    pm_mod = engine_module("pseudomesh")
    lines = [
        np.array([[0, 0], [1, 0], [2, 0.5]]),
        np.array([[0, 1], [1, 1.2]]),  # major
        np.array([[0.5, 0], [0.5, 1], [0.6, 2], [0.7, 3]]),
    ]  # minor
    points = np.concatenate(lines)
    offsets = np.concatenate([[0], np.cumsum([len(x) for x in lines])])
    family = np.array([0, 0, 1])
    n = len(points)
    extras = {
        "degenerate_points": np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 1.0]]),
        "degenerate_kind": np.array([0, 1, 1], np.int8),
        "degenerate_curves_points": np.array([[0, 2], [1, 2.5], [2, 3]], float),
        "degenerate_curves_offsets": np.array([0, 3]),
        "isotropic_regions_points": np.array([[3, 3], [4, 3], [4, 4], [3, 4], [3, 3]], float),
        "isotropic_regions_offsets": np.array([0, 5]),
    }
    return pm_mod.PseudoMesh(
        points,
        offsets,
        family,
        bbox=(0, 0, 4, 4),
        stop_reason=np.array([[0, 2], [1, 3], [0, 0]]),
        line_origin=np.array([1, 0, 0]),
        anisotropy=np.linspace(0, 1, n),
        sizes=np.column_stack([np.full(n, 0.1), np.full(n, 0.3)]),
        arclength=np.arange(n, dtype=float),
        extras=extras,
    )


def _source(scene, name="src", z=0.5):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([(0, 0, z), (4, 0, z), (4, 4, z), (0, 4, z)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    make_active(obj)
    return obj


def test_curves_hold_exactly_the_pseudomesh_points(addon, scene):
    pm = _pseudomesh(addon)
    src = _source(scene)
    out = addon.addon.curves.write_pseudomesh(scene, src, pm, z=0.5)
    coll = out["collection"]
    assert coll.name == "src pseudo-mesh" and coll.name in scene.collection.children
    for family, label in ((0, "major"), (1, "minor")):
        obj = bpy.data.objects[f"src {label}"]
        assert obj.type == "CURVES" and obj.name in coll.objects and obj.parent == src
        pos, offsets = curve_positions(obj)
        expected = np.concatenate([pm.line(i) for i in range(pm.n_lines) if pm.family[i] == family])
        np.testing.assert_allclose(pos[:, :2], expected, atol=1e-6)
        np.testing.assert_allclose(pos[:, 2], 0.5)
        sizes = [len(pm.line(i)) for i in range(pm.n_lines) if pm.family[i] == family]
        assert list(np.diff(offsets)) == sizes
        data = obj.data
        if hasattr(data, "set_types"):
            assert {d.value for d in data.attributes["curve_type"].data} == {1}  # POLY
        else:  # Blender 4.2: Catmull-Rom (type 0) at resolution 1, the same polyline
            assert "curve_type" not in data.attributes
            assert {d.value for d in data.attributes["resolution"].data} == {1}
        mask = np.repeat(pm.family == family, np.diff(pm.offsets))
        for name, values in (
            ("anisotropy", pm.anisotropy[mask]),
            ("arclength", pm.arclength[mask]),
            ("h1", pm.sizes[mask, 0]),
            ("h2", pm.sizes[mask, 1]),
        ):
            got = np.array([d.value for d in data.attributes[name].data])
            np.testing.assert_allclose(got, values, rtol=1e-6, err_msg=name)
        lines = np.flatnonzero(pm.family == family)
        assert [d.value for d in data.attributes["line_index"].data] == list(lines)
        assert [d.value for d in data.attributes["stop_end"].data] == list(pm.stop_reason[lines, 1])
        assert [d.value for d in data.attributes["origin"].data] == list(pm.line_origin[lines])
        radius = np.array([d.value for d in data.attributes["radius"].data])
        # default width 4/500; thinned to 0.15·h1 = 0.015 only where that is smaller (never here)
        np.testing.assert_allclose(radius, 0.5 * 4 / 500, rtol=1e-6)
        assert data.materials[0].name == f"Metric {label}"


def test_topology_objects(addon, scene):
    pm = _pseudomesh(addon)
    src = _source(scene, z=0.0)
    out = addon.addon.curves.write_pseudomesh(scene, src, pm, marker_size=0.1)
    pts = out["degenerate points"]
    kinds = [d.value for d in pts.data.attributes["degenerate_kind"].data]
    assert kinds == [0, 1, 1]
    dg = bpy.context.evaluated_depsgraph_get()
    ev = pts.evaluated_get(dg)
    mesh = ev.to_mesh()
    sizes = sorted(len(p.vertices) for p in mesh.polygons)
    ev.to_mesh_clear()
    assert sizes == [3, 3, 20]  # two trisector triangles, one wedge disc
    dcurves = out["degenerate curves"]
    pos, offsets = curve_positions(dcurves)
    np.testing.assert_allclose(pos[:, :2], pm.extras["degenerate_curves_points"], atol=1e-6)
    regions = out["isotropic regions"]
    assert len(regions.data.polygons) == 1 and len(regions.data.polygons[0].vertices) == 4
    area = regions.data.polygons[0].area
    assert abs(area - 1.0) < 1e-6


def test_rerun_replaces_the_collection_and_leaves_the_source_alone(addon, scene):
    pm = _pseudomesh(addon)
    src = _source(scene)
    before = (len(src.data.vertices), sorted(a.name for a in src.data.attributes), len(src.modifiers))
    curves = addon.addon.curves
    curves.write_pseudomesh(scene, src, pm)
    n_objects = len(bpy.data.objects)
    n_curves = len(bpy.data.hair_curves)
    curves.write_pseudomesh(scene, src, pm)
    assert len(bpy.data.objects) == n_objects and len(bpy.data.hair_curves) == n_curves
    assert len([c for c in bpy.data.collections if c.name.startswith("src pseudo-mesh")]) == 1
    assert (len(src.data.vertices), sorted(a.name for a in src.data.attributes), len(src.modifiers)) == before
    curves.remove_collection(src)
    assert [o.name for o in bpy.data.objects] == ["src"]


def test_curves_follow_the_source_transform(addon, scene):
    pm = _pseudomesh(addon)
    src = _source(scene, z=0.0)
    addon.addon.curves.write_pseudomesh(scene, src, pm)
    src.matrix_world = Matrix.Translation((1.0, 2.0, 3.0)) @ Matrix.Rotation(0.5, 4, "Z")
    bpy.context.view_layer.update()
    major = bpy.data.objects["src major"]
    assert np.allclose(np.array(major.matrix_world), np.array(src.matrix_world))


def test_writing_a_million_points_is_fast_enough_to_be_usable(addon, scene):
    """Correctness at scale (the ≤ 1 s target itself is measured by scripts/bench_addon.py)."""
    pm_mod = engine_module("pseudomesh")
    rng = np.random.default_rng(0)
    n_lines, per = 20000, 50
    points = rng.random((n_lines * per, 2))
    offsets = np.arange(0, n_lines * per + 1, per)
    family = (np.arange(n_lines) % 2).astype(np.int8)
    pm = pm_mod.PseudoMesh(points, offsets, family, bbox=(0, 0, 1, 1))
    src = _source(scene)
    out = addon.addon.curves.write_pseudomesh(scene, src, pm)
    assert len(out["major"].data.points) + len(out["minor"].data.points) == n_lines * per
    pos, _ = curve_positions(out["minor"])
    np.testing.assert_allclose(pos[:per, :2], points[per : 2 * per], atol=1e-6)


def test_lines_thin_where_the_metric_refines(addon, scene):
    curves = addon.addon.curves
    r = curves.line_radius(0.1, np.array([1.0, 0.2, 0.01, np.nan]))
    np.testing.assert_allclose(r, [0.05, 0.03, 0.0015, 0.05])
    np.testing.assert_allclose(curves.line_radius(0.1, np.array([0.01]), thin_by_size=False), [0.05])


def test_cross_field_singularities_are_drawn(addon, scene):
    # a filled isotropic region: its cross-field singularities get a marker each, by valence
    pm_mod = engine_module("pseudomesh")
    pm = pm_mod.PseudoMesh(
        np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
        np.array([0, 2, 4]),
        np.array([0, 1], np.int8),
        bbox=(0, 0, 1, 1),
        extras={
            "cross_singularities": np.array([[0.2, 0.2], [0.5, 0.5], [0.8, 0.3]]),
            "cross_singularity_valence": np.array([3, 5, 3], np.int8),
            "cross_singularity_partner": np.array([1, 0, -1]),
        },
    )
    src = _source(scene, z=0.0)
    out = addon.addon.curves.write_pseudomesh(scene, src, pm, marker_size=0.1)
    obj = out["cross-field singularities"]
    assert obj.parent == src and obj.users_collection[0] == out["collection"]
    assert [d.value for d in obj.data.attributes["valence"].data] == [3, 5, 3]
    assert [d.value for d in obj.data.attributes["cancelled"].data] == [True, True, False]
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = ev.to_mesh()
    sizes = sorted(len(p.vertices) for p in mesh.polygons)
    ev.to_mesh_clear()
    assert sizes == [4, 4, 5]  # two diamonds (valence 3), one pentagon (valence 5)
