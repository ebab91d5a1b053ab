"""The Tensor Surfaces operator (issue 6) on real bpy: one mesh object per family, its own
material, a ``surface_id`` face attribute equal to the engine's, cut-away, re-runs replace, bad
input reported with the scene unchanged."""

import json

import bpy
import numpy as np
import pytest
from conftest import engine_module, scene_state

RES = 24


def _mesh_arrays(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    loops = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    sid = np.empty(len(mesh.polygons), np.int32)
    mesh.attributes["surface_id"].data.foreach_get("value", sid)
    return co.reshape(-1, 3), loops.reshape(-1, 3), sid


def _engine_result(center, cut, axis="x", signs=(1, 1, 1)):
    fields3d, surfaces = engine_module("fields3d"), engine_module("surfaces")
    field = fields3d.SphericalField(center=center)
    result = surfaces.tensor_surfaces(field, resolution=RES)
    return [
        surfaces.cut_away(f.verts, f.faces, f.surface_id, cut, np.asarray(center), axis, signs) for f in result.families
    ]


def test_registered(addon):
    assert hasattr(bpy.types, "METRIC_PSEUDOMESH_OT_tensor_surfaces")
    assert bpy.ops.metric_pseudomesh.tensor_surfaces.get_rna_type().name == "Tensor Surfaces"


def test_one_object_per_family_with_material_and_engine_geometry(addon, scene):
    center = (0.1, -0.2, 0.05)
    res = bpy.ops.metric_pseudomesh.tensor_surfaces(center=center, resolution=RES, cut="OCTANT")
    assert res == {"FINISHED"}
    coll = bpy.data.collections["Tensor Surfaces"]
    objs = sorted(coll.objects, key=lambda o: o.name)
    assert [o.name for o in objs] == ["Tensor Surfaces 0", "Tensor Surfaces 1", "Tensor Surfaces 2"]
    mats = [o.data.materials[0] for o in objs]
    assert len({m.name for m in mats}) == 3
    assert len({tuple(np.round(m.diffuse_color, 3)) for m in mats}) == 3
    center32 = tuple(float(np.float32(c)) for c in center)  # what a FloatVectorProperty holds
    want = _engine_result(center32, "octant")
    for k, obj in enumerate(objs):
        co, tris, sid = _mesh_arrays(obj)
        v, f, s = want[k]
        np.testing.assert_allclose(co, v.astype(np.float32), atol=1e-6)
        np.testing.assert_array_equal(tris, f)
        np.testing.assert_array_equal(sid, s)
        assert len(np.unique(sid)) > 3
        # cut away: no face centroid in the + + + octant about the centre
        assert not (co[tris].mean(axis=1) - np.asarray(center) > 0).all(axis=1).any()
        stats = json.loads(obj["tensor_surfaces_stats"])
        assert obj["tensor_surfaces_family"] == k and "twist" in stats and stats["surfaces"] >= len(np.unique(sid)) - 0


def test_half_space_cut_and_rerun_replaces(addon, scene):
    assert bpy.ops.metric_pseudomesh.tensor_surfaces(resolution=RES, cut="NONE") == {"FINISHED"}
    full = {o.name: len(o.data.polygons) for o in bpy.data.collections["Tensor Surfaces"].objects}
    res = bpy.ops.metric_pseudomesh.tensor_surfaces(
        resolution=RES, cut="HALF", cut_axis="Z", cut_negative=(False, False, True)
    )
    assert res == {"FINISHED"}
    objs = list(bpy.data.collections["Tensor Surfaces"].objects)
    assert sorted(o.name for o in objs) == sorted(full)  # replaced, not duplicated
    assert not any(m.name.startswith("Tensor Surfaces 0.") for m in bpy.data.meshes)
    for obj in objs:
        co, tris, _ = _mesh_arrays(obj)
        assert (co[tris].mean(axis=1)[:, 2] >= 0).all()  # the z < 0 half is cut away
        assert 0 < len(tris) < full[obj.name]


def test_families_subset(addon, scene):
    assert bpy.ops.metric_pseudomesh.tensor_surfaces(resolution=RES, families=(False, True, False)) == {"FINISHED"}
    assert [o.name for o in bpy.data.collections["Tensor Surfaces"].objects] == ["Tensor Surfaces 1"]


def test_grid_file_source(addon, scene, tmp_path):
    fields3d = engine_module("fields3d")
    path = tmp_path / "sphere.npz"
    fields3d.save_grid3d(path, fields3d.sample_grid3d(fields3d.SphericalField(), (RES, RES, RES)))
    res = bpy.ops.metric_pseudomesh.tensor_surfaces(source="FILE", filepath=str(path), resolution=RES, cut="NONE")
    assert res == {"FINISHED"}
    obj = bpy.data.objects["Tensor Surfaces 0"]
    co, tris, sid = _mesh_arrays(obj)
    r = np.linalg.norm(co, axis=1)
    big = np.bincount(sid).argmax()
    rs = r[np.unique(tris[sid == big])]
    assert rs.std() < 0.02 * rs.mean()  # the radial family's largest surface is a sphere


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(hr="0.1+q"), "unknown name 'q'"),
        (dict(hr="0.1-r"), "must be a positive size"),
        (dict(source="FILE", filepath="/nonexistent/grid.npz"), "grid.npz: no such 3-D grid file"),
        (dict(source="FILE", filepath=""), "choose a 3-D grid file"),
        (dict(families=(False, False, False)), "at least one family"),
        (dict(box_min=(1, 1, 1), box_max=(0, 0, 0)), "bbox"),
    ],
)
def test_bad_input_is_reported_and_changes_nothing(addon, scene, kwargs, match):
    bpy.ops.metric_pseudomesh.tensor_surfaces(resolution=RES, families=(True, False, False))
    before = scene_state()
    with pytest.raises(RuntimeError, match=match):
        bpy.ops.metric_pseudomesh.tensor_surfaces(resolution=RES, **kwargs)
    assert scene_state() == before


def test_invoke_in_background_runs_synchronously(addon, scene):
    res = bpy.ops.metric_pseudomesh.tensor_surfaces("INVOKE_DEFAULT", resolution=16, families=(False, False, True))
    assert res == {"FINISHED"}
    assert "Tensor Surfaces 2" in bpy.data.objects
