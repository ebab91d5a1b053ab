"""Load this checkout's add-on into the bpy module, as Blender would load the extension.

Scripts (demo, figures, benchmarks) call :func:`load_addon` instead of installing the zip: the
repository root is the extension package, registered here as ``metric_pseudomesh``.
"""

import importlib.util
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_addon(user_prefix="mpm-user-"):
    """Register the add-on of this checkout as the package ``metric_pseudomesh`` (idempotent).

    Blender's user resources go to a fresh temporary folder (unless BLENDER_USER_RESOURCES is
    set) so that nothing of the user's own Blender set-up is read or written; the numba cache
    defaults to the project's ``.numba_cache``.
    """
    if "metric_pseudomesh" in sys.modules:
        return sys.modules["metric_pseudomesh"]
    if not os.environ.get("BLENDER_USER_RESOURCES"):
        os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix=user_prefix)
    os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    import bpy  # noqa: F401  (after BLENDER_USER_RESOURCES)

    spec = importlib.util.spec_from_file_location(
        "metric_pseudomesh", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    pkg = importlib.util.module_from_spec(spec)
    sys.modules["metric_pseudomesh"] = pkg
    spec.loader.exec_module(pkg)
    pkg.register()
    return pkg
