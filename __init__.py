"""Metric Pseudo-Mesh: Blender extension entry point.

The repository root is the extension package (``bl_ext.<repo>.metric_pseudomesh`` once
installed). Everything Blender-specific lives in ``addon/``; this file only delegates.
"""

from .addon import register, unregister  # noqa: F401
