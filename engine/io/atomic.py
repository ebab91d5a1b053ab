"""Atomic output: every file the engine writes appears whole or not at all."""

import os
import tempfile

from ..errors import EngineError


def _umask():
    """The process's file-creation mask (read without changing it for long)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomic(path, write):
    """Call ``write(fileobj)`` on a temporary file next to ``path``, then rename it into place.

    Nothing is left behind if ``write`` raises; the error names the path if it is unwritable.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise EngineError(f"{path}: cannot write output: directory {directory} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.splitext(path)[1], dir=directory)
    except OSError as exc:
        raise EngineError(f"{path}: cannot write output ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a new file gets the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp) if os.path.exists(tmp) else None
        raise EngineError(f"{path}: cannot write output ({exc.strerror or exc})") from None
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
