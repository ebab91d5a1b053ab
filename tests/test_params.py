"""engine.params (issue 12): every tracing default, range and help text once; the command line,
the validation and the Blender panel read them from there."""

import ast
from pathlib import Path

import pytest

from engine import params
from engine.errors import ParameterError
from engine.params import DEFAULTS, PRESETS, TRACE_PARAMS, resolve

ROOT = Path(__file__).resolve().parents[1]
# d_s and d_accept are bounded by d_p and d_s too: test_cross_checks
RANGED = [
    name
    for name, p in TRACE_PARAMS.items()
    if p.kind in ("float", "int") and (p.lo, p.hi) != (None, None) and name not in ("d_s", "d_accept")
]


def test_every_default_and_preset_is_valid():
    for preset in PRESETS:
        p = resolve(preset)
        assert set(DEFAULTS) <= set(p)
    assert set(DEFAULTS) == set(TRACE_PARAMS)
    for preset in PRESETS.values():
        assert set(preset) <= set(DEFAULTS)
    assert set(params.PRESET_HELP) == set(PRESETS)


@pytest.mark.parametrize("name", RANGED)
def test_validation_uses_the_table_ranges(name):
    spec = TRACE_PARAMS[name]
    for bound, is_open, sign in ((spec.lo, spec.lo_open, -1), (spec.hi, spec.hi_open, +1)):
        if bound is None or bound == params.SEED_MAX:
            continue
        outside = bound + sign * max(abs(bound), 1.0) * 1e-3
        if spec.kind == "int":
            outside = int(bound) + sign
        with pytest.raises(ParameterError, match=name):
            resolve(**{name: outside})
        if is_open:
            with pytest.raises(ParameterError, match=name):
                resolve(**{name: bound})
        else:
            resolve(**{name: bound})
    # the panel's bounds (inclusive, an open bound moved inside) are accepted
    for ui in (spec.ui_min(), spec.ui_max()):
        if ui is not None and ui != params.SEED_MAX:
            resolve(**{name: ui})


def test_cross_checks():
    with pytest.raises(ParameterError, match="d_p must be smaller than d_s"):
        resolve(d_p=1.2, d_s=1.0)
    with pytest.raises(ParameterError, match="d_accept must lie in"):
        resolve(d_accept=0.5)
    resolve(d_accept=DEFAULTS["d_p"])
    resolve(d_accept=DEFAULTS["d_s"])
    with pytest.raises(ParameterError, match="d_accept must lie in"):
        resolve(d_p=0.9, d_accept=0.8)  # a d_accept the caller chose is checked, never moved


def test_d_accept_follows_distances():
    """Only d_p / d_s given (the panel, --dp / --ds): the default d_accept moves into [d_p, d_s]."""
    assert resolve()["d_accept"] == DEFAULTS["d_accept"]
    assert resolve(d_p=0.9)["d_accept"] == 0.9
    assert resolve(d_p=0.3, d_s=0.5)["d_accept"] == 0.5
    assert resolve(d_p=0.6, d_s=1.3)["d_accept"] == DEFAULTS["d_accept"]
    assert resolve(preset="paper", d_p=0.6, d_s=1.3)["d_accept"] == pytest.approx(2**-0.5)


def test_theta_p_zero_is_refused_and_the_panel_cannot_offer_it():
    spec = TRACE_PARAMS["theta_p"]
    with pytest.raises(ParameterError, match=r"theta_p must be in \(0, 90\) degrees"):
        resolve(theta_p=0.0)
    assert 0.0 < spec.ui_min() < spec.ui_max() < 90.0


def test_cli_options_come_from_the_table():
    from engine.cli import build_parser

    parser = build_parser("trace")
    trace = parser._subparsers._group_actions[0].choices["trace"]
    actions = {a.option_strings[0]: a for a in trace._actions if a.option_strings}
    for spec in TRACE_PARAMS.values():
        if spec.cli is None:
            continue
        action = actions[spec.cli]
        if spec.kind == "bool":
            assert action.help == spec.flag_help
            continue
        assert action.default is None  # None: the default or the preset's, resolved by engine.params
        assert action.help == spec.cli_help()
        assert f"(default {params._shown(spec.default)})" in action.help
        if spec.kind == "choice":
            assert tuple(action.choices) == spec.choices
    assert sorted(actions["--preset"].choices) == sorted(PRESETS)


def test_topology_defaults_agree_with_the_trace_defaults():
    from engine import topology

    assert topology.DEFAULT_MIN_ANISOTROPY == DEFAULTS["min_anisotropy"]
    assert topology.DEFAULT_CANCEL_DISTANCE == DEFAULTS["cancel_distance"]


def _props_class_body():
    tree = ast.parse((ROOT / "addon" / "props.py").read_text())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "MetricPseudoMeshSettings")
    return {n.target.id: n.annotation for n in cls.body if isinstance(n, ast.AnnAssign)}


def test_panel_properties_named_after_a_param_are_built_from_it():
    """bpy-free: every property of the Metric settings named after a tracing parameter is made by
    ``engine_param(name, ...)`` (default, bounds, description from engine.params); the values
    themselves are checked on real bpy in tests/addon/test_props_params.py."""
    props = _props_class_body()
    backed = [name for name in props if name in TRACE_PARAMS and name not in ("isotropic",)]
    assert {"theta_p", "d_p", "d_s", "seed", "min_anisotropy"} <= set(backed)
    for name in backed:
        call = props[name]
        assert isinstance(call, ast.Call) and getattr(call.func, "id", None) == "engine_param", name
        assert ast.literal_eval(call.args[0]) == name
        keywords = {k.arg for k in call.keywords}
        assert not keywords & {"default", "min", "max", "description"}, (name, keywords)
