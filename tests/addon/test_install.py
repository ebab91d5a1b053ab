"""Build the linux-x64 zip, install it into a fresh Blender user directory, trace as a user would.

The install runs in a child process: installing an extension re-syncs wheels and registers a
second copy of the add-on, neither of which may touch this test process.
"""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402

CHILD = r'''
import json, os, sys
zip_path, user_dir = sys.argv[1], sys.argv[2]
os.environ["BLENDER_USER_RESOURCES"] = user_dir
import bpy
res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
pkg = "bl_ext.user_default.metric_pseudomesh"
out = {"install": sorted(res), "enabled": pkg in bpy.context.preferences.addons,
       "operator": hasattr(bpy.types, "METRIC_PSEUDOMESH_OT_trace")}
bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13", cells_per_unit=3)
s = bpy.context.scene.metric_pseudomesh
s.size_scale = 3.0
s.compute_quality = False
out["trace"] = sorted(bpy.ops.metric_pseudomesh.trace())
out["objects"] = sorted(o.name for o in bpy.data.objects)
out["points"] = len(bpy.data.objects["eq13 major"].data.points) + len(bpy.data.objects["eq13 minor"].data.points)
out["last_points"] = s.last_points
import numba
out["numba_cache"] = numba.config.CACHE_DIR
out["engine_module"] = sys.modules[pkg + ".engine.placement"].__file__
print("RESULT " + json.dumps(out), flush=True)
os._exit(0)     # bpy 4.2 crashes in static destructors at exit (see conftest.py)
'''


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    zips = build_extension.build(["linux-x64"], out)
    return zips[0]


def test_zip_content(linux_zip):
    assert linux_zip.name == "metric_pseudomesh-0.1.0-linux_x64.zip"
    with zipfile.ZipFile(linux_zip) as z:
        names = z.namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "addon/ops.py" in names and "engine/placement.py" in names
    wheels = sorted(n for n in names if n.endswith(".whl"))
    assert [w.split("-")[0] for w in wheels] == ["wheels/llvmlite"] * 2 + ["wheels/numba"] * 2
    assert all("manylinux" in w for w in wheels) and not any("numpy" in n for n in names)
    assert not any(n.startswith(("tests/", "scripts/", ".venv/", ".git/")) or "__pycache__" in n for n in names)


def test_install_enable_and_trace(linux_zip, tmp_path):
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)        # the installed add-on uses its own user directory
    proc = subprocess.run([sys.executable, "-c", CHILD, str(linux_zip), str(tmp_path / "user")],
                          capture_output=True, text=True, env=env, timeout=900)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = json.loads(lines[-1][len("RESULT "):])
    assert out["install"] == ["FINISHED"] and out["enabled"] and out["operator"]
    assert out["trace"] == ["FINISHED"]
    assert {"eq13", "eq13 major", "eq13 minor"} <= set(out["objects"])
    assert out["points"] == out["last_points"] > 100
    assert str(tmp_path / "user") in out["numba_cache"] and out["numba_cache"].endswith("numba_cache")
    assert str(tmp_path / "user") in out["engine_module"]
