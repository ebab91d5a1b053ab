import sys

try:
    from .cli import main

    code = main()
except KeyboardInterrupt:  # Ctrl-C while the engine (numba, numpy) is still importing
    from .cli import interrupted

    code = interrupted()
sys.exit(code)
