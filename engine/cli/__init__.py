"""Command line: ``python -m engine {list,trace,stats,info,convert,topology,surfaces,report} ...``.

One module per command (``engine/cli/<command>.py``), each with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; :mod:`engine.cli.outputs` is the one check of
output paths (format, folder, not an input), :mod:`engine.cli.source_options` the options that
describe a metric source, :mod:`engine.cli.progress` the progress bar. The engine's modules keep
the library functions; only argument parsing and printing live here.

Every command module is imported here, statically: a broken one fails loudly. A command imports
the engine modules it runs (numba kernels, matplotlib) inside its functions, so that ``trace``
does not pay for importing ``surfaces`` or ``report``.

Every :class:`engine.errors.EngineError` becomes ``error: <message>`` on stderr and exit code 2,
with no output file left behind; Ctrl-C exits with 130 and "interrupted".
"""

import argparse
import sys

from ..errors import EngineError
from . import convert, info, list_metrics, report, stats, surfaces, topology, trace

# command name -> its module (HELP, add_arguments, run); the order of `python -m engine --help`
COMMANDS = {
    "list": list_metrics,
    "trace": trace,
    "stats": stats,
    "info": info,
    "convert": convert,
    "topology": topology,
    "surfaces": surfaces,
    "report": report,
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(2, f"error: {message}\n")


def build_parser(only=None):
    """The argparse parser of every command.

    ``only``: just that command's options are added (the others are listed by name and help): a
    command imports what it needs, not every command's kernels.
    """
    parser = _Parser(
        prog="python -m engine", description="Metric Pseudo-Mesh engine: see metric tensors as pseudo-meshes."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, module in COMMANDS.items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        if only is None or name == only:
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def _ignore_unraisable(unraisable):
    """sys.unraisablehook after Ctrl-C: destructor errors of interrupted objects are dropped."""


def interrupted():
    """Ctrl-C: one line on stderr, exit code 130 (128 + SIGINT), no traceback. A second Ctrl-C
    while this runs is ignored."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The interrupt may have landed inside a constructor (llvmlite's ObjectRef while numba loads
    # a cached kernel): when the traceback is freed, the half-built object's __del__ fails and
    # Python would print "Exception ignored in ... Traceback" after our one line. Nothing the
    # user can act on; the process is ending.
    sys.unraisablehook = _ignore_unraisable
    try:
        sys.stderr.write("interrupted\n")
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    return 130


_INTERRUPTS = []  # the Ctrl-Cs this process received, once :func:`watch_interrupts` is on


def watch_interrupts():
    """For the process's own entry points (``python -m engine``, the console script): remember
    every Ctrl-C, so that an error it causes counts as the interrupt even where the code it lands
    in loses it. numpy's C ``import_array`` (numba's ``_helperlib`` while numba imports) prints
    the KeyboardInterrupt with ``sys.excepthook`` and raises a bare ImportError ("numpy._core.
    multiarray failed to import"), chained to nothing: the hook here records the interrupt
    instead of printing its traceback, and :func:`caused_by_interrupt` sees it."""
    import signal

    def on_sigint(signum, frame):
        _INTERRUPTS.append(signum)
        raise KeyboardInterrupt

    def excepthook(kind, value, tb, original=sys.excepthook):
        if isinstance(kind, type) and issubclass(kind, KeyboardInterrupt):
            _INTERRUPTS.append(value)
            return
        original(kind, value, tb)

    try:
        signal.signal(signal.SIGINT, on_sigint)
    except ValueError:  # not the main thread: Python delivers signals to the main one only
        pass
    sys.excepthook = excepthook


def caused_by_interrupt(exc):
    """Whether a Ctrl-C is behind ``exc``: one was received (:func:`watch_interrupts`), or a
    KeyboardInterrupt is somewhere in its chain of causes and contexts. Code the interrupt
    lands in may wrap it: CPython turns it into a RuntimeError inside a class body's
    ``__set_name__`` (numpy importing ``platform``), into an ImportError while an extension
    module initialises (numba's ``_helperlib``), and numba into a SystemError when it lands
    while a kernel's wrapper boxes the arrays it returns (the wrapper calls back into Python for
    numpy's ndarray type)."""
    if _INTERRUPTS:
        return True
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def quick_exit(code):
    """End the process with ``code`` without the interpreter's teardown (``os._exit``), after
    what a normal exit does that matters: the ``atexit`` handlers (temporary files, coverage)
    and flushing stdout and stderr. Never returns; only for the process's own entry points.

    Tearing down a process that has loaded numba and LLVM (clearing every module, collecting
    the dispatchers, the JIT's destructors) took 0.2-0.35 s on this project's VMs, a fifth of a
    CLI trace's time outside the engine; nothing in it is needed once the outputs are written
    and closed."""
    import atexit
    import os

    atexit._run_exitfuncs()  # CPython's own exit runs them; os._exit would not
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (``| head``): nothing more to say
            pass
    os._exit(code)


def console_main():
    """The ``metric-pseudomesh`` console script (pyproject.toml): :func:`main`, then
    :func:`quick_exit`, as ``python -m engine``."""
    watch_interrupts()
    quick_exit(main())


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
    except Exception as exc:
        if caused_by_interrupt(exc):
            return interrupted()
        raise


if __name__ == "__main__":
    sys.exit(main())
