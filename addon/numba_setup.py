"""Lazy access to the engine, with numba's cache put somewhere writable first.

The engine's kernels are ``numba.njit(cache=True)``; numba picks its cache directory when a
kernel module is imported. Inside Blender the extension's own folder may be read-only, so before
the first engine import :func:`engine` points ``numba.config.CACHE_DIR``
to the extension's user directory (``<user>/extensions/.user/<repo>/metric_pseudomesh/numba_cache``)
or, when the add-on was loaded by plain import (tests, scripts), to a temporary directory. A
``NUMBA_CACHE_DIR`` the user set already is respected (a subfolder of it, see :func:`cache_dir`).

Nothing here imports numba at add-on registration: :func:`engine` is called by operators.
"""

import importlib
import os
import tempfile

_ROOT_PACKAGE = __package__.rpartition(".")[0]  # the extension package ("bl_ext.<repo>.<id>" installed)
_state = {"cache_dir": None, "compiled_before": None}


def addon_package():
    """The package name Blender knows the add-on by (the extension root)."""
    return _ROOT_PACKAGE


def _user_cache_dir():
    try:
        import bpy

        return bpy.utils.extension_path_user(_ROOT_PACKAGE, path="numba_cache", create=True)
    except (ValueError, AttributeError, ImportError, OSError):
        path = os.path.join(tempfile.gettempdir(), "metric_pseudomesh_numba_cache")
        os.makedirs(path, exist_ok=True)
        return path


def cache_dir():
    """The directory numba caches compiled kernels in (set on first call, then fixed).

    numba keys its cache by source file, not by module name, and a cached kernel refers to the
    module it was compiled in: the engine imported as ``engine`` and as ``<package>.engine``
    must not share a cache. So a ``NUMBA_CACHE_DIR`` set by the user gets a subfolder named
    after the add-on package.
    """
    if _state["cache_dir"] is None:
        base = os.environ.get("NUMBA_CACHE_DIR")
        path = os.path.join(base, "addon-" + _ROOT_PACKAGE.replace(".", "-")) if base else _user_cache_dir()
        os.makedirs(path, exist_ok=True)
        _state["compiled_before"] = _has_cached_kernels(path)
        import numba  # noqa: F401  (imported here, lazily: 0.4-0.6 s)

        numba.config.CACHE_DIR = path
        _state["cache_dir"] = path
    return _state["cache_dir"]


def _has_cached_kernels(path):
    for _dirpath, _dirs, files in os.walk(path):
        if any(f.endswith(".nbi") for f in files):
            return True
    return False


def first_run():
    """True once, on the first call, if no compiled kernel was cached (the engine compiles now)."""
    cache_dir()
    first = not _state["compiled_before"]
    _state["compiled_before"] = True
    return first


def engine(module):
    """The engine submodule ``module`` (e.g. ``"placement"``), importing it after :func:`cache_dir`."""
    cache_dir()
    return importlib.import_module(f"{_ROOT_PACKAGE}.engine.{module}")


def engine_optional(module):
    """Like :func:`engine` but None when that engine module does not exist (yet)."""
    name = f"{_ROOT_PACKAGE}.engine.{module}"
    try:
        return engine(module)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            return None
        raise


def errors():
    """The engine's errors module (EngineError, MetricError, ..., Cancelled): no numba needed."""
    return importlib.import_module(f"{_ROOT_PACKAGE}.engine.errors")
