"""Reading metrics from (and writing them to) Blender meshes.

Convention (README "Metric on a mesh"): a mesh object carries its metric in its *local* XY
plane as a point-domain FLOAT_VECTOR attribute, by default ``metric`` = (m11, m12, m22), in
local (object) units: a local vector d has metric length √(dᵀ M d). Faces define the P1 support;
quads and n-gons are triangulated (Blender's loop triangles), loose vertices are ignored, holes
stay holes. A FLOAT point attribute (e.g. ``mach``) can instead be the solution a Hessian metric
is built from.

Blender stores attributes as float32, so strongly anisotropic tensors can come back not
positive-definite: :func:`read_metric` counts them and either raises a :class:`MeshInputError`
naming how many and the first vertex, or, with ``clamp=True``, raises the smaller eigenvalue to
``CLAMP_RATIO`` × the larger one (h2/h1 ≤ 1000).

Nothing here modifies the mesh it reads.
"""

import numpy as np

from ..engine.errors import EngineError
from .numba_setup import engine

METRIC_ATTRIBUTE = "metric"
CLAMP_RATIO = 1e-6  # smallest allowed λ2/λ1 after clamping (h2/h1 ≤ 1000)
PLANAR_TOLERANCE = 1e-6  # |z - z_mean| allowed, relative to the mesh's XY extent


class MeshInputError(EngineError):
    """The Blender object/mesh/attribute cannot be used as a metric source."""


# ------------------------------------------------------------------------------- geometry
def mesh_of(obj):
    """The object's mesh data, or a MeshInputError naming what the object is instead."""
    if obj is None:
        raise MeshInputError("no source object: make a mesh object active or pick one in the Metric panel")
    if obj.type != "MESH":
        raise MeshInputError(f"object {obj.name!r} is not a mesh (its type is {obj.type})")
    return obj.data


def vertices_local(mesh):
    """Vertex positions (N, 3) float64, in the object's local coordinates."""
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def triangles(mesh):
    """(T, 3) int64 vertex indices of the mesh's faces, triangulated (quads, n-gons)."""
    mesh.calc_loop_triangles()
    tri = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri)
    return tri.reshape(-1, 3).astype(np.int64)


def planar_xy(obj, verts, tris):
    """(xy (N, 2), z) of a mesh whose used vertices lie in one local plane z = const.

    Raises MeshInputError for a mesh without faces or one that is not planar in local XY.
    """
    name = obj.name
    if len(tris) == 0:
        raise MeshInputError(f"mesh {name!r} has no faces: the faces define where the metric lives")
    used = np.zeros(len(verts), bool)
    used[tris.ravel()] = True
    v = verts[used]
    extent = float(np.ptp(v[:, :2], axis=0).max())
    z = float(np.median(v[:, 2]))
    dev = np.abs(v[:, 2] - z)
    tol = PLANAR_TOLERANCE * max(extent, 1e-30)
    if dev.max() > tol:
        i = int(np.flatnonzero(used)[int(np.argmax(dev))])
        raise MeshInputError(
            f"mesh {name!r} is not planar in its local XY plane: vertex {i} is {dev.max():.3g} off "
            f"z = {z:.6g} (allowed {tol:.3g}); the metric is 2-D, in the object's local XY plane"
        )
    return np.ascontiguousarray(verts[:, :2]), z


# ------------------------------------------------------------------------------- attributes
def point_attribute(mesh, name, data_type, obj_name=None):
    """The point-domain attribute ``name`` of ``data_type`` ("FLOAT_VECTOR", "FLOAT"), checked."""
    where = f"mesh {obj_name or mesh.name!r}"
    if not name:
        raise MeshInputError(f"{where}: no attribute name given")
    attr = mesh.attributes.get(name)
    if attr is None:
        have = sorted(
            a.name
            for a in mesh.attributes
            if a.domain == "POINT" and a.data_type == data_type and not a.name.startswith(".")
        )
        hint = (
            f"; point {data_type} attributes it has: {', '.join(have)}"
            if have
            else (f"; it has no point {data_type} attribute (use Add Analytic Metric or Import Metric)")
        )
        raise MeshInputError(f"{where} has no attribute {name!r}{hint}")
    if attr.domain != "POINT" or attr.data_type != data_type:
        raise MeshInputError(
            f"{where}: attribute {name!r} is {attr.data_type} on the {attr.domain} domain; "
            f"expected {data_type} on the POINT domain"
        )
    return attr


def attribute_names(mesh, data_type):
    """Names of the point-domain attributes of ``data_type`` (for the panel's search)."""
    if mesh is None:
        return []
    return [
        a.name
        for a in mesh.attributes
        if a.domain == "POINT" and a.data_type == data_type and not a.name.startswith(".")
    ]


def read_vector_attribute(mesh, name, obj_name=None):
    """(N, 3) float64 values of a point FLOAT_VECTOR attribute."""
    attr = point_attribute(mesh, name, "FLOAT_VECTOR", obj_name)
    buf = np.empty(len(mesh.vertices) * 3, np.float32)
    attr.data.foreach_get("vector", buf)
    return buf.reshape(-1, 3).astype(np.float64)


def read_scalar_attribute(mesh, name, obj_name=None):
    """(N,) float64 values of a point FLOAT attribute."""
    attr = point_attribute(mesh, name, "FLOAT", obj_name)
    buf = np.empty(len(mesh.vertices), np.float32)
    attr.data.foreach_get("value", buf)
    return buf.astype(np.float64)


def write_vector_attribute(mesh, name, values):
    """Create or overwrite the point FLOAT_VECTOR attribute ``name`` with (N, 3) values."""
    values = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
    attr = mesh.attributes.get(name)
    if attr is not None and (attr.domain != "POINT" or attr.data_type != "FLOAT_VECTOR"):
        mesh.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = mesh.attributes.new(name, "FLOAT_VECTOR", "POINT")
    attr.data.foreach_set("vector", values)
    mesh.update()
    return attr


def write_scalar_attribute(mesh, name, values):
    """Create or overwrite the point FLOAT attribute ``name`` with (N,) values."""
    values = np.ascontiguousarray(values, dtype=np.float32).reshape(-1)
    attr = mesh.attributes.get(name)
    if attr is not None and (attr.domain != "POINT" or attr.data_type != "FLOAT"):
        mesh.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = mesh.attributes.new(name, "FLOAT", "POINT")
    attr.data.foreach_set("value", values)
    mesh.update()
    return attr


# ------------------------------------------------------------------------------- SPD checks
def non_spd_rows(tensors):
    """Boolean mask of rows (m11, m12, m22) that are NaN/inf or not positive-definite, judged
    as the engine judges them (:func:`engine.fields.spd_violations`, relative to each scale)."""
    return engine("fields").spd_violations(tensors)


def clamp_spd(tensors, ratio=CLAMP_RATIO):
    """Tensors with λ2 raised to at least ``ratio``·λ1 (λ1 > 0 required); returns (new, n_changed)
    (:func:`engine.operations.clamp_anisotropy_spd`; rows with NaN or λ1 ≤ 0 are left as they are)."""
    return engine("operations").clamp_anisotropy_spd(tensors, ratio)


def checked_tensors(tensors, used, obj_name, attribute, clamp=False):
    """The tensors of the used vertices made SPD or a MeshInputError saying how many are not.

    Returns (tensors, n_clamped). Unused (loose) vertices get the identity, which nothing reads.
    """
    t = np.array(tensors, dtype=np.float64)
    t[~used] = (1.0, 0.0, 1.0)
    n_clamped = 0
    bad = non_spd_rows(t)
    if bad.any() and clamp:
        t, n_clamped = clamp_spd(t)
        bad = non_spd_rows(t)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        row = tensors[i]
        n = int(bad.sum())
        hint = " (try 'Clamp to SPD')" if not clamp else " (NaN or λ1 ≤ 0 cannot be clamped)"
        raise MeshInputError(
            f"mesh {obj_name!r}, attribute {attribute!r}: {n} of {int(used.sum())} tensors are not "
            f"symmetric positive-definite{hint}; the first is vertex {i}: (m11, m12, m22) = "
            f"({row[0]:.6g}, {row[1]:.6g}, {row[2]:.6g})"
        )
    return t, n_clamped


# ------------------------------------------------------------------------------- one call
class MeshMetric:
    """What a mesh object provides to the engine, in its local coordinates.

    vertices (N, 2) float64, triangles (T, 3) int64, tensors (N, 3) float64 (m11, m12, m22),
    z (the plane's local z), n_clamped (tensors repaired by clamping), name (object name).
    """

    def __init__(self, name, vertices, triangles, tensors, z=0.0, n_clamped=0, attribute=METRIC_ATTRIBUTE):
        self.name = name
        self.vertices = vertices
        self.triangles = triangles
        self.tensors = tensors
        self.z = z
        self.n_clamped = n_clamped
        self.attribute = attribute

    @property
    def used(self):
        used = np.zeros(len(self.vertices), bool)
        used[self.triangles.ravel()] = True
        return used


def read_mesh_geometry(obj):
    """(name, xy (N, 2), triangles (T, 3), z) of a planar mesh object."""
    mesh = mesh_of(obj)
    verts = vertices_local(mesh)
    tris = triangles(mesh)
    xy, z = planar_xy(obj, verts, tris)
    return xy, tris, z


def read_metric(obj, attribute=METRIC_ATTRIBUTE, clamp=False):
    """The metric attribute of a mesh object as a :class:`MeshMetric` (checked, SPD)."""
    mesh = mesh_of(obj)
    xy, tris, z = read_mesh_geometry(obj)
    raw = read_vector_attribute(mesh, attribute, obj.name)
    used = np.zeros(len(xy), bool)
    used[tris.ravel()] = True
    tens, n_clamped = checked_tensors(raw, used, obj.name, attribute, clamp)
    return MeshMetric(obj.name, xy, tris, tens, z, n_clamped, attribute)


def read_solution(obj, attribute):
    """(xy, triangles, values (N,), z) of a FLOAT point attribute, NaNs reported."""
    mesh = mesh_of(obj)
    xy, tris, z = read_mesh_geometry(obj)
    values = read_scalar_attribute(mesh, attribute, obj.name)
    used = np.zeros(len(xy), bool)
    used[tris.ravel()] = True
    bad = used & ~np.isfinite(values)
    if bad.any():
        raise MeshInputError(
            f"mesh {obj.name!r}, attribute {attribute!r}: {int(bad.sum())} values are NaN or infinite; "
            f"the first is vertex {int(np.flatnonzero(bad)[0])}"
        )
    return xy, tris, values, z
