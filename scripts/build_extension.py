"""Build the installable Blender extension zips (``make extension``).

    python scripts/build_extension.py [--platform linux-x64 ...] [--output-dir dist] [--no-download]

1. downloads the numba + llvmlite wheels the manifest lists into ``wheels/`` (``pip download``,
   binary only, no dependencies; numpy is Blender's own) unless they are there already;
2. stages the package (``__init__.py``, ``blender_manifest.toml``, ``addon/``, ``engine/``,
   ``README.md``, the wheels of the chosen platforms) in ``build/extension/``, with the
   manifest's ``platforms``/``wheels`` narrowed to those platforms;
3. runs the validator and builder that ship in the bpy wheel (``blender_ext.py validate`` with
   Blender's tag list, then ``build --split-platforms``), one zip per platform in the output
   directory: ``metric_pseudomesh-<version>-<platform>.zip``.

Exit code 0 on success, 2 with a message on any problem (missing wheel, validation failure).
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WHEEL_DIR = ROOT / "wheels"
PACKAGES = {"numba": "0.68.1", "llvmlite": "0.50.0"}
PYTHONS = ("3.11", "3.13")            # Blender 4.2-5.0, Blender 5.1+
PLATFORMS = {                          # Blender platform -> (pip --platform, wheel-name tag)
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_28_x86_64"),
    "windows-x64": ("win_amd64", "win_amd64"),
    "macos-arm64": ("macosx_12_0_arm64", "macosx_12_0_arm64"),
}
PACKAGE_PATHS = ["__init__.py", "blender_manifest.toml", "addon", "engine", "README.md", "LICENSE"]


def fail(message):
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def bpy_tools():
    """(blender_ext.py, tags.py) from the installed bpy wheel."""
    try:
        import importlib.util
        spec = importlib.util.find_spec("bpy")
    except ImportError:
        spec = None
    if spec is None or not spec.submodule_search_locations:
        fail("bpy is not installed in this Python (pip install bpy==5.0.1): its blender_ext.py builds the zip")
    base = Path(list(spec.submodule_search_locations)[0])
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    tags = sorted(base.glob("*/scripts/modules/_bpy_internal/extensions/tags.py"))
    if not found:
        fail(f"blender_ext.py not found under {base}")
    return found[-1], (tags[-1] if tags else None)


def manifest():
    with open(ROOT / "blender_manifest.toml", "rb") as f:
        return tomllib.load(f)


def wheel_platform(name):
    """The Blender platform a wheel file name is for (None if none of ours)."""
    for plat, (_pip, tag) in PLATFORMS.items():
        if tag in name:
            return plat
    return None


def download_wheels(names, platforms):
    """pip-download the manifest's wheels that are missing from wheels/."""
    WHEEL_DIR.mkdir(exist_ok=True)
    for plat in platforms:
        pip_platform = PLATFORMS[plat][0]
        for py in PYTHONS:
            tag = f"cp{py.replace('.', '')}"
            missing = [n for n in names if wheel_platform(n) == plat and f"-{tag}-" in n
                       and not (WHEEL_DIR / n).is_file()]
            if not missing:
                continue
            print(f"downloading {', '.join(missing)}")
            cmd = [sys.executable, "-m", "pip", "download", "-q", "--only-binary=:all:", "--no-deps",
                   "--platform", pip_platform, "--python-version", py, "-d", str(WHEEL_DIR)]
            cmd += [f"{pkg}=={ver}" for pkg, ver in PACKAGES.items()]
            subprocess.run(cmd, check=True)
    still = [n for n in names if wheel_platform(n) in platforms and not (WHEEL_DIR / n).is_file()]
    if still:
        fail(f"wheels listed in blender_manifest.toml are missing from {WHEEL_DIR}: {', '.join(still)}")


def _toml_list(key, values):
    body = "".join(f'  "{v}",\n' for v in values)
    return f"{key} = [\n{body}]"


def stage(platforms, wheel_names, staging):
    """Copy the package into ``staging`` with the manifest narrowed to ``platforms``."""
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for rel in PACKAGE_PATHS:
        src = ROOT / rel
        if src.is_dir():
            shutil.copytree(src, staging / rel, ignore=ignore)
        elif src.is_file():
            shutil.copy2(src, staging / rel)
    (staging / "wheels").mkdir()
    chosen = [n for n in wheel_names if wheel_platform(n) in platforms]
    for name in chosen:
        dst = staging / "wheels" / name
        try:
            os.link(WHEEL_DIR / name, dst)
        except OSError:
            shutil.copy2(WHEEL_DIR / name, dst)
    text = (ROOT / "blender_manifest.toml").read_text()
    text = re.sub(r"^platforms = \[[^\]]*\]", _toml_list("platforms", platforms), text, flags=re.M)
    text = re.sub(r"^wheels = \[[^\]]*\]", _toml_list("wheels", [f"./wheels/{n}" for n in chosen]), text, flags=re.M)
    (staging / "blender_manifest.toml").write_text(text)
    return staging


def run_tool(tool, *args):
    proc = subprocess.run([sys.executable, str(tool), *args], capture_output=True, text=True)
    out = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        fail(f"blender_ext {args[0]} failed:\n{out}")
    return out


def build(platforms=None, output_dir=None, download=True):
    """Build one zip per platform; returns the list of zip paths."""
    m = manifest()
    platforms = list(platforms or m.get("platforms", PLATFORMS))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        fail(f"unknown platform(s) {', '.join(unknown)}; known: {', '.join(PLATFORMS)}")
    names = [os.path.basename(w) for w in m.get("wheels", [])]
    if download:
        download_wheels(names, platforms)
    tool, tags = bpy_tools()
    staging = stage(platforms, names, ROOT / "build" / "extension")
    tag_args = [f"--valid-tags={tags}"] if tags else []
    print(run_tool(tool, "validate", *tag_args, str(staging)))
    out_dir = Path(output_dir or ROOT / "dist").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    print(run_tool(tool, "build", "--source-dir", str(staging), "--output-dir", str(out_dir),
                   "--split-platforms", *tag_args))
    zips = [out_dir / f"{m['id']}-{m['version']}-{p.replace('-', '_')}.zip" for p in platforms]
    missing = [str(z) for z in zips if not z.is_file()]
    if missing:
        fail(f"the builder did not write {', '.join(missing)}")
    for z in zips:
        print(f"{z}  {z.stat().st_size / 1e6:.1f} MB")
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                        help="build only this platform (repeatable; default: the manifest's)")
    parser.add_argument("--output-dir", default=None, help="where the zips go (default: dist/)")
    parser.add_argument("--no-download", action="store_true", help="fail instead of downloading missing wheels")
    args = parser.parse_args(argv)
    build(args.platform, args.output_dir, download=not args.no_download)
    return 0


if __name__ == "__main__":
    sys.exit(main())
