"""The engine compiled in the background, so the first click does not wait for numba.

When the add-on is enabled in an interactive Blender, :func:`start` runs the engine's
:func:`engine.warmup.warm_up` in a daemon thread: it compiles the kernels a Trace needs (or
loads them from numba's cache, a few seconds). The panel shows "Compiling engine… 40%" while it
runs (a timer redraws the sidebar); numba's compiler releases the GIL in LLVM and Python
switches threads every few milliseconds, so the UI stays responsive. A Trace clicked meanwhile
waits for the warm-up (with its progress in the status bar) instead of compiling a second copy:
see :func:`wait`.

In background mode (``blender -b``, the bpy module) nothing starts by itself: scripts that want
it call :func:`start`; otherwise the first operator that needs the engine compiles in line, as
before. Blender data is never touched from the thread: :func:`start` reads the cache directory
(``bpy.utils``) in the main thread first.
"""

import threading
import time

from .numba_setup import cache_dir, engine

_lock = threading.Lock()
_job = {
    "thread": None,
    "fraction": 0.0,
    "message": "",
    "error": None,
    "ready": threading.Event(),
    "started": None,
    "seconds": None,
}


def _work():
    try:
        warmup = engine("warmup")
        warmup.warm_up(progress=_progress)
    except BaseException as exc:  # shown in the panel; the operators then compile in line
        _job["error"] = exc
    finally:
        _job["seconds"] = time.perf_counter() - _job["started"]
        _job["fraction"] = 1.0
        _job["ready"].set()


def _progress(fraction, message):
    _job["fraction"], _job["message"] = float(fraction), str(message)


def start():
    """Start the background warm-up (once per session; later calls do nothing). Main thread only."""
    with _lock:
        if _job["thread"] is not None:
            return False
        cache_dir()  # bpy.utils, and numba's cache folder, in the main thread
        _job["started"] = time.perf_counter()
        _job["thread"] = threading.Thread(target=_work, name="metric-pseudomesh-compile", daemon=True)
        _job["thread"].start()
    _start_redraws()
    return True


def running():
    """True while the warm-up thread has started and not finished."""
    return _job["thread"] is not None and not _job["ready"].is_set()


def ready():
    """True once the warm-up has finished (or failed: then the operators compile in line)."""
    return _job["ready"].is_set()


def status():
    """(fraction 0..1, message, error or None, seconds it took or None)."""
    return _job["fraction"], _job["message"], _job["error"], _job["seconds"]


def wait(progress=None, cancel=None, poll=0.1):
    """Block until a running warm-up is done; no-op when none was started.

    ``progress(fraction, message)`` is called every ``poll`` seconds meanwhile (safe from a
    worker thread: it only reads numbers); ``cancel()`` returning True stops the wait (the
    warm-up goes on) by raising the engine's ``Cancelled``.
    """
    if _job["thread"] is None:
        return
    while not _job["ready"].wait(poll):
        if cancel is not None and cancel():
            from .numba_setup import errors

            raise errors().Cancelled("cancelled while the engine was compiling")
        if progress is not None:
            progress(_job["fraction"], f"compiling the engine ({_job['message']})")


def status_text():
    """What the panel shows while compiling (empty when there is nothing to show)."""
    if running():
        return f"Compiling engine… {100 * _job['fraction']:.0f}%"
    if _job["error"] is not None:
        return f"Engine warm-up failed: {_job['error']} (tracing compiles on first use)"
    return ""


def _start_redraws():
    import bpy

    if bpy.app.background:
        return
    if not bpy.app.timers.is_registered(_redraw):
        bpy.app.timers.register(_redraw, first_interval=0.25, persistent=True)


def _redraw():
    """Timer: redraw the 3D views' sidebars while compiling; stops (returns None) once ready."""
    import bpy

    wm = getattr(bpy.context, "window_manager", None)
    for window in getattr(wm, "windows", []):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                for region in area.regions:
                    if region.type == "UI":
                        region.tag_redraw()
    return None if ready() else 0.25
