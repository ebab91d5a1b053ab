"""Build the linux-x64 zip, install it into a fresh Blender user directory, trace as a user would.

The install runs in a child process: installing an extension re-syncs wheels and registers a
second copy of the add-on, neither of which may touch this test process.
"""

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402

CHILD = r"""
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
"""


def test_zip_content(linux_zip):
    assert linux_zip.name == "metric_pseudomesh-0.1.0-linux_x64-py311.zip"
    with zipfile.ZipFile(linux_zip) as z:
        names = z.namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "addon/operators/trace.py" in names and "engine/placement.py" in names
    wheels = sorted(n[len("wheels/") :] for n in names if n.endswith(".whl"))
    binary = sorted(w for w in wheels if not w.endswith("-none-any.whl"))
    pure = sorted(w for w in wheels if w.endswith("-none-any.whl"))
    # every compiled wheel for cp311 on linux-x64, every pure one, nothing else
    expected = sorted((build_extension.normalise(d), "cp311") for d in build_extension.BINARY)
    assert sorted((build_extension.parse_wheel(w)[0], build_extension.parse_wheel(w)[2]) for w in binary) == expected
    assert all("linux" in build_extension.parse_wheel(w)[3] for w in binary)
    assert sorted(build_extension.parse_wheel(w)[0] for w in pure) == sorted(
        build_extension.normalise(d) for d in build_extension.PURE
    )
    assert not any("numpy" in n or "scipy" in n for n in names)
    assert not any(n.startswith(("tests/", "scripts/", ".venv/", ".git/")) or "__pycache__" in n for n in names)


def test_install_enable_and_trace(linux_zip, tmp_path):
    env = dict(os.environ)
    env.pop("NUMBA_CACHE_DIR", None)  # the installed add-on uses its own user directory
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(linux_zip), str(tmp_path / "user")],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    lines = [l for l in proc.stdout.splitlines() if l.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    out = json.loads(lines[-1][len("RESULT ") :])
    assert out["install"] == ["FINISHED"] and out["enabled"] and out["operator"]
    assert out["trace"] == ["FINISHED"]
    assert {"eq13", "eq13 major", "eq13 minor"} <= set(out["objects"])
    assert out["points"] == out["last_points"] > 100
    cache = Path(out["numba_cache"])  # <user>/.../numba_cache/engine-<hash of the sources>
    assert str(tmp_path / "user") in str(cache) and cache.parent.name == "numba_cache"
    assert cache.name.startswith("engine-")
    assert str(tmp_path / "user") in out["engine_module"]


def test_every_platform_zip_passes_blenders_validator(tmp_path):
    """Each platform × Python zip, validated by Blender's own ``blender_ext.py validate`` (from
    the bpy wheel, with Blender's tag list), holds the compiled wheels of its platform and Python
    only (Blender 4.2 installs one wheel per package, whatever its Python tag) and the Blender
    range of that Python."""
    zips = build_extension.build(list(build_extension.PLATFORMS), tmp_path)
    assert len(zips) == len(build_extension.PLATFORMS) * len(build_extension.PYTHONS)
    tool, tags = build_extension.bpy_tools()
    for z in zips:
        proc = subprocess.run(
            [sys.executable, str(tool), "validate", f"--valid-tags={tags}", str(z)], capture_output=True, text=True
        )
        assert proc.returncode == 0, proc.stdout + proc.stderr
        platform_part, py_part = z.stem.split("-")[-2:]
        platform = platform_part.replace("_", "-")
        py = f"{py_part[2]}.{py_part[3:]}"
        with zipfile.ZipFile(z) as archive:
            wheels = [n[len("wheels/") :] for n in archive.namelist() if n.endswith(".whl")]
            manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
        assert {build_extension.wheel_platform(w) for w in wheels} == {platform, "any"}, z.name
        assert {build_extension.parse_wheel(w)[2] for w in wheels} == {"py3", build_extension.python_tag(py)}
        assert manifest["build"]["generated"]["platforms"] == [platform]
        low, high = build_extension.BLENDER_RANGES[py]
        assert manifest["blender_version_min"] == low and manifest.get("blender_version_max") == high
        assert len(wheels) == len(build_extension.BINARY) + len(build_extension.PURE)
