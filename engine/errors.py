"""Errors the engine raises for bad input.

Every error names the problem and where it is (file, line, vertex, attribute, parameter).
The CLI turns any :class:`EngineError` into a one-line message and exit code 2.
"""


class EngineError(ValueError):
    """Base class: bad input or parameters. The message is meant for the user."""


class MetricError(EngineError):
    """A metric tensor field is not usable (NaN, not symmetric positive-definite, ...)."""


class ParameterError(EngineError):
    """A tracing or operation parameter is out of range."""


class SourceError(EngineError):
    """A source (built-in name or file) cannot be read or is malformed."""


class Cancelled(Exception):
    """Raised inside :func:`engine.trace` when the caller's cancel check returns True."""
