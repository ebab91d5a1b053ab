"""Clear Compiled Kernels: delete numba's cache of the engine (compiled again on next use)."""

import os
import shutil

import bpy

from ..numba_setup import cache_dir


class METRIC_PSEUDOMESH_OT_clear_numba_cache(bpy.types.Operator):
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


CLASSES = [METRIC_PSEUDOMESH_OT_clear_numba_cache]
