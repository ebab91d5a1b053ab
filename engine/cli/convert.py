"""``python -m engine convert SOURCE OUT``: read a metric source, apply operations, write the metric."""

from ..errors import SourceError
from .outputs import check_outputs
from .source_options import add_source_arguments, options_from_args, source_inputs

HELP = "read a metric source, apply operations, write it (.mesh/.sol, .vtu) without tracing"


def add_arguments(parser):
    add_source_arguments(parser)
    parser.add_argument(
        "output",
        metavar="OUT",
        help="OUT.mesh (writes OUT.mesh and OUT.sol with the metric), OUT.sol (the metric only), their "
        "binary forms OUT.meshb (+ OUT.solb) and OUT.solb, or OUT.vtu",
    )


def run(args):
    from ..fields import ANALYTIC
    from ..sources import METRIC_FORMATS, load_source, output_files, write_metric

    if args.source in ANALYTIC:
        raise SourceError(f"{args.source} is a built-in analytic metric; convert reads files")
    check_outputs([args.output], METRIC_FORMATS, source_inputs(args), written=output_files(args.output))
    o = options_from_args(args)
    sol = o.pop("sol")
    ms = load_source(args.source, sol=sol, **o)
    written = write_metric(ms, args.output, getattr(args, "size_scale", 1.0))
    for n in ms.notes:
        print(f"note: {n}")
    print("wrote " + ", ".join(written))
    return 0
