"""Blender side of Metric Pseudo-Mesh (properties, operators, panels). Relative imports only.

Properties (``props``), operators (``operators/``, one module per thing they act on), panels
(``panel``) and preferences (``pref``) apart; each ends with a ``CLASSES`` list and
:func:`register` registers their concatenation (:func:`unregister` mirrors it). Both are idempotent: a second call does nothing, and a class
left registered by an earlier load of the add-on is replaced. numba is not imported here; in an
interactive Blender a timer starts compiling the engine in the background half a second after
registration (``warmup``).
"""

import bpy

from . import operators, panel, pref, props, warmup

_registered = False


def classes():
    """Every class the add-on registers, in registration order."""
    return props.CLASSES + operators.CLASSES + panel.CLASSES + pref.CLASSES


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
    for menu, fn in operators.MENUS:
        menu.remove(fn)  # never twice
        menu.append(fn)
    if not bpy.app.background and not bpy.app.timers.is_registered(_start_warmup):
        bpy.app.timers.register(_start_warmup, first_interval=0.5)  # after Blender has started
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
    for menu, fn in operators.MENUS:
        menu.remove(fn)
    if bpy.app.timers.is_registered(_start_warmup):
        bpy.app.timers.unregister(_start_warmup)
    props.unregister_properties()
    for cls in reversed(classes()):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
    _registered = False
