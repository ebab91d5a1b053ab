"""The Metric panel's engine parameters match engine.params (issue 12): same default, same
bounds (an open bound moved inside), same description; every preset and isotropic mode offered."""

import bpy
import pytest
from conftest import engine_module

BACKED = ["theta_p", "d_p", "d_s", "seed", "min_anisotropy"]


def _rna(name):
    return bpy.types.Scene.bl_rna.properties["metric_pseudomesh"].fixed_type.properties[name]


@pytest.mark.parametrize("name", BACKED)
def test_property_has_the_param_default_range_and_description(addon, name):
    params = engine_module("params")
    spec = params.TRACE_PARAMS[name]
    prop = _rna(name)
    assert prop.default == pytest.approx(spec.default, rel=1e-6)  # float32 storage
    if spec.ui_min() is not None:
        assert prop.hard_min == pytest.approx(spec.ui_min(), rel=1e-6)
    if spec.ui_max() is not None:
        assert prop.hard_max == pytest.approx(min(spec.ui_max(), 2**31 - 1), rel=1e-6)
    assert prop.description.lower() == spec.help.lower()
    # the panel's extreme values are values the engine accepts (θ_p = 0 used to be offered)
    for value in (prop.hard_min, min(prop.hard_max, 1e6)):
        if name in ("d_p", "d_s"):
            continue  # bounded by each other too: checked in tests/test_params.py
        params.resolve(**{name: value})


def test_theta_p_zero_is_not_offered(addon, scene):
    s = scene.metric_pseudomesh
    s.theta_p = 0.0
    assert s.theta_p > 0.0


def test_presets_and_isotropic_modes_are_the_engines(addon):
    params = engine_module("params")
    presets = [item.identifier for item in _rna("preset").enum_items]
    assert presets == list(params.PRESETS)
    modes = [item.identifier for item in _rna("isotropic").enum_items]
    assert modes == ["preset", *params.ISOTROPIC_MODES]
