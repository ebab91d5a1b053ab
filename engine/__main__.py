"""``python -m engine``: the command line (:func:`engine.cli.main`), ended by
:func:`engine.cli.quick_exit` (no interpreter teardown)."""

import os
import sys

try:
    from .cli import main, watch_interrupts  # engine.cli imports neither numpy nor numba

    watch_interrupts()
    code = main()
except KeyboardInterrupt:  # Ctrl-C while the engine (numba, numpy) is still importing
    from .cli import interrupted

    code = interrupted()
except Exception as exc:  # the same, wrapped by the code it landed in (engine.cli.caused_by_interrupt)
    from .cli import caused_by_interrupt, interrupted

    if not caused_by_interrupt(exc):
        raise
    code = interrupted()
if code == 130:
    # Ctrl-C, handled ("interrupted" is on stderr, nothing was left behind). A KeyboardInterrupt
    # that ends a string exec() (numba builds functions that way while it imports) sets CPython's
    # "unhandled KeyboardInterrupt" flag even though it was caught, and under `python -m` a normal
    # exit then kills the process by SIGINT (status -2, not 130): leave without that exit path.
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(130)
from .cli import quick_exit  # noqa: E402  (imported by now: main came from it)

quick_exit(code)
