"""``python -m engine report OUT.npz SOURCE -o REPORT``: the one-page report of a pseudo-mesh."""

import sys

from . import stats
from .outputs import check_outputs
from .source_options import source_inputs

HELP = "one-page visual report of a pseudo-mesh: maps, histograms, numbers (.png .html)"


def add_arguments(parser):
    stats.add_arguments(parser, measures=False)
    parser.add_argument(
        "-o",
        "--output",
        action="append",
        required=True,
        metavar="REPORT",
        help="report.png or report.html (repeat for both)",
    )


def run(args):
    from ..report import FORMATS, render, write_report

    check_outputs(args.output, FORMATS, [args.pseudomesh] + source_inputs(args))
    pm, field = stats.pseudomesh_and_field(args)
    png, nums, panels, _ = render(pm, field, **stats.measure_options(args))
    for out in args.output:
        write_report(out, png, nums, panels, pm)
        print(f"{out}: report of {pm.n_lines} lines ({len(panels)} panels)", file=sys.stderr)
    return 0
