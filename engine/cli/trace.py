"""``python -m engine trace SOURCE -o OUT``: trace the pseudo-mesh of a metric and write it."""

import sys
import time

from .outputs import check_outputs
from .source_options import add_source_arguments, field_from_args, source_inputs

HELP = "trace the pseudo-mesh of a metric and write it (.npz .vtk .svg .png)"
FORMATS = (".npz", ".vtk", ".svg", ".png")


def add_arguments(parser):
    from ..placement import ISOTROPIC_MODES, LIMITS, PRESETS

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
        help="'paper': d_p=1/sqrt2, d_s=sqrt2 as in the paper (lines about sqrt2 apart)",
    )
    g.add_argument("--seed", type=int, default=None, help="random seed, 0 .. 2^63-1 (default 0)")
    g.add_argument("--theta-p", type=float, default=None, metavar="DEG", help="proximity cone half-angle (default 20)")
    g.add_argument("--dp", type=float, default=None, metavar="X", help="proximity distance d_p (default 0.75)")
    g.add_argument("--ds", type=float, default=None, metavar="X", help="seed distance d_s (default 1)")
    g.add_argument(
        "--d-accept",
        type=float,
        default=None,
        metavar="X",
        help="seeds nearer than this to a same-family line are dropped (default 0.8)",
    )
    g.add_argument(
        "--min-anisotropy",
        type=float,
        default=None,
        metavar="TAU",
        help="stop where (l1-l2)/(l1+l2) < TAU (default 1e-3)",
    )
    g.add_argument("--max-step", type=float, default=None, help="largest step, metric (default 0.25)")
    g.add_argument("--max-length", type=float, default=None, help="largest half-line, metric (default 1e4)")
    g.add_argument("--min-line-length", type=float, default=None, help="drop shorter lines (default 0.5)")
    g.add_argument("--no-midgap", action="store_true", help="do not centre seeds in narrow gaps")
    g.add_argument("--no-separatrices", action="store_true", help="do not seed from degenerate points")
    g.add_argument(
        "--cancel-distance",
        type=float,
        default=None,
        metavar="X",
        help="do not seed wedge/trisector pairs closer than X metric units (default 1; "
        "0 seeds every degenerate point, as the paper)",
    )
    g.add_argument(
        "--isotropic",
        choices=ISOTROPIC_MODES,
        default=None,
        help="isotropic regions: 'fill' (lines follow a cross field there; the default) or 'blank' "
        "(lines stop, as in the paper; the default of --preset paper)",
    )
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--max-cells",
        type=float,
        default=None,
        metavar="N",
        help=f"refuse metrics asking for more unit cells (integral of sqrt(det M)) than N, before tracing "
        f"(default {LIMITS['max_cells']:g}, about a minute)",
    )


def params_from_args(args):
    """Tracing parameters from parsed CLI arguments (None = default)."""
    return dict(
        seed=args.seed,
        theta_p=args.theta_p,
        d_p=args.dp,
        d_s=args.ds,
        d_accept=args.d_accept,
        min_anisotropy=args.min_anisotropy,
        max_step=args.max_step,
        max_length=args.max_length,
        min_line_length=args.min_line_length,
        midgap=False if args.no_midgap else None,
        separatrices=False if args.no_separatrices else None,
        cancel_distance=args.cancel_distance,
        isotropic=getattr(args, "isotropic", None),
    )


def run(args):
    from ..placement import DEFAULTS, limit_value, resolve_params, trace

    p = resolve_params(args.preset, **params_from_args(args))  # validate before reading anything heavy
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
