"""Blender side of Metric Pseudo-Mesh (properties, operators, panels). Relative imports only.

Each module ends with a ``CLASSES`` list (props, ops, render, panel, pref, and the Tensor Surfaces
operator of ``operators_surfaces`` when present); :func:`register` registers their concatenation
and :func:`unregister` mirrors it. Both are idempotent: a second call does nothing, and a class
left registered by an earlier load of the add-on is replaced. numba is not imported here; in an
interactive Blender a timer starts compiling the engine in the background half a second after
registration (``warmup``).
"""

import importlib

import bpy

from . import ops, panel, pref, props, render, warmup

_registered = False


def _optional_classes():
    """CLASSES of add-on modules that may be absent (operators_surfaces, issue 6)."""
    name = f"{__package__}.operators_surfaces"
    try:
        module = importlib.import_module(name)
    except ImportError as exc:
        if getattr(exc, "name", None) == name:
            return []
        raise
    return list(getattr(module, "CLASSES", []))


def classes():
    """Every class the add-on registers, in registration order."""
    return props.CLASSES + ops.CLASSES + render.CLASSES + panel.CLASSES + pref.CLASSES + _optional_classes()


def _register_class(cls):
    old = getattr(bpy.types, cls.__name__, None)
    if old is not None and old is not cls and getattr(old, "is_registered", True):
        try:
            bpy.utils.unregister_class(old)
        except RuntimeError:
            pass
    if not getattr(cls, "is_registered", False):
        bpy.utils.register_class(cls)


def register():
    """Register the add-on's classes, properties and menu entries; calling it twice is harmless."""
    global _registered
    if _registered:
        return
    for cls in classes():
        _register_class(cls)
    props.register_properties()
    for menu, fn in ops.MENUS:
        menu.remove(fn)  # never twice
        menu.append(fn)
    if not bpy.app.background and not bpy.app.timers.is_registered(_start_warmup):
        bpy.app.timers.register(_start_warmup, first_interval=0.5)   # after Blender has started
    _registered = True


def _start_warmup():
    """Timer (interactive Blender only): compile the engine in the background (addon/warmup.py)."""
    warmup.start()
    return None


def unregister():
    """Unregister everything :func:`register` added; calling it twice is harmless."""
    global _registered
    if not _registered:
        return
    for menu, fn in ops.MENUS:
        menu.remove(fn)
    if bpy.app.timers.is_registered(_start_warmup):
        bpy.app.timers.unregister(_start_warmup)
    props.unregister_properties()
    for cls in reversed(classes()):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
    _registered = False
