"""What every operator shares: error reports, the compile notice, new objects and meshes.

Every operator acts on the active object (or the Metric panel's source, or an object named by
its ``source`` property) so scripts and batch renders can call them, works in background mode
(synchronous ``execute``), supports undo, and turns every bad input into an operator report
(``{'ERROR'}``) without changing the scene (:func:`reported`).
"""

import functools
import traceback

import bpy
import numpy as np

from .. import warmup
from ..numba_setup import errors, first_run

COMPILE_NOTICE = "Metric Pseudo-Mesh: compiling the engine (first run, up to a minute; cached afterwards)"


def reported(method):
    """Turn engine/input errors (and unexpected ones) into operator reports; never a traceback."""

    @functools.wraps(method)
    def wrapper(self, context, *args):
        err = errors()
        try:
            return method(self, context, *args)
        except err.Cancelled:
            self.report({"WARNING"}, "cancelled: the scene is unchanged")
            return {"CANCELLED"}
        except err.EngineError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:  # a file that cannot be written or read: the user's to fix
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            self.report({"ERROR"}, f"{where}{exc.strerror or exc}")
            return {"CANCELLED"}
        except Exception as exc:  # a bug: report it, keep the traceback on the console
            traceback.print_exc()
            self.report({"ERROR"}, f"unexpected {type(exc).__name__}: {exc} (see the console)")
            return {"CANCELLED"}

    return wrapper


def notice_compile(op, waits=True):
    """Say why the first run takes long: the engine compiles now, or ``op`` waits for it to."""
    if warmup.running():
        if waits:
            op.report({"INFO"}, "Metric Pseudo-Mesh: waiting for the engine to finish compiling")
    elif first_run():
        op.report({"INFO"}, COMPILE_NOTICE)
        print(COMPILE_NOTICE)


def link_new_object(context, obj):
    """Link ``obj`` to the active collection, make it the only selected and the active one."""
    coll = context.collection or context.scene.collection
    coll.objects.link(obj)
    view_layer = context.view_layer
    for other in view_layer.objects.selected:
        if other is not None:
            other.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)


def mesh_from_arrays(name, vertices, faces_tris=None, grid_shape=None, z=0.0):
    """A mesh with ``vertices`` (N, 2) and triangle faces (T, 3), or grid quads for (ny, nx)."""
    v = np.asarray(vertices, np.float64).reshape(-1, 2)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(v))
    co = np.empty((len(v), 3), np.float32)
    co[:, :2] = v
    co[:, 2] = z
    mesh.vertices.foreach_set("co", co.reshape(-1))
    if grid_shape is not None:
        ny, nx = grid_shape
        j, i = np.mgrid[0 : ny - 1, 0 : nx - 1]
        k = (j * nx + i).ravel()
        loops = np.stack([k, k + 1, k + nx + 1, k + nx], axis=1)
    else:
        loops = np.asarray(faces_tris, np.int64).reshape(-1, 3)
    n_faces, corners = loops.shape
    mesh.loops.add(n_faces * corners)
    mesh.loops.foreach_set("vertex_index", loops.astype(np.int32).reshape(-1))
    mesh.polygons.add(n_faces)
    mesh.polygons.foreach_set("loop_start", (np.arange(n_faces, dtype=np.int32) * corners))
    mesh.update(calc_edges=True)
    return mesh
