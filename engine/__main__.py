"""``python -m engine``: the command line, and a process exit that skips the interpreter's teardown.

Tearing down a process that has loaded numba and LLVM (clearing every module, collecting the
dispatchers, the JIT's destructors) takes 0.2-0.35 s on this project's VMs, a fifth of a CLI
trace's time outside the engine; nothing in it is needed once the outputs are written and closed.
So the process ends with ``os._exit`` after what a normal exit would still do that matters: the
``atexit`` handlers (temporary files, coverage) and flushing stdout and stderr.
"""

import atexit
import os
import sys


def _flush_streams():
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (``| head``): nothing more to say
            pass


try:
    from .cli import main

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
    _flush_streams()
    os._exit(130)
atexit._run_exitfuncs()  # CPython's own exit runs them; os._exit would not
_flush_streams()
os._exit(code)
