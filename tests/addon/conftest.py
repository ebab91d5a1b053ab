"""Fixtures for the add-on tests on real bpy.

BLENDER_USER_RESOURCES is pointed to a fresh temporary directory *before* ``import bpy`` (so no
test touches the user's Blender configuration, and extension wheel syncs cannot delete the
venv's numba). The add-on is loaded by plain import of the project root as the package
``metric_pseudomesh`` (its relative imports then work as in the installed extension).
"""

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
USER_RESOURCES = tempfile.mkdtemp(prefix="mpm-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = USER_RESOURCES
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES)
import numpy as np  # noqa: E402
import pytest  # noqa: E402

PACKAGE = "metric_pseudomesh"

# bpy 4.2's module segfaults in C++ static destructors after Python has finalised whenever a
# class with Python callback properties (poll=, search=) was ever registered (bpy_class_free
# from ~SpaceType); 4.3+ does not. There, end the process once pytest has reported, with its
# exit status, skipping the static destructors.
EXIT_WITHOUT_DESTRUCTORS = bpy.app.version < (4, 3, 0)
_exit_status = {}


def pytest_sessionfinish(session, exitstatus):
    _exit_status["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if EXIT_WITHOUT_DESTRUCTORS and "status" in _exit_status:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["status"])


def load_addon_package():
    """Import the project root as the package ``metric_pseudomesh`` (once)."""
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    spec = importlib.util.spec_from_file_location(PACKAGE, ROOT / "__init__.py", submodule_search_locations=[str(ROOT)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    spec.loader.exec_module(module)
    return module


def reset_scene():
    """An empty scene: objects, collections and the data blocks tests create are removed."""
    scene = bpy.context.scene
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    for coll in list(bpy.data.collections):
        bpy.data.collections.remove(coll)
    for datablocks in (
        bpy.data.meshes,
        bpy.data.hair_curves,
        bpy.data.curves,
        bpy.data.materials,
        bpy.data.node_groups,
        bpy.data.cameras,
        bpy.data.lights,
    ):
        for block in list(datablocks):
            datablocks.remove(block)
    bpy.context.view_layer.update()
    return scene


@pytest.fixture(scope="session")
def addon():
    """The add-on package, registered for the whole session."""
    pkg = load_addon_package()
    pkg.register()
    yield pkg
    pkg.unregister()


@pytest.fixture
def scene(addon):
    """A clean scene with default Metric settings."""
    scene = reset_scene()
    for prop in scene.metric_pseudomesh.bl_rna.properties:
        if prop.identifier not in ("rna_type", "name") and not prop.is_readonly:
            scene.metric_pseudomesh.property_unset(prop.identifier)
    return scene


@pytest.fixture(scope="session")
def linux_zip(tmp_path_factory):
    """The linux-x64 extension zip for Python 3.11 (Blender 4.2-5.0, bpy 4.2 and 5.0.1), built
    once per session (``scripts/build_extension.py``)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import build_extension

    out = tmp_path_factory.mktemp("dist")
    return build_extension.build(["linux-x64"], out, pythons=("3.11",))[0]


@pytest.fixture(scope="session")
def blender_python():
    """The interpreter of a venv holding only the pinned bpy (``make blender-python``)."""
    default = Path.home() / ".cache" / "metric-pseudomesh" / f"blender-python-{bpy.app.version_string.split()[0]}"
    path = Path(os.environ.get("MPM_BLENDER_PYTHON") or default / "bin" / "python")
    if not path.is_file():
        pytest.fail(f"{path}: no Blender-like Python; run `make blender-python` (make test does)")
    return str(path)


def make_active(obj):
    view_layer = bpy.context.view_layer
    for other in view_layer.objects.selected:
        if other is not None:
            other.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)


@pytest.fixture
def eq13_grid(scene):
    """An eq13 grid mesh (7 × 9 units, 5 cells per unit) with its `metric` attribute, active."""
    res = bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=5)
    assert res == {"FINISHED"}
    return bpy.context.active_object


def scene_state():
    """A summary of the scene's content (to check that a failing operator changed nothing)."""
    return (
        sorted(o.name for o in bpy.data.objects),
        sorted(c.name for c in bpy.data.collections),
        sorted(m.name for m in bpy.data.meshes),
        sorted(c.name for c in bpy.data.hair_curves),
        {m.name: sorted(a.name for a in m.attributes) for m in bpy.data.meshes},
    )


def curve_positions(obj):
    """(P, 3) float64 point positions of a hair-curves object and its (C+1,) offsets."""
    data = obj.data
    pos = np.empty(len(data.points) * 3, np.float32)
    data.attributes["position"].data.foreach_get("vector", pos)
    offsets = np.empty(len(data.curves) + 1, np.int32)
    data.curve_offset_data.foreach_get("value", offsets)
    return pos.reshape(-1, 3).astype(np.float64), offsets


def engine_module(name):
    """The engine submodule the add-on uses (``metric_pseudomesh.engine.<name>``)."""
    load_addon_package()
    import importlib

    return importlib.import_module(f"{PACKAGE}.addon.numba_setup").engine(name)
