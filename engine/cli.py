"""Command line: ``python -m engine {list,trace,stats,info,convert,topology,surfaces,report} ...``.

Every :class:`engine.errors.EngineError` becomes ``error: <message>`` on stderr and exit code 2,
with no output file left behind. Subcommands live with their idea: each module contributes
``add_<cmd>_arguments(parser)`` and ``cmd_<cmd>(args) -> int``; this file only wires them.
"""

import argparse
import importlib
import sys

from .errors import EngineError

# command -> (module, help). The module provides add_<cmd>_arguments and cmd_<cmd>.
COMMANDS = {
    "list": ("engine.sources", "list the built-in analytic metrics"),
    "trace": ("engine.placement", "trace the pseudo-mesh of a metric and write it (.npz .vtk .svg .png)"),
    "stats": ("engine.quality", "quality of a pseudo-mesh: spacing, coverage, alignment, fragmentation (JSON)"),
    "info": ("engine.sources", "list the fields a metric/solution file holds, with ranges"),
    "convert": (
        "engine.sources",
        "read a metric source, apply operations, write it (.mesh/.sol, .vtu) without tracing",
    ),
    "topology": ("engine.topology", "degenerate points, separatrices, degenerate curves and isotropic regions (.npz)"),
    "surfaces": ("engine.surfaces", "3-D tensor surfaces of a 3x3 metric (.npz)"),
    "report": ("engine.report", "one-page visual report of a pseudo-mesh: maps, histograms, numbers (.png .html)"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"error: {message}\n")


def build_parser(only=None):
    """The argparse parser with every subcommand whose module is importable.

    ``only``: just that subcommand's module is imported and its options added (the others are
    listed by name and help): a command imports what it needs, not every command's kernels.
    """
    parser = _Parser(
        prog="python -m engine", description="Metric Pseudo-Mesh engine: see metric tensors as pseudo-meshes."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module_name, help_text) in COMMANDS.items():
        if only is not None and name != only:
            sub.add_parser(name, help=help_text, description=help_text)
            continue
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        add = getattr(module, f"add_{name}_arguments", None)
        run = getattr(module, f"cmd_{name}", None)
        if add is None or run is None:
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        add(p)
        p.set_defaults(_run=run)
    return parser


def interrupted():
    """Ctrl-C: one line on stderr, exit code 130 (128 + SIGINT), no traceback. A second Ctrl-C
    while this runs is ignored."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        sys.stderr.write("interrupted\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    return 130


def main(argv=None):
    """Entry point; returns the process exit code (0 ok, 2 bad input, 130 interrupted).

    Ctrl-C anywhere (importing the engine, reading, tracing, writing) is a clean "interrupted":
    outputs are written atomically, so nothing half-written is left behind.
    """
    try:
        words = sys.argv[1:] if argv is None else list(argv)
        # the command is the first word (the top-level parser has no options but -h)
        only = words[0] if words and words[0] in COMMANDS else None
        parser = build_parser(only)
        args = parser.parse_args(argv)
        return int(args._run(args) or 0)
    except EngineError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return interrupted()


if __name__ == "__main__":
    sys.exit(main())
