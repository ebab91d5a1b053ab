"""The environment a benchmark gives the fresh processes it times (the CLI, a reader, a child).

A user's installed package has its bytecode (``__pycache__``): pip, Blender's extension install
and a first run write it. A shell or CI that exports ``PYTHONDONTWRITEBYTECODE`` (this project's
VMs do) makes every fresh process compile the engine's and numba's sources again, 0.2-0.4 s
that no user pays; a timed process therefore runs without it (its first, untimed run writes
the bytecode).
"""

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fresh_process_env(**overrides):
    """``os.environ`` with the project on ``PYTHONPATH``, bytecode caching on, plus ``overrides``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.update({k: str(v) for k, v in overrides.items()})
    return env
