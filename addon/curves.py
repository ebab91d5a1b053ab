"""Writing a pseudo-mesh into Blender: curve objects, topology markers, isotropic regions.

Everything goes into one collection per source object, ``"<source> pseudo-mesh"``, which a new
run replaces (only objects this module created are removed; the source is never changed):

- ``<source> major`` and ``<source> minor``: hair-curves objects (fast to write: 1M points in a
  fraction of a second; Cycles renders them with their ``radius``), poly curves whose points are
  exactly the engine's, in the source's local coordinates (z = the source plane). Per point:
  ``anisotropy`` (λ1 − λ2)/(λ1 + λ2), ``arclength`` (metric arc length from the line's start),
  ``h1``/``h2`` (Euclidean target sizes), ``radius`` (half the line width, local units, at most
0.15·h1 so lines stay apart where the metric refines). Per
  curve: ``line_index`` (index into the pseudo-mesh), ``stop_start``/``stop_end`` (stop reasons),
  ``origin`` (0 seed, 1 separatrix).
- ``<source> degenerate points``: one vertex per degenerate point with an INT
  ``degenerate_kind`` (0 wedge, 1 trisector); a Geometry-Nodes modifier instances a disc on
  wedges and a triangle on trisectors.
- ``<source> cross-field singularities`` (isotropic fill): one vertex per singularity of the
  cross field with an INT ``valence`` (3: index +1/4, 5: index −1/4) and a BOOLEAN ``cancelled``
  (paired with an opposite one closer than the cancel distance: it seeds no separatrix); markers
  a diamond on valence 3, a pentagon on valence 5.
- ``<source> degenerate curves``: hair curves; ``<source> isotropic regions``: a mesh of polygons.

All objects are parented to the source (identity parent inverse), so they follow its transform.
"""

import bpy
import numpy as np

COLLECTION_SUFFIX = " pseudo-mesh"
OWNER_KEY = "metric_pseudomesh_source"  # custom property marking what this module made
FAMILY_NAMES = ("major", "minor")
FAMILY_COLORS = {
    0: ((0.05, 0.20, 0.75), (0.35, 0.70, 1.00)),  # anisotropy 0 → 1 colour ramp
    1: ((0.70, 0.05, 0.05), (1.00, 0.55, 0.25)),
}
MARKER_GROUP = "Metric Degenerate Markers"
SINGULARITY_GROUP = "Metric Singularity Markers"


# ------------------------------------------------------------------------------ collection
def collection_name(source_name):
    return f"{source_name}{COLLECTION_SUFFIX}"


def find_collection(source):
    """The existing pseudo-mesh collection of ``source`` (None if there is none)."""
    coll = bpy.data.collections.get(collection_name(source.name))
    if coll is not None and coll.get(OWNER_KEY) == source.name:
        return coll
    return None


def _remove_object(obj):
    data = obj.data
    bpy.data.objects.remove(obj, do_unlink=True)
    if data is not None and data.users == 0:
        if isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)
        elif isinstance(data, bpy.types.Curves):
            bpy.data.hair_curves.remove(data)


def fresh_collection(scene, source):
    """An empty ``"<source> pseudo-mesh"`` collection linked to the scene (old content removed)."""
    coll = find_collection(source)
    if coll is None:
        coll = bpy.data.collections.new(collection_name(source.name))
        coll[OWNER_KEY] = source.name
    for obj in list(coll.objects):
        if obj.get(OWNER_KEY) == source.name:
            _remove_object(obj)
        else:
            coll.objects.unlink(obj)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def remove_collection(source):
    """Remove the pseudo-mesh collection of ``source`` and the objects this module put there."""
    coll = find_collection(source)
    if coll is None:
        return
    for obj in list(coll.objects):
        if obj.get(OWNER_KEY) == source.name:
            _remove_object(obj)
    bpy.data.collections.remove(coll)


def _new_object(name, data, coll, source):
    obj = bpy.data.objects.new(name, data)
    obj[OWNER_KEY] = source.name
    coll.objects.link(obj)
    obj.parent = source
    obj.matrix_parent_inverse.identity()
    return obj


# ------------------------------------------------------------------------------ materials
def _node_tree(mat):
    if mat.node_tree is None:  # Blender 4.2: new materials have no node tree yet
        mat.use_nodes = True
    return mat.node_tree


def line_material(name, colors, attribute="anisotropy"):
    """An emission material coloured by a point attribute through a two-colour ramp (reused by name)."""
    mat = bpy.data.materials.get(name)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*colors[0], 1.0)
    nt = _node_tree(mat)
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = attribute
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (*colors[0], 1.0)
    ramp.color_ramp.elements[1].color = (*colors[1], 1.0)
    emit = nt.nodes.new("ShaderNodeEmission")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(attr.outputs["Fac"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], emit.inputs["Color"])
    nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    for i, node in enumerate((attr, ramp, emit, out)):
        node.location = (250 * i, 0)
    return mat


def flat_material(name, color, alpha=1.0):
    """A plain emission material of one colour (reused by name)."""
    mat = bpy.data.materials.get(name)
    if mat is not None:
        return mat
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*color, alpha)
    nt = _node_tree(mat)
    nt.nodes.clear()
    emit = nt.nodes.new("ShaderNodeEmission")
    emit.inputs["Color"].default_value = (*color, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    if alpha < 1.0:
        transparent = nt.nodes.new("ShaderNodeBsdfTransparent")
        mix = nt.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = alpha
        nt.links.new(transparent.outputs["BSDF"], mix.inputs[1])
        nt.links.new(emit.outputs["Emission"], mix.inputs[2])
        nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
    else:
        nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


# ------------------------------------------------------------------------------ curves
def _set_attr(data, name, domain, data_type, values):
    attr = data.attributes.get(name)
    if attr is None:
        attr = data.attributes.new(name, data_type, domain)
    key = "vector" if data_type == "FLOAT_VECTOR" else "value"
    kind = np.float32 if data_type.startswith("FLOAT") else bool if data_type == "BOOLEAN" else np.int32
    attr.data.foreach_set(key, np.ascontiguousarray(values, dtype=kind).reshape(-1))


def make_polylines(curves, n_curves):
    """Make every curve evaluate to exactly its points (straight segments between them).

    Blender 4.3+: ``set_types(type="POLY")``. Blender 4.2 has no such method, and writing the
    ``curve_type`` attribute from Python corrupts memory there (the curves' cached type counts
    go stale), so its curves stay Catmull-Rom with ``resolution`` 1: one evaluated point per
    control point, the same polyline.
    """
    if hasattr(curves, "set_types"):
        curves.set_types(type="POLY")
    else:
        _set_attr(curves, "resolution", "CURVE", "INT", np.ones(n_curves, np.int32))


def new_curves(name, points_xy, offsets, z=0.0, radius=0.01):
    """A hair-curves datablock of poly curves: curve i is points_xy[offsets[i]:offsets[i+1]].

    ``points_xy`` (P, 2) local coordinates; ``radius`` a scalar or (P,) array (local units).
    """
    curves = bpy.data.hair_curves.new(name)
    sizes = np.diff(np.asarray(offsets, dtype=np.int64))
    keep = sizes > 0
    sizes = sizes[keep]
    if len(sizes):
        curves.add_curves(sizes.tolist())
        pos = np.empty((len(points_xy), 3), np.float32)
        pos[:, :2] = points_xy
        pos[:, 2] = z
        curves.attributes["position"].data.foreach_set("vector", pos.reshape(-1))
        make_polylines(curves, len(sizes))
        _set_attr(
            curves, "radius", "POINT", "FLOAT", np.broadcast_to(np.asarray(radius, np.float32), (len(points_xy),))
        )
    return curves


def default_line_width(bbox):
    """A line width (local units) that reads well at full view: 1/500 of the larger bbox side."""
    xmin, ymin, xmax, ymax = (float(v) for v in bbox)
    return max(xmax - xmin, ymax - ymin, 1e-12) / 500.0


SIZE_FRACTION = 0.15  # with thinning, a line is at most this fraction of the local size h1 wide (radius)


def line_radius(width, h1, thin_by_size=True):
    """Per-point curve radius: half the line width, or less where lines are closer (≈ h1 apart).

    ``width`` in local units; ``h1`` (P,) the smallest target size at each point (Euclidean).
    """
    radius = np.full(len(h1), 0.5 * float(width))
    if thin_by_size:
        h1 = np.asarray(h1, np.float64)
        ok = np.isfinite(h1) & (h1 > 0)
        radius[ok] = np.minimum(radius[ok], SIZE_FRACTION * h1[ok])
    return radius


def family_curves(pm, family, name, z=0.0, line_width=None, thin_by_size=True):
    """Hair-curves datablock of the lines of one family, with per-point/per-curve attributes."""
    counts = np.diff(pm.offsets)
    sel_lines = np.flatnonzero((pm.family == family) & (counts > 0))
    point_mask = np.repeat(pm.family == family, counts)
    pts = pm.points[point_mask]
    sub_counts = counts[sel_lines]
    offsets = np.concatenate([[0], np.cumsum(sub_counts)])
    width = default_line_width(pm.bbox) if not line_width else float(line_width)
    radius = line_radius(width, pm.sizes[point_mask, 0], thin_by_size)
    curves = new_curves(name, pts, offsets, z=z, radius=radius)
    if len(sel_lines):
        _set_attr(curves, "anisotropy", "POINT", "FLOAT", np.nan_to_num(pm.anisotropy[point_mask]))
        _set_attr(curves, "arclength", "POINT", "FLOAT", np.nan_to_num(pm.arclength[point_mask]))
        _set_attr(curves, "h1", "POINT", "FLOAT", np.nan_to_num(pm.sizes[point_mask, 0]))
        _set_attr(curves, "h2", "POINT", "FLOAT", np.nan_to_num(pm.sizes[point_mask, 1]))
        _set_attr(curves, "line_index", "CURVE", "INT", sel_lines)
        _set_attr(curves, "stop_start", "CURVE", "INT", pm.stop_reason[sel_lines, 0])
        _set_attr(curves, "stop_end", "CURVE", "INT", pm.stop_reason[sel_lines, 1])
        _set_attr(curves, "origin", "CURVE", "INT", pm.line_origin[sel_lines])
    return curves


# ------------------------------------------------------------------------------ topology
# (attribute value, polygon vertices, material name, colour) per marker kind
DEGENERATE_MARKERS = (
    (0, 20, "Metric wedge", (0.1, 0.6, 0.1)),  # wedge: a disc
    (1, 3, "Metric trisector", (0.85, 0.1, 0.6)),  # trisector: a triangle
)
SINGULARITY_MARKERS = (
    (3, 4, "Metric valence-3 singularity", (1.0, 0.55, 0.0)),  # index +1/4: a diamond
    (5, 5, "Metric valence-5 singularity", (0.0, 0.65, 0.85)),  # index −1/4: a pentagon
)


def _marker_group(name=MARKER_GROUP, attribute="degenerate_kind", markers=DEGENERATE_MARKERS):
    """Geometry-Nodes group instancing one flat polygon per point, chosen by the INT point
    ``attribute``: for each (value, vertices, material, colour) of ``markers``, a ``vertices``-gon
    of radius Size on the points whose attribute equals ``value``."""
    ng = bpy.data.node_groups.get(name)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    size = ng.interface.new_socket(name="Size", in_out="INPUT", socket_type="NodeSocketFloat")
    size.default_value = 0.05
    size.min_value = 0.0
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = ng.nodes
    L = ng.links.new
    gin = n.new("NodeGroupInput")
    gout = n.new("NodeGroupOutput")
    kind = n.new("GeometryNodeInputNamedAttribute")
    kind.data_type = "INT"
    kind.inputs["Name"].default_value = attribute
    join = n.new("GeometryNodeJoinGeometry")
    for value, vertices, material, colour in markers:
        is_kind = n.new("FunctionNodeCompare")
        is_kind.data_type = "INT"
        is_kind.operation = "EQUAL"
        is_kind.inputs["B"].default_value = value
        L(kind.outputs["Attribute"], is_kind.inputs["A"])
        shape = n.new("GeometryNodeMeshCircle")
        shape.fill_type = "NGON"
        shape.inputs["Vertices"].default_value = vertices
        L(gin.outputs["Size"], shape.inputs["Radius"])
        mat = n.new("GeometryNodeSetMaterial")
        mat.inputs["Material"].default_value = flat_material(material, colour)
        L(shape.outputs["Mesh"], mat.inputs["Geometry"])
        inst = n.new("GeometryNodeInstanceOnPoints")
        L(gin.outputs["Geometry"], inst.inputs["Points"])
        L(is_kind.outputs["Result"], inst.inputs["Selection"])
        L(mat.outputs["Geometry"], inst.inputs["Instance"])
        L(inst.outputs["Instances"], join.inputs["Geometry"])
    realize = n.new("GeometryNodeRealizeInstances")
    L(join.outputs["Geometry"], realize.inputs["Geometry"])
    L(realize.outputs["Geometry"], gout.inputs["Geometry"])
    return ng


def marker_points_mesh(name, points, attribute, values, z=0.0):
    """A vertex-only mesh with one vertex per point and the INT point ``attribute`` = values."""
    mesh = bpy.data.meshes.new(name)
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    mesh.vertices.add(len(pts))
    co = np.empty((len(pts), 3), np.float32)
    co[:, :2] = pts
    co[:, 2] = z
    mesh.vertices.foreach_set("co", co.reshape(-1))
    _set_attr(mesh, attribute, "POINT", "INT", np.asarray(values).reshape(-1))
    mesh.update()
    return mesh


def degenerate_points_mesh(name, points, kinds, z=0.0):
    """A vertex-only mesh with one vertex per degenerate point and INT ``degenerate_kind``."""
    return marker_points_mesh(name, points, "degenerate_kind", kinds, z)


def polygons_mesh(name, points, offsets, z=0.0):
    """A mesh with one n-gon per closed polygon points[offsets[i]:offsets[i+1]] (repeat dropped)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    offsets = np.asarray(offsets, np.int64)
    keep = np.ones(len(pts), bool)
    for i in range(len(offsets) - 1):
        a, b = offsets[i], offsets[i + 1]
        if b - a >= 2 and np.allclose(pts[a], pts[b - 1]):
            keep[b - 1] = False
    new_index = np.cumsum(keep) - 1
    sizes = np.array([keep[offsets[i] : offsets[i + 1]].sum() for i in range(len(offsets) - 1)], np.int64)
    loops = new_index[keep]
    polys = sizes >= 3
    mesh = bpy.data.meshes.new(name)
    v = pts[keep]
    mesh.vertices.add(len(v))
    co = np.empty((len(v), 3), np.float32)
    co[:, :2] = v
    co[:, 2] = z
    mesh.vertices.foreach_set("co", co.reshape(-1))
    loop_sel = np.repeat(polys, sizes)
    mesh.loops.add(int(sizes[polys].sum()))
    mesh.loops.foreach_set("vertex_index", loops[loop_sel].astype(np.int32))
    mesh.polygons.add(int(polys.sum()))
    new_starts = np.concatenate([[0], np.cumsum(sizes[polys])])[:-1]
    mesh.polygons.foreach_set("loop_start", new_starts.astype(np.int32))
    mesh.update(calc_edges=True)
    mesh.validate()
    return mesh


def _add_marker_modifier(obj, group, size):
    mod = obj.modifiers.new("Markers", "NODES")
    mod.node_group = group
    for item in group.interface.items_tree:
        if getattr(item, "in_out", None) == "INPUT" and item.name == "Size":
            mod[item.identifier] = float(size)
    return mod


# ------------------------------------------------------------------------------ one call
def write_pseudomesh(scene, source, pm, z=0.0, line_width=None, marker_size=None, thin_by_size=True):
    """Replace the source's pseudo-mesh collection by the curves and topology of ``pm``.

    ``line_width`` (local units; None = 1/500 of the domain); with ``thin_by_size`` lines get
    thinner where the metric's sizes are small, so refined regions stay readable.

    Returns {"collection": coll, "major": obj, "minor": obj, ...} for the objects written.
    """
    coll = fresh_collection(scene, source)
    out = {"collection": coll}
    for family, label in enumerate(FAMILY_NAMES):
        name = f"{source.name} {label}"
        data = family_curves(pm, family, name, z=z, line_width=line_width, thin_by_size=thin_by_size)
        data.materials.append(line_material(f"Metric {label}", FAMILY_COLORS[family]))
        out[label] = _new_object(name, data, coll, source)
    ex = pm.extras
    xmin, ymin, xmax, ymax = (float(v) for v in pm.bbox)
    size = marker_size or max(xmax - xmin, ymax - ymin, 1e-12) / 120.0
    if "degenerate_points" in ex and len(ex["degenerate_points"]):
        name = f"{source.name} degenerate points"
        kinds = ex.get("degenerate_kind", np.zeros(len(ex["degenerate_points"]), np.int8))
        obj = _new_object(name, degenerate_points_mesh(name, ex["degenerate_points"], kinds, z), coll, source)
        _add_marker_modifier(obj, _marker_group(), size)
        out["degenerate points"] = obj
    if "cross_singularities" in ex and len(ex["cross_singularities"]):
        name = f"{source.name} cross-field singularities"
        pts = ex["cross_singularities"]
        valence = ex.get("cross_singularity_valence", np.full(len(pts), 3, np.int8))
        mesh = marker_points_mesh(name, pts, "valence", valence, z)
        partner = np.asarray(ex.get("cross_singularity_partner", np.full(len(pts), -1)))
        _set_attr(mesh, "cancelled", "POINT", "BOOLEAN", partner >= 0)
        obj = _new_object(name, mesh, coll, source)
        group = _marker_group(SINGULARITY_GROUP, "valence", SINGULARITY_MARKERS)
        _add_marker_modifier(obj, group, 0.7 * size)
        out["cross-field singularities"] = obj
    if "degenerate_curves_points" in ex and len(ex["degenerate_curves_points"]):
        name = f"{source.name} degenerate curves"
        data = new_curves(
            name,
            ex["degenerate_curves_points"],
            ex["degenerate_curves_offsets"],
            z=z,
            radius=0.75 * (line_width or default_line_width(pm.bbox)),
        )
        data.materials.append(flat_material("Metric degenerate curve", (0.1, 0.1, 0.1)))
        out["degenerate curves"] = _new_object(name, data, coll, source)
    if "isotropic_regions_points" in ex and len(ex["isotropic_regions_points"]):
        name = f"{source.name} isotropic regions"
        data = polygons_mesh(name, ex["isotropic_regions_points"], ex["isotropic_regions_offsets"], z=z)
        data.materials.append(flat_material("Metric isotropic region", (0.95, 0.85, 0.2), alpha=0.35))
        out["isotropic regions"] = _new_object(name, data, coll, source)
    return out
