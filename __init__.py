"""Metric Pseudo-Mesh: Blender extension entry point.

The repository root is the extension package (``bl_ext.<repo>.metric_pseudomesh`` once
installed). Everything Blender-specific lives in ``addon/``; this file only delegates, and
imports it only when Blender calls ``register``: so importing this file never needs bpy or a
parent package (pytest imports it bare when a checkout's folder name is not an identifier).
"""


def register():
    from .addon import register as _register

    _register()


def unregister():
    from .addon import unregister as _unregister

    _unregister()
