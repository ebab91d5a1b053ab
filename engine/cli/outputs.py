"""The one check of a command's output paths, done before any work (nothing is read or written
when it fails).

An output must have one of the command's formats (its suffix), be in an existing, writable
folder, and not be one of the command's input files (the same path, or the same file through a
link: :func:`engine.io.check_not_inputs`). Each failure is a :class:`ParameterError` (exit code
2) naming the path.
"""

import os

from ..errors import ParameterError


def _alternatives(formats):
    formats = list(formats)
    if len(formats) == 1:
        return formats[0]
    return ", ".join(formats[:-1]) + " or " + formats[-1]


def check_output_path(path, formats):
    """``path`` has a suffix in ``formats`` (e.g. ``(".npz", ".png")``) and a writable folder."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in formats:
        raise ParameterError(f"{path}: unknown output format {ext or '(none)'!r}; use {_alternatives(formats)}")
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise ParameterError(f"{path}: cannot write output: directory {d} does not exist")
    if not os.access(d, os.W_OK):
        raise ParameterError(f"{path}: cannot write output: directory {d} is not writable")


def check_outputs(outputs, formats, inputs=(), written=None):
    """Check every path of ``outputs`` (:func:`check_output_path`), then that no file written is
    an input. ``written``: every file the command writes when that is more than ``outputs`` (a
    ``.mesh`` also writes its ``.sol``); default ``outputs``."""
    from ..io import check_not_inputs

    outputs = [os.fspath(p) for p in outputs]
    for path in outputs:
        check_output_path(path, formats)
    check_not_inputs(outputs if written is None else written, list(inputs))
