"""Metric sources: built-in analytic metrics and (issue 3) files, solutions and Hessian metrics.

Contract used by the CLI, the add-on and the figures:

- :func:`add_source_arguments(parser)` adds ``SOURCE`` and the options that shape the metric
  (``--eps``, ``--size-scale``, ...) to an argparse parser;
- :func:`field_from_args(args)` returns a :class:`engine.fields.MetricField`;
- :func:`load_field(source, **options)` does the same from Python.
"""

from .errors import SourceError
from .fields import ANALYTIC, AnalyticField


def add_source_arguments(parser):
    """SOURCE positional and metric-shaping options."""
    parser.add_argument("source", metavar="SOURCE", help="a built-in metric (see `list`) or a file")
    parser.add_argument("--eps", type=float, default=0.01, help="anisotropy of eq12 (default 0.01)")
    parser.add_argument("--size-scale", type=float, default=1.0, metavar="S",
                        help="multiply every target size by S (M/S^2): grows or shrinks the work")


def load_field(source, eps=0.01, size_scale=1.0, **options):
    """A metric field from a built-in name or a file path."""
    if source in ANALYTIC:
        return AnalyticField(source, eps=eps, size_scale=size_scale)
    raise SourceError(f"unknown source {source!r}: not a built-in metric ({', '.join(ANALYTIC)}) nor a readable file")


def field_from_args(args):
    """The field described by parsed CLI arguments (see :func:`add_source_arguments`)."""
    return load_field(args.source, eps=args.eps, size_scale=args.size_scale)


def add_list_arguments(parser):
    pass


def cmd_list(args):
    for name, (_, text) in ANALYTIC.items():
        print(f"{name}\t{text}")
    return 0
