"""``python -m engine trace SOURCE -o OUT``: trace the pseudo-mesh of a metric and write it."""

import sys
import time

from ..params import DEFAULTS, LIMITS, PRESET_HELP, PRESETS, TRACE_PARAMS, resolve
from .outputs import check_outputs
from .source_options import add_source_arguments, field_from_args, source_inputs

HELP = "trace the pseudo-mesh of a metric and write it (.npz .vtk .svg .png)"
FORMATS = (".npz", ".vtk", ".svg", ".png")


def add_arguments(parser):
    add_source_arguments(parser)
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help="output file: .npz (arrays), .vtk (ParaView), .svg or .png (quick look)",
    )
    g = parser.add_argument_group("tracing (metric units unless noted)")
    g.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="default",
        help="; ".join(f"'{name}': {text}" for name, text in PRESET_HELP.items() if name != "default"),
    )
    for spec in TRACE_PARAMS.values():
        if spec.cli is None:
            continue
        if spec.kind == "bool":  # a flag that turns a default-on parameter off
            g.add_argument(spec.cli, action="store_true", help=spec.flag_help)
        elif spec.kind == "choice":
            g.add_argument(spec.cli, choices=spec.choices, default=None, help=spec.cli_help())
        else:
            kind = int if spec.kind == "int" else float
            g.add_argument(spec.cli, type=kind, default=None, metavar=spec.metavar, help=spec.cli_help())
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--max-cells",
        type=float,
        default=None,
        metavar="N",
        help=f"refuse metrics asking for more unit cells (integral of sqrt(det M)) than N, before tracing "
        f"(default {LIMITS['max_cells']:g}, about a minute)",
    )


def _dest(spec):
    return spec.cli.lstrip("-").replace("-", "_")


def params_from_args(args):
    """Tracing parameters from parsed CLI arguments (None = default, or the preset's)."""
    out = {}
    for name, spec in TRACE_PARAMS.items():
        if spec.cli is None:
            continue
        value = getattr(args, _dest(spec), None)
        out[name] = (False if value else None) if spec.kind == "bool" else value
    return out


def run(args):
    from ..placement import limit_value, trace

    p = resolve(args.preset, **params_from_args(args))  # validate before reading anything heavy
    out = args.output
    check_outputs([out], FORMATS, source_inputs(args))
    max_cells = limit_value("max_cells", getattr(args, "max_cells", None))
    field = field_from_args(args)
    from .progress import ProgressBar

    bar = None if args.quiet else ProgressBar("trace")
    t0 = time.perf_counter()
    try:
        pm = trace(
            field,
            progress=bar,
            preset=args.preset,
            max_cells=max_cells,
            **{k: v for k, v in p.items() if k in DEFAULTS},
        )
    finally:
        if bar is not None:
            bar.close()
    from ..output import write_pseudomesh

    write_pseudomesh(pm, out)
    for m in pm.messages:
        print(f"note: {m}", file=sys.stderr)
    print(f"{out}: {pm.n_lines} lines, {pm.n_points} points in {time.perf_counter() - t0:.2f} s", file=sys.stderr)
    return 0
