"""Every tracing parameter once: its default, its valid range, its help text; the presets; the
limits on a run's work.

:data:`TRACE_PARAMS` is the one table. :func:`engine.placement.trace` takes its names as keywords
(:data:`DEFAULTS` are its defaults), :func:`validate` checks a set of values against its ranges,
``python -m engine trace`` (:mod:`engine.cli.trace`) makes its options from it (option name,
metavar, help and default), and the Blender panel (``addon/props.py``) takes its properties'
defaults, bounds and descriptions from it: they cannot disagree (``tests/test_params.py``).

Ranges: ``lo``/``hi`` bound a value, excluded when ``lo_open``/``hi_open``; a panel (whose bounds
are inclusive) uses :meth:`Param.ui_min`/:meth:`Param.ui_max`, an open bound moved inside by
``ui_step``. Pure Python: importing this module imports no numba.
"""

import math
from dataclasses import dataclass

SEED_MAX = 2**63 - 1  # seeds are 0 .. 2^63 - 1 (one int64 kernel specialisation)
ISOTROPIC_MODES = ("fill", "blank")


@dataclass(frozen=True)
class Param:
    """One tracing parameter (see the module docstring)."""

    name: str
    default: object
    help: str  # what it is, with its unit; the CLI adds "(default X)"
    kind: str = "float"  # float, int, bool, choice
    lo: float = None
    hi: float = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""  # appended to the range in error messages ("degrees", "metric units")
    ui_step: float = 0.0  # how far inside an open bound the panel's bound is
    choices: tuple = ()
    cli: str = None  # command-line option (None: not on the command line)
    metavar: str = None
    flag_help: str = None  # bool parameters: the help of the CLI flag that turns them off

    def __post_init__(self):
        if (self.lo_open or self.hi_open) and not self.ui_step > 0:
            raise ValueError(f"{self.name}: an open bound needs a ui_step > 0")

    def range_text(self):
        """The valid range as in the error messages: "in (0, 90)", "> 0", ">= 2"."""
        if self.lo is not None and self.hi is not None:
            return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.hi is not None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return ""

    def contains(self, v):
        if self.lo is not None and not (v > self.lo if self.lo_open else v >= self.lo):
            return False
        if self.hi is not None and not (v < self.hi if self.hi_open else v <= self.hi):
            return False
        return True

    def ui_min(self):
        if self.lo is None:
            return None
        return self.lo + self.ui_step if self.lo_open else self.lo

    def ui_max(self):
        if self.hi is None:
            return None
        return self.hi - self.ui_step if self.hi_open else self.hi

    def cli_help(self):
        """The help of the command-line option: the help text and the default."""
        return f"{self.help} (default {_shown(self.default)})"


def _shown(v):
    return f"{v:g}" if isinstance(v, float) else str(v)


_P = Param
TRACE_PARAMS = {
    p.name: p
    for p in (
        _P(
            "seed",
            0,
            "random seed, 0 .. 2^63-1: the same seed gives the same pseudo-mesh",
            "int",
            0,
            SEED_MAX,
            cli="--seed",
        ),
        _P(
            "theta_p",
            20.0,
            "proximity cone half-angle about the normal, degrees",
            lo=0.0,
            hi=90.0,
            lo_open=True,
            hi_open=True,
            unit="degrees",
            ui_step=0.1,
            cli="--theta-p",
            metavar="DEG",
        ),
        _P(
            "d_p",
            0.73,
            "proximity distance: a line stops nearer than this to a line of its family, metric units",
            lo=0.0,
            lo_open=True,
            unit="(metric units)",
            ui_step=1e-3,
            cli="--dp",
            metavar="X",
        ),
        _P(
            "d_s",
            1.0,
            "seed distance from a line, metric units, larger than d_p",
            lo=0.0,
            lo_open=True,
            ui_step=1e-3,
            cli="--ds",
            metavar="X",
        ),
        _P(
            "d_accept",
            0.75,
            "seeds nearer than this to a same-family line are dropped, metric units, in [d_p, d_s] "
            "(with midgap every gap wider than 2 d_accept gets a line; moved into [d_p, d_s] when only "
            "those are given)",
            lo=0.0,
            lo_open=True,
            ui_step=1e-3,
            cli="--d-accept",
            metavar="X",
        ),
        _P(
            "midgap",
            True,
            "move seeds to the middle of gaps narrower than two units",
            "bool",
            cli="--no-midgap",
            flag_help="do not centre seeds in narrow gaps",
        ),
        _P(
            "min_anisotropy",
            1e-3,
            "lines stop where the anisotropy (l1-l2)/(l1+l2) is below this",
            lo=0.0,
            hi=1.0,
            hi_open=True,
            ui_step=0.01,
            cli="--min-anisotropy",
            metavar="TAU",
        ),
        _P(
            "max_step",
            0.25,
            "largest integration step, metric units",
            lo=0.0,
            hi=1.0,
            lo_open=True,
            unit="metric units",
            ui_step=1e-3,
            cli="--max-step",
        ),
        _P(
            "rk_tol",
            1e-3,
            "RK error tolerance relative to the local size",
            lo=0.0,
            hi=1.0,
            lo_open=True,
            hi_open=True,
            ui_step=1e-6,
        ),
        _P(
            "max_length", 1e4, "largest half-line, metric units", lo=0.0, lo_open=True, ui_step=1e-3, cli="--max-length"
        ),
        _P("max_points", 20000, "most points of a half-line", "int", lo=2),
        _P(
            "turn_angle",
            30.0,
            "the tangent may not turn more than this within one step, degrees",
            lo=0.0,
            hi=90.0,
            lo_open=True,
            hi_open=True,
            unit="degrees",
            ui_step=0.1,
        ),
        _P(
            "parallel_angle",
            45.0,
            "same-family segments at a larger angle are not neighbours, degrees",
            lo=0.0,
            hi=90.0,
            lo_open=True,
            unit="degrees",
            ui_step=0.1,
        ),
        _P("self_exclusion", 2.0, "own-line points nearer than this along the line are not neighbours", lo=0.0),
        _P("seed_stride", 1.0, "metric arc between seed candidates along a line", lo=0.0, lo_open=True, ui_step=1e-3),
        _P("min_line_length", 0.5, "drop shorter lines, metric units", lo=0.0, cli="--min-line-length"),
        _P(
            "min_boundary_line_length",
            0.0,
            "drop shorter lines with an end on the domain boundary, metric units (1 removes the stubs "
            "probes leave in the corner wedges of grid-like lines, but also short lines at walls)",
            lo=0.0,
            unit="(metric units)",
            ui_step=1e-3,
            cli="--min-boundary-line-length",
            metavar="X",
        ),
        _P(
            "probe_spacing",
            0.7,
            "metric spacing of the saturation probes",
            lo=0.05,
            hi=1.0,
            unit="metric units",
        ),
        _P(
            "probe_cover",
            0.72,
            "a saturation probe seeds no line where a line of its family is nearer than this, metric "
            "units (below d_accept: every gap a seed could fill is probed; the paper's rule is 1)",
            lo=0.0,
            lo_open=True,
            unit="(metric units)",
            ui_step=1e-3,
            cli="--probe-cover",
            metavar="X",
        ),
        _P("max_probe_rounds", 12, "rounds of saturation probes", "int"),
        _P(
            "proximity_tolerance",
            1.0,
            "metric arc a line may stay too close before it stops (paper: 0)",
            lo=0.0,
            unit="(metric units)",
            ui_step=1e-3,
            cli="--proximity-tolerance",
            metavar="X",
        ),
        _P(
            "proximity_floor",
            0.5,
            "a line nearer than this to a line of its family stops at once, whatever the proximity "
            "tolerance, metric units (d_p or more: no tolerance)",
            lo=0.0,
            unit="(metric units)",
            ui_step=1e-3,
            cli="--proximity-floor",
            metavar="X",
        ),
        _P(
            "separatrices",
            True,
            "seed from the degenerate points (engine.topology)",
            "bool",
            cli="--no-separatrices",
            flag_help="do not seed from degenerate points",
        ),
        _P(
            "cancel_distance",
            1.0,
            "do not seed wedge/trisector pairs closer than X metric units (0 seeds every degenerate point, "
            "as the paper)",
            lo=0.0,
            cli="--cancel-distance",
            metavar="X",
        ),
        _P(
            "isotropic",
            "fill",
            "isotropic regions: 'fill' (lines follow a cross field there) or 'blank' (lines stop, as in the "
            "paper; the default of --preset paper)",
            "choice",
            choices=ISOTROPIC_MODES,
            cli="--isotropic",
        ),
    )
}
DEFAULTS = {name: p.default for name, p in TRACE_PARAMS.items()}

PRESETS = {
    "default": {},
    # the paper's values: seeds at √2, proximity at 1/√2 (lines about √2 apart), no mid-gap
    "paper": dict(
        d_p=1.0 / math.sqrt(2.0),
        d_s=math.sqrt(2.0),
        d_accept=1.0 / math.sqrt(2.0),
        midgap=False,
        min_line_length=0.0,
        probe_cover=1.0,  # lines √2 apart: a gap is probed past 2 units, as the paper's seeds
        proximity_tolerance=0.0,
        cancel_distance=0.0,
        isotropic="blank",
    ),
}
PRESET_HELP = {
    "default": "lines one metric unit apart",
    "paper": "d_p = 1/sqrt2, d_s = sqrt2 as in the paper (lines about sqrt2 apart)",
}

# Bounds on a run's work, decided before the work starts (issue 17); one place for all of them.
# The defaults keep a run to about a minute and under 2 GB on a 2-core laptop (measured on this
# project's VM: tracing 0.2 s per 1000 cells on smooth metrics, up to 1.7 s on the noisy
# Riemann portrait; smoothing 60 million vertex-iterations per second; the image Hessian's six
# Gaussian filter passes 0.2-0.7 billion taps per second each; an image costs about 200 bytes
# per pixel before tracing). Each is raised on the command line by the option named in its
# refusal.
LIMITS = dict(
    max_cells=50_000,  # --max-cells: ∫√det M over the domain (≈ unit cells), × max(1, 0.25 / max_step)
    max_pixels=4_000_000,  # --max-pixels: pixels of an image source, checked from its header
    max_smooth_work=2_000_000_000,  # --max-smooth-work: --smooth iterations × vertices (pixels)
    max_filter_work=3_000_000_000,  # --max-filter-work: pixels × Gaussian taps (2⌈4σ⌉ + 1) per pass
)


def _number(p, name):
    from .errors import ParameterError

    v = p[name]
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {p[name]!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite, got {v!r}")
    return v


def _check_range(p, name):
    from .errors import ParameterError

    spec = TRACE_PARAMS[name]
    v = _number(p, name)
    if spec.kind == "int":
        if not spec.contains(int(v)):
            raise ParameterError(f"{name} must be an integer {spec.range_text()}, got {p[name]!r}")
        return
    if not spec.contains(v):
        unit = f" {spec.unit}" if spec.unit else ""
        raise ParameterError(f"{name} must be {spec.range_text()}{unit}, got {p[name]!r}")


def validate(p):
    """Check the tracing parameters ``p`` (a dict with every name of :data:`TRACE_PARAMS`) against
    the table's ranges and the relations between them (d_p < d_s, d_accept in [d_p, d_s]);
    :class:`engine.errors.ParameterError` names the first bad one. Normalises ``seed`` and
    ``max_probe_rounds`` to int."""
    from .errors import ParameterError

    _check_range(p, "theta_p")
    _check_range(p, "d_p")
    if not _number(p, "d_s") > _number(p, "d_p"):
        raise ParameterError(f"d_p must be smaller than d_s (got d_p = {p['d_p']}, d_s = {p['d_s']})")
    if not _number(p, "d_p") <= _number(p, "d_accept") <= _number(p, "d_s"):
        raise ParameterError(f"d_accept must lie in [d_p, d_s] = [{p['d_p']}, {p['d_s']}], got {p['d_accept']!r}")
    for name, spec in TRACE_PARAMS.items():
        if name in ("seed", "theta_p", "d_p", "d_s", "d_accept") or spec.kind in ("bool", "choice"):
            continue
        if spec.lo is not None or spec.hi is not None:
            _check_range(p, name)
    try:
        p["seed"] = int(p["seed"])
    except (TypeError, ValueError):
        raise ParameterError(f"seed must be an integer, got {p['seed']!r}") from None
    if not TRACE_PARAMS["seed"].contains(p["seed"]):
        raise ParameterError(f"seed must be an integer in 0 .. 2^63 - 1 = {SEED_MAX}, got {p['seed']}")
    p["max_probe_rounds"] = int(p["max_probe_rounds"])
    if p["isotropic"] not in ISOTROPIC_MODES:
        raise ParameterError(f"isotropic must be one of {', '.join(ISOTROPIC_MODES)}, got {p['isotropic']!r}")


def _follow_distances(p):
    """A d_accept nobody chose follows d_p and d_s: moved into [d_p, d_s] (the default 0.75 lies
    there only for the default d_p and d_s; the panel and ``--dp``/``--ds`` set those two alone)."""
    try:
        lo, hi, v = float(p["d_p"]), float(p["d_s"]), float(p["d_accept"])
    except (TypeError, ValueError):
        return  # validate() names the bad value
    if lo < hi:
        p["d_accept"] = min(max(v, lo), hi)


def resolve(preset="default", **params):
    """Defaults, then the preset, then explicit parameters (None: not given); validated. Returns a
    dict with every parameter and ``preset``."""
    from .errors import ParameterError

    if preset not in PRESETS:
        raise ParameterError(f"unknown preset {preset!r}; presets are: {', '.join(PRESETS)}")
    out = dict(DEFAULTS)
    out.update(PRESETS[preset])
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise ParameterError(f"unknown trace parameter(s): {', '.join(sorted(unknown))}")
    out.update({k: v for k, v in params.items() if v is not None})
    if params.get("d_accept") is None and "d_accept" not in PRESETS[preset]:
        _follow_distances(out)
    out["preset"] = preset
    validate(out)
    return out
