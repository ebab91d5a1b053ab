"""The "Metric Glyphs" Geometry-Nodes group: one ellipse per point of a metric attribute.

For a point with metric M = (m11, m12, m22) (local units, 1/length²) the ellipse has its axes
along the eigenvectors, half-axis ``Scale``·0.5·h_i along e_i, h_i = λ_i^(-1/2): with the default
Scale = 1 the ellipses of an ideal (unit) grid touch. The group reads the attribute by name
(input ``Attribute``), so it re-evaluates whenever that attribute changes.

Inputs: Geometry (points or mesh vertices), Source (an object whose vertices are used as well,
in its local coordinates: a Curves object with this modifier and Source = the metric mesh is
what Add Glyphs makes, because Cycles renders curves only on Curves objects), Attribute (FLOAT_VECTOR point attribute, default
``metric``), Scale, Resolution (points per ellipse), Density (every n-th point, by index),
Line Width (local units; curve radius = width/2), Material, As Mesh (output edge loops instead of
curves: what ``to_mesh()`` and tests read; curves are what Cycles renders with a width).
Points whose tensor is not positive-definite get no glyph.
"""

import math

import bpy

GROUP_NAME = "Metric Glyphs"
MODIFIER_NAME = "Metric Glyphs"

INPUTS = (  # name, socket type, default, min
    ("Source", "NodeSocketObject", None, None),
    ("Attribute", "NodeSocketString", "metric", None),
    ("Scale", "NodeSocketFloat", 1.0, 0.0),
    ("Resolution", "NodeSocketInt", 32, 3),
    ("Density", "NodeSocketInt", 1, 1),
    ("Line Width", "NodeSocketFloat", 0.01, 0.0),
    ("Material", "NodeSocketMaterial", None, None),
    ("As Mesh", "NodeSocketBool", False, None),
)


def _math(nodes, op, a=None, b=None):
    node = nodes.new("ShaderNodeMath")
    node.operation = op
    if a is not None:
        node.inputs[0].default_value = a
    if b is not None:
        node.inputs[1].default_value = b
    return node


def build_group(name=GROUP_NAME):
    """Create (or return the existing) "Metric Glyphs" node group."""
    ng = bpy.data.node_groups.get(name)
    if ng is not None:
        return ng
    ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    for sname, stype, default, minimum in INPUTS:
        sock = ng.interface.new_socket(name=sname, in_out="INPUT", socket_type=stype)
        if default is not None:
            sock.default_value = default
        if minimum is not None:
            sock.min_value = minimum
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = ng.nodes
    L = ng.links.new
    gin = n.new("NodeGroupInput")
    gout = n.new("NodeGroupOutput")

    # points: the modified geometry plus the Source object's (in its own local coordinates)
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = "ORIGINAL"
    L(gin.outputs["Source"], info.inputs["Object"])
    points = n.new("GeometryNodeJoinGeometry")
    L(info.outputs["Geometry"], points.inputs["Geometry"])
    L(gin.outputs["Geometry"], points.inputs["Geometry"])

    # metric → deviator → (λ1, λ2, φ)
    attr = n.new("GeometryNodeInputNamedAttribute")
    attr.data_type = "FLOAT_VECTOR"
    L(gin.outputs["Attribute"], attr.inputs["Name"])
    sep = n.new("ShaderNodeSeparateXYZ")
    L(attr.outputs["Attribute"], sep.inputs["Vector"])
    m11, m12, m22 = sep.outputs["X"], sep.outputs["Y"], sep.outputs["Z"]
    tsum = _math(n, "ADD")
    L(m11, tsum.inputs[0])
    L(m22, tsum.inputs[1])
    t = _math(n, "MULTIPLY", b=0.5)
    L(tsum.outputs[0], t.inputs[0])
    adiff = _math(n, "SUBTRACT")
    L(m11, adiff.inputs[0])
    L(m22, adiff.inputs[1])
    a = _math(n, "MULTIPLY", b=0.5)
    L(adiff.outputs[0], a.inputs[0])
    ab = n.new("ShaderNodeCombineXYZ")
    L(a.outputs[0], ab.inputs["X"])
    L(m12, ab.inputs["Y"])
    r = n.new("ShaderNodeVectorMath")
    r.operation = "LENGTH"
    L(ab.outputs["Vector"], r.inputs[0])
    lam1 = _math(n, "ADD")
    L(t.outputs[0], lam1.inputs[0])
    L(r.outputs["Value"], lam1.inputs[1])
    lam2 = _math(n, "SUBTRACT")
    L(t.outputs[0], lam2.inputs[0])
    L(r.outputs["Value"], lam2.inputs[1])
    atan = _math(n, "ARCTAN2")  # atan2(A, B) = atan2(b, a)
    L(m12, atan.inputs[0])
    L(a.outputs[0], atan.inputs[1])
    phi = _math(n, "MULTIPLY", b=0.5)
    L(atan.outputs[0], phi.inputs[0])

    # half-axes Scale·0.5·h_i
    half_scale = _math(n, "MULTIPLY", b=0.5)
    L(gin.outputs["Scale"], half_scale.inputs[0])
    axes = []
    for lam in (lam1, lam2):
        h = _math(n, "INVERSE_SQRT")
        L(lam.outputs[0], h.inputs[0])
        s = _math(n, "MULTIPLY")
        L(h.outputs[0], s.inputs[0])
        L(half_scale.outputs[0], s.inputs[1])
        axes.append(s)
    scale = n.new("ShaderNodeCombineXYZ")
    scale.inputs["Z"].default_value = 1.0
    L(axes[0].outputs[0], scale.inputs["X"])
    L(axes[1].outputs[0], scale.inputs["Y"])
    rot = n.new("FunctionNodeAxisAngleToRotation")
    rot.inputs["Axis"].default_value = (0.0, 0.0, 1.0)
    L(phi.outputs[0], rot.inputs["Angle"])

    # selection: every Density-th point, SPD tensors only (λ2 > 0)
    index = n.new("GeometryNodeInputIndex")
    mod = _math(n, "FLOORED_MODULO")
    L(index.outputs["Index"], mod.inputs[0])
    L(gin.outputs["Density"], mod.inputs[1])
    nth = _math(n, "LESS_THAN", b=0.5)
    L(mod.outputs[0], nth.inputs[0])
    spd = _math(n, "GREATER_THAN", b=0.0)
    L(lam2.outputs[0], spd.inputs[0])
    both = _math(n, "MULTIPLY")
    L(nth.outputs[0], both.inputs[0])
    L(spd.outputs[0], both.inputs[1])
    sel = _math(n, "GREATER_THAN", b=0.5)
    L(both.outputs[0], sel.inputs[0])

    # ellipses. As Mesh: a closed edge loop of Resolution points (a cyclic circle). As curves: an
    # open arc of Resolution + 1 points over the full turn, whose last point is its first: Cycles
    # and EEVEE draw curves as hair strands, which ignore "cyclic", so a cyclic circle would render
    # with a gap between its last and first points (at 0°, "3 o'clock").
    circle = n.new("GeometryNodeCurvePrimitiveCircle")
    circle.mode = "RADIUS"
    circle.inputs["Radius"].default_value = 1.0
    L(gin.outputs["Resolution"], circle.inputs["Resolution"])
    arc = n.new("GeometryNodeCurveArc")
    arc.mode = "RADIUS"
    arc.inputs["Radius"].default_value = 1.0
    arc.inputs["Start Angle"].default_value = 0.0
    arc.inputs["Sweep Angle"].default_value = 2.0 * math.pi
    closing = _math(n, "ADD", b=1.0)
    L(gin.outputs["Resolution"], closing.inputs[0])
    L(closing.outputs[0], arc.inputs["Resolution"])
    shape = n.new("GeometryNodeSwitch")
    shape.input_type = "GEOMETRY"
    L(gin.outputs["As Mesh"], shape.inputs["Switch"])
    L(arc.outputs["Curve"], shape.inputs["False"])
    L(circle.outputs["Curve"], shape.inputs["True"])
    inst = n.new("GeometryNodeInstanceOnPoints")
    L(points.outputs["Geometry"], inst.inputs["Points"])
    L(sel.outputs[0], inst.inputs["Selection"])
    L(shape.outputs["Output"], inst.inputs["Instance"])
    L(rot.outputs["Rotation"], inst.inputs["Rotation"])
    L(scale.outputs["Vector"], inst.inputs["Scale"])
    realize = n.new("GeometryNodeRealizeInstances")
    L(inst.outputs["Instances"], realize.inputs["Geometry"])
    radius = _math(n, "MULTIPLY", b=0.5)
    L(gin.outputs["Line Width"], radius.inputs[0])
    set_radius = n.new("GeometryNodeSetCurveRadius")
    L(realize.outputs["Geometry"], set_radius.inputs["Curve"])
    L(radius.outputs[0], set_radius.inputs["Radius"])
    set_mat = n.new("GeometryNodeSetMaterial")
    L(set_radius.outputs["Curve"], set_mat.inputs["Geometry"])
    L(gin.outputs["Material"], set_mat.inputs["Material"])
    to_mesh = n.new("GeometryNodeCurveToMesh")
    L(set_mat.outputs["Geometry"], to_mesh.inputs["Curve"])
    switch = n.new("GeometryNodeSwitch")
    switch.input_type = "GEOMETRY"
    L(gin.outputs["As Mesh"], switch.inputs["Switch"])
    L(set_mat.outputs["Geometry"], switch.inputs["False"])
    L(to_mesh.outputs["Mesh"], switch.inputs["True"])
    L(switch.outputs["Output"], gout.inputs["Geometry"])
    _layout(ng)
    return ng


def _layout(ng):
    """Spread nodes left to right by link depth so the group is readable in the editor."""
    depth = {node.name: 0 for node in ng.nodes}
    for _ in range(len(ng.nodes)):
        changed = False
        for link in ng.links:
            d = depth[link.from_node.name] + 1
            if d > depth[link.to_node.name]:
                depth[link.to_node.name] = d
                changed = True
        if not changed:
            break
    rows = {}
    for node in ng.nodes:
        d = depth[node.name]
        node.location = (220 * d, -180 * rows.get(d, 0))
        rows[d] = rows.get(d, 0) + 1


def input_identifiers(ng):
    """{input name: socket identifier} of a node group (set modifier inputs by identifier)."""
    return {
        item.name: item.identifier
        for item in ng.interface.items_tree
        if getattr(item, "item_type", "SOCKET") == "SOCKET" and item.in_out == "INPUT"
    }


def set_inputs(mod, **values):
    """Set a Geometry-Nodes modifier's inputs by name (``Line_Width`` → "Line Width")."""
    ids = input_identifiers(mod.node_group)
    for key, value in values.items():
        name = key.replace("_", " ")
        mod[ids[name]] = value
    mod.id_data.update_tag()  # ID-property writes do not tag the depsgraph by themselves


def add_glyphs(
    obj,
    attribute="metric",
    scale=1.0,
    resolution=32,
    density=1,
    line_width=0.01,
    material=None,
    as_mesh=False,
    source=None,
):
    """Add (or update) the "Metric Glyphs" modifier on ``obj``; returns the modifier.

    ``source``: the object whose vertices carry the metric, when ``obj`` is not that object.
    """
    mod = obj.modifiers.get(MODIFIER_NAME)
    if mod is None or mod.type != "NODES":
        mod = obj.modifiers.new(MODIFIER_NAME, "NODES")
    mod.node_group = build_group()
    set_inputs(
        mod,
        Attribute=attribute,
        Scale=float(scale),
        Resolution=int(resolution),
        Density=int(density),
        Line_Width=float(line_width),
        As_Mesh=bool(as_mesh),
    )
    if material is not None:
        set_inputs(mod, Material=material)
    if source is not None:
        set_inputs(mod, Source=source)
    obj.update_tag()
    return mod
