"""Add-on preferences: where numba caches compiled kernels, and a button to empty that cache.

When the add-on is loaded by plain import (tests, scripts) Blender has no preferences entry for
it (``context.preferences.addons.get(...)`` is None); nothing else depends on these.
"""

import os
import shutil

import bpy

from .numba_setup import addon_package, cache_dir


class MPM_OT_clear_numba_cache(bpy.types.Operator):
    """Delete the compiled engine kernels (they are compiled again on the next run)"""
    bl_idname = "metric_pseudomesh.clear_numba_cache"
    bl_label = "Clear Compiled Kernels"

    def execute(self, context):
        path = cache_dir()
        removed = 0
        for entry in os.listdir(path):
            full = os.path.join(path, entry)
            if os.path.isdir(full):
                shutil.rmtree(full, ignore_errors=True)
                removed += 1
        self.report({"INFO"}, f"cleared {removed} cache folders in {path} (restart Blender to recompile)")
        return {"FINISHED"}


class MPM_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = addon_package()

    def draw(self, context):
        layout = self.layout
        layout.label(text="The engine is compiled by numba on first use (up to a minute), then cached:")
        layout.label(text=os.environ.get("NUMBA_CACHE_DIR", "(set on first use)"), icon="FILE_FOLDER")
        layout.operator(MPM_OT_clear_numba_cache.bl_idname, icon="TRASH")


def preferences(context):
    """The add-on's preferences, or None when it was loaded by plain import."""
    addon = context.preferences.addons.get(addon_package())
    return addon.preferences if addon is not None else None


CLASSES = [MPM_OT_clear_numba_cache, MPM_AddonPreferences]
