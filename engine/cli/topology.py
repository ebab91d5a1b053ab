"""``python -m engine topology SOURCE -o OUT.npz``: degenerate points, separatrices, degenerate
curves and isotropic regions of a metric; a JSON summary on stdout."""

import json

from .outputs import check_outputs
from .source_options import add_source_arguments, field_from_args, source_inputs

HELP = "degenerate points, separatrices, degenerate curves and isotropic regions (.npz)"
FORMATS = (".npz",)


def add_arguments(parser):
    from ..topology import DEFAULT_CANCEL_DISTANCE, DEFAULT_CELLS_PER_SIZE, DEFAULT_MIN_ANISOTROPY, DEFAULT_UNSTABLE_TOL

    add_source_arguments(parser)
    parser.add_argument("-o", "--output", required=True, metavar="OUT.npz", help="output .npz file")
    parser.add_argument(
        "--min-anisotropy",
        type=float,
        default=DEFAULT_MIN_ANISOTROPY,
        metavar="TAU",
        help=f"isotropic where (l1-l2)/(l1+l2) < TAU (default {DEFAULT_MIN_ANISOTROPY:g})",
    )
    parser.add_argument(
        "--unstable-tol",
        type=float,
        default=DEFAULT_UNSTABLE_TOL,
        metavar="T",
        help=f"flag degenerate points with |normalised delta| < T unstable (default {DEFAULT_UNSTABLE_TOL:g})",
    )
    parser.add_argument(
        "--cancel-distance",
        type=float,
        default=DEFAULT_CANCEL_DISTANCE,
        metavar="D",
        help="wedge/trisector pairs closer than D metric units cancel: not seeded "
        f"(degenerate_partner; default {DEFAULT_CANCEL_DISTANCE:g}, 0 = none, as the paper)",
    )
    parser.add_argument(
        "--cells-per-size",
        type=float,
        default=DEFAULT_CELLS_PER_SIZE,
        metavar="K",
        help="background cells per local size, analytic metrics (default %(default)s)",
    )
    parser.add_argument(
        "--max-cells",
        type=float,
        default=None,
        metavar="N",
        help="refuse metrics asking for more unit cells (integral of sqrt(det M)) than N (default: as for trace)",
    )


def run(args):
    """Compute the topology of SOURCE and write it; prints a JSON summary on stdout."""
    from ..fields import GridField, P1Field
    from ..placement import check_cells, limit_value
    from ..topology import compute_topology, save_topology

    check_outputs([args.output], FORMATS, source_inputs(args))
    max_cells = limit_value("max_cells", getattr(args, "max_cells", None))
    field = field_from_args(args)
    if not isinstance(field, (P1Field, GridField)):
        check_cells(field, max_cells)  # analytic fields: the background is graded by the sizes
    topo = compute_topology(
        field,
        min_anisotropy=args.min_anisotropy,
        unstable_tol=args.unstable_tol,
        cells_per_size=args.cells_per_size,
        cancel_distance=args.cancel_distance,
    )
    params = {
        "min_anisotropy": args.min_anisotropy,
        "unstable_tol": args.unstable_tol,
        "cells_per_size": args.cells_per_size,
        "cancel_distance": args.cancel_distance,
    }
    meta = save_topology(args.output, topo, field, params)
    out = dict(meta["counts"])
    out["timings"] = {k: round(v, 4) for k, v in meta["timings"].items()}
    out["messages"] = meta["messages"]
    out["output"] = str(args.output)
    print(json.dumps(out, indent=1))
    return 0
