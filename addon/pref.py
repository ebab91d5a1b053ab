"""Add-on preferences: where numba caches compiled kernels, and a button to empty that cache.

When the add-on is loaded by plain import (tests, scripts) Blender has no preferences entry for
it (``context.preferences.addons.get(...)`` is None); nothing else depends on these.
"""

import os

import bpy

from .numba_setup import addon_package


class METRIC_PSEUDOMESH_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = addon_package()

    def draw(self, context):
        layout = self.layout
        layout.label(text="The engine is compiled by numba on first use (up to a minute), then cached:")
        layout.label(text=os.environ.get("NUMBA_CACHE_DIR", "(set on first use)"), icon="FILE_FOLDER")
        layout.operator("metric_pseudomesh.clear_numba_cache", icon="TRASH")


def preferences(context):
    """The add-on's preferences, or None when it was loaded by plain import."""
    addon = context.preferences.addons.get(addon_package())
    return addon.preferences if addon is not None else None


CLASSES = [METRIC_PSEUDOMESH_AddonPreferences]
