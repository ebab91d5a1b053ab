"""Scene settings of the Metric panel: source, engine parameters, glyph options, last-run stats.

Stored on ``scene.metric_pseudomesh``. Lengths: θ_p in degrees; d_p, d_s in metric units; the
line width in the source's local (Euclidean) units, 0 = automatic (1/500 of the domain).

The engine's parameters (θ_p, d_p, d_s, seed, anisotropy threshold, the presets, the isotropic
modes) take their default, bounds and description from :mod:`engine.params`, so the panel
cannot offer what the engine refuses (tests/addon/test_props_params.py).
"""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..engine.params import ISOTROPIC_MODES, PRESET_HELP, PRESETS, TRACE_PARAMS
from .attributes import attribute_names

INT_MAX = 2**31 - 1  # Blender's IntProperty is 32-bit


def _source_mesh(settings, context):
    obj = settings.source or getattr(context, "active_object", None)
    return obj.data if obj is not None and obj.type == "MESH" else None


def _search_vectors(settings, context, edit_text):
    return [
        n for n in attribute_names(_source_mesh(settings, context), "FLOAT_VECTOR") if edit_text.lower() in n.lower()
    ]


def _search_scalars(settings, context, edit_text):
    return [n for n in attribute_names(_source_mesh(settings, context), "FLOAT") if edit_text.lower() in n.lower()]


def _is_mesh(_settings, obj):
    return obj.type == "MESH"


def _sentence(text):
    return text[:1].upper() + text[1:]


def engine_param(name, label, **ui):
    """A property for the engine parameter ``name``: default, bounds (an open bound moved inside,
    :meth:`engine.params.Param.ui_min`) and description from :data:`engine.params.TRACE_PARAMS`;
    ``ui``: what only the panel has (soft bounds, precision)."""
    spec = TRACE_PARAMS[name]
    kwargs = dict(name=label, default=spec.default, description=_sentence(spec.help))
    lo, hi = spec.ui_min(), spec.ui_max()
    if spec.kind == "int":
        lo = None if lo is None else max(int(lo), -INT_MAX)
        hi = None if hi is None else min(int(hi), INT_MAX)
    if lo is not None:
        kwargs["min"] = lo
    if hi is not None:
        kwargs["max"] = hi
    kwargs.update(ui)
    return (IntProperty if spec.kind == "int" else FloatProperty)(**kwargs)


PRESET_LABELS = {"default": "Unit Spacing", "paper": "Paper"}
ISOTROPIC_LABELS = {
    "fill": ("Fill", "Lines follow a cross field where the metric is isotropic (spacing stays the metric's)"),
    "blank": ("Blank", "Lines stop where the metric is isotropic, as in the paper"),
}


def _string(name, default, description, search=None):
    kwargs = dict(name=name, default=default, description=description)
    if search is not None:
        kwargs["search"] = search
    return StringProperty(**kwargs)


class MetricPseudoMeshSettings(bpy.types.PropertyGroup):
    # ---- source
    source: PointerProperty(
        name="Source",
        type=bpy.types.Object,
        poll=_is_mesh,
        description="Mesh carrying the metric (empty: the active object)",
    )
    source_kind: EnumProperty(
        name="Metric from",
        items=[
            ("METRIC", "Metric Attribute", "A FLOAT_VECTOR point attribute (m11, m12, m22)"),
            (
                "HESSIAN",
                "Hessian of Attribute",
                "Build the metric of Eq. 5 from the Hessian of a FLOAT point attribute",
            ),
        ],
        default="METRIC",
    )
    metric_attribute: _string(
        "Attribute", "metric", "Point FLOAT_VECTOR attribute holding (m11, m12, m22)", _search_vectors
    )
    solution_attribute: _string(
        "Solution", "", "Point FLOAT attribute (e.g. mach) whose Hessian gives the metric", _search_scalars
    )
    hessian_c: FloatProperty(
        name="C",
        default=0.0,
        min=0.0,
        soft_max=1e6,
        description="Scale of |Hessian| eigenvalues (Eq. 5), 2/(9 ε) for interpolation error ε; 0: the engine's default (ε = 0.2% of the solution's range)",
    )
    hessian_hmin: FloatProperty(
        name="h min",
        default=0.0,
        min=0.0,
        precision=5,
        description="Smallest target size (local units); 0: 1e-4 × the domain size",
    )
    hessian_hmax: FloatProperty(
        name="h max",
        default=0.0,
        min=0.0,
        precision=4,
        description="Largest target size (local units); 0: 1/20 of the domain size",
    )
    clamp_spd: BoolProperty(
        name="Clamp to SPD",
        default=False,
        description="Repair tensors float32 storage made not positive-definite (λ2 ≥ 1e-6 λ1) instead of stopping",
    )
    interpolation: EnumProperty(
        name="Interpolation",
        items=[
            ("linear", "Term by Term", "Linear interpolation of the entries (the paper's)"),
            ("log", "Log-Euclidean", "Linear interpolation of matrix logarithms"),
        ],
        default="linear",
    )
    smooth_iterations: IntProperty(
        name="Smoothing",
        default=0,
        min=0,
        soft_max=200,
        description="Iterations of Laplacian smoothing, Eq. 14, before tracing",
    )
    smooth_relax: FloatProperty(name="Relax", default=0.1, min=0.0, max=1.0, description="ω of Eq. 14")
    gradation: FloatProperty(
        name="Gradation",
        default=0.0,
        min=0.0,
        soft_max=3.0,
        description=(
            "MMG-style gradation after smoothing: sizes grow by at most this factor per unit of the "
            "source metric, before Size Scale (H^s per unit of the traced metric at size scale s; 1.3 "
            "is MMG's default; lines follow a fast-growing size only by ending); 0: off"
        ),
    )
    size_scale: FloatProperty(
        name="Size Scale",
        default=1.0,
        min=1e-6,
        soft_max=10.0,
        description="Multiply every target size by this (M / s²): fewer, wider-spaced lines above 1",
    )
    # ---- engine
    preset: EnumProperty(
        name="Preset",
        items=[(key, PRESET_LABELS.get(key, key), _sentence(PRESET_HELP[key])) for key in PRESETS],
        default="default",
    )
    override_distances: BoolProperty(
        name="Custom Distances", default=False, description="Use the d_p and d_s below instead of the preset's"
    )
    theta_p: engine_param("theta_p", "θ_p")
    d_p: engine_param("d_p", "d_p", soft_max=2.0)
    d_s: engine_param("d_s", "d_s", soft_max=3.0)
    seed: engine_param("seed", "Seed")
    min_anisotropy: engine_param("min_anisotropy", "Anisotropy Threshold", precision=4)
    isotropic: EnumProperty(
        name="Isotropic Regions",
        items=[
            ("preset", "Preset's", "Fill with Unit Spacing, blank with Paper"),
            *[(mode, *ISOTROPIC_LABELS[mode]) for mode in ISOTROPIC_MODES],
        ],
        default="preset",
    )
    compute_quality: BoolProperty(
        name="Quality Stats",
        default=True,
        description="After tracing, measure spacing and coverage (engine.quality) for the Last Run panel",
    )
    thin_lines: BoolProperty(
        name="Thin Where Refined",
        default=True,
        description="Make lines thinner where target sizes are small (radius ≤ 0.15·h1), so refined regions stay readable",
    )
    line_width: FloatProperty(
        name="Line Width",
        default=0.0,
        min=0.0,
        precision=5,
        description="Width of the curves in local units (0: 1/500 of the domain)",
    )
    # ---- glyphs
    glyph_scale: FloatProperty(name="Glyph Scale", default=1.0, min=0.0, description="Half-axes are Scale·0.5·h_i")
    glyph_resolution: IntProperty(name="Resolution", default=32, min=3, max=512)
    glyph_density: IntProperty(name="Every n-th Point", default=1, min=1)
    glyph_line_width: FloatProperty(
        name="Glyph Line Width", default=0.0, min=0.0, precision=5, description="0: automatic"
    )
    # ---- last run (read-only in the UI)
    last_source: StringProperty(name="Source")
    last_lines: IntProperty(name="Lines")
    last_points: IntProperty(name="Points")
    last_time: FloatProperty(name="Engine Time", unit="TIME_ABSOLUTE", precision=3)
    last_total_time: FloatProperty(name="Total Time", unit="TIME_ABSOLUTE", precision=3)
    last_spacing: FloatProperty(name="Spacing Median", precision=3, default=-1.0)
    last_spacing_band: FloatProperty(name="Spacing in Unit Band", precision=3, default=-1.0, subtype="FACTOR")
    last_band_slow_growth: FloatProperty(
        name="In Band Where Sizes Grow Slowly",
        precision=3,
        default=-1.0,
        subtype="FACTOR",
        description="Spacing in the unit band where the metric's sizes grow by at most 1.3 per metric unit (-1: none)",
    )
    last_slow_growth_share: FloatProperty(
        name="Samples Where Sizes Grow Slowly",
        precision=3,
        default=-1.0,
        subtype="FACTOR",
        description="Share of the spacing samples where the metric's sizes grow by at most 1.3 per metric unit",
    )
    last_coverage_major: FloatProperty(name="Coverage Major", precision=3, default=-1.0, subtype="FACTOR")
    last_coverage_minor: FloatProperty(name="Coverage Minor", precision=3, default=-1.0, subtype="FACTOR")
    last_message: StringProperty(name="Message")


def settings(context):
    """The scene's Metric settings."""
    return context.scene.metric_pseudomesh


def register_properties():
    bpy.types.Scene.metric_pseudomesh = PointerProperty(type=MetricPseudoMeshSettings)


def unregister_properties():
    if hasattr(bpy.types.Scene, "metric_pseudomesh"):
        del bpy.types.Scene.metric_pseudomesh


CLASSES = [MetricPseudoMeshSettings]
