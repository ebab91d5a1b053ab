"""Build the installable Blender extension zips (``make extension``).

    python scripts/build_extension.py [--platform linux-x64 ...] [--output-dir dist] [--no-download]
    python scripts/build_extension.py --update-manifest     # after changing a pin below

1. downloads the wheels the manifest lists into ``wheels/`` (``pip download``, binary only, no
   dependencies; numpy is Blender's own) unless they are there already;
2. stages the package (``__init__.py``, ``blender_manifest.toml``, ``addon/``, ``engine/``,
   ``README.md``, the wheels of the chosen platforms) in ``build/extension/``, with the
   manifest's ``platforms``/``wheels`` narrowed to those platforms;
3. runs the validator and builder that ship in the bpy wheel (``blender_ext.py validate`` with
   Blender's tag list, then ``build --split-platforms``), one zip per platform and Python in the
   output directory: ``metric_pseudomesh-<version>-<platform>-py311.zip`` (Blender 4.2–5.0,
   Python 3.11) and ``…-py313.zip`` (Blender 5.1+, Python 3.13).

One zip per Python, not one for both: Blender 4.2 installs one wheel per package name whatever
its Python tag ("TODO: Match Python & ABI tags" in its ``bl_extension_ops.py``), and of two
numba wheels cp311/cp313 it takes the cp313 one (the tie-breaker is the file name), which does
not import in Python 3.11. Each zip's manifest gets the Blender range of its Python
(:data:`BLENDER_RANGES`), so Blender refuses the wrong one instead of breaking.

What is bundled, and why (``docs/blender-addon.md``, "What the extension bundles"): every
third-party module the engine or the add-on imports that Blender's own Python lacks.
:data:`BINARY` are compiled, one wheel per Python × platform; :data:`PURE` are pure Python, one
wheel for all. ``tests/addon/test_bundle.py`` checks that these sets, the manifest and the
imports in ``engine/`` and ``addon/`` agree.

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
# distribution -> version; the import name is in IMPORT_NAMES where it differs
BINARY = {
    "numba": "0.68.1",  # the engine's kernels
    "llvmlite": "0.50.0",  # numba's compiler
    "pillow": "11.3.0",  # image sources (PNG/JPEG, 8/16-bit), matplotlib's images
    "matplotlib": "3.9.4",  # .png pictures of a pseudo-mesh, reports
    "kiwisolver": "1.5.1",  # matplotlib's layout
    "contourpy": "1.3.3",  # matplotlib's contours
}
PURE = {
    "meshio": "5.3.5",  # SU2 meshes, VTK .vtu/.vtk, Gmsh .msh
    "rich": "15.0.0",  # imported by meshio
    "markdown-it-py": "4.3.0",  # rich's
    "mdurl": "0.1.2",  # markdown-it-py's
    "pygments": "2.21.0",  # rich's
    "tqdm": "4.67.1",  # progress on the command line
    "cycler": "0.12.1",  # matplotlib's
    "fonttools": "4.69.1",  # matplotlib's
    "packaging": "26.4",  # matplotlib's
    "pyparsing": "3.3.3",  # matplotlib's
    "python-dateutil": "4.0.0",  # matplotlib's
}
IMPORT_NAMES = {
    "pillow": "PIL",
    "markdown-it-py": "markdown_it",
    "python-dateutil": "dateutil",
    "fonttools": "fontTools",
}
PYTHONS = ("3.11", "3.13")  # Blender 4.2-5.0, Blender 5.1+
BLENDER_RANGES = {"3.11": ("4.2.0", "5.1.0"), "3.13": ("5.1.0", None)}  # [min, max) of each Python
PLATFORMS = {  # Blender platform -> pip --platform tags (newest first)
    "linux-x64": ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_12_0_arm64", "macosx_11_0_arm64"),
}
PACKAGE_PATHS = ["__init__.py", "blender_manifest.toml", "addon", "engine", "README.md", "LICENSE"]


def normalise(name):
    """A distribution name as wheel file names spell it (``markdown-it-py`` -> ``markdown_it_py``)."""
    return re.sub(r"[-_.]+", "_", name).lower()


def import_names():
    """The top-level module names the bundled wheels provide."""
    return {IMPORT_NAMES.get(d, d.replace("-", "_")) for d in (*BINARY, *PURE)}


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


def parse_wheel(name):
    """(distribution, version, python tag, platform tag) of a wheel file name."""
    parts = name[: -len(".whl")].split("-")
    if len(parts) < 5:
        raise ValueError(f"not a wheel file name: {name}")
    return normalise(parts[0]), parts[1], parts[-3], parts[-1]


def wheel_platform(name):
    """The Blender platform a wheel is for: one of :data:`PLATFORMS`, ``"any"``, or None."""
    plat = parse_wheel(name)[3]
    if plat == "any":
        return "any"
    if "x86_64" in plat and "linux" in plat:
        return "linux-x64"
    if plat == "win_amd64":
        return "windows-x64"
    if plat.startswith("macosx") and plat.endswith("arm64"):
        return "macos-arm64"
    return None


def wheel_fits(name, platforms):
    return wheel_platform(name) in (*platforms, "any")


def _pip_download(specs, dest, args):
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "-q",
        "--only-binary=:all:",
        "--no-deps",
        "-d",
        str(dest),
        *args,
        *specs,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        fail(f"pip download {' '.join(specs)} failed:\n{proc.stderr.strip()[-2000:]}")


def download_all(platforms, dest):
    """Download every pinned wheel for ``platforms`` × :data:`PYTHONS` (and the pure ones) to ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    for plat in platforms:
        for py in PYTHONS:
            plat_args = [a for tag in PLATFORMS[plat] for a in ("--platform", tag)]
            _pip_download([f"{d}=={v}" for d, v in BINARY.items()], dest, [*plat_args, "--python-version", py])
    _pip_download(
        [f"{d}=={v}" for d, v in PURE.items()],
        dest,
        ["--platform", "any", "--implementation", "py", "--abi", "none", "--python-version", PYTHONS[0]],
    )


def expected_wheels(names):
    """Problems with the manifest's wheel list ``names`` against the pins (empty list: none)."""
    problems = []
    pins = {normalise(d): v for d, v in {**BINARY, **PURE}.items()}
    seen = set()
    for n in names:
        dist, ver, py, _plat = parse_wheel(n)
        plat = wheel_platform(n)
        if dist not in pins:
            problems.append(f"{n}: {dist} is not pinned in BINARY or PURE")
        elif ver != pins[dist]:
            problems.append(f"{n}: version {ver}, pinned {pins[dist]}")
        seen.add((dist, py if plat != "any" else "any", plat))
    for d in BINARY:
        for plat in PLATFORMS:
            for py in PYTHONS:
                if (normalise(d), f"cp{py.replace('.', '')}", plat) not in seen:
                    problems.append(f"no {d} wheel for cp{py.replace('.', '')} {plat}")
    for d in PURE:
        if (normalise(d), "any", "any") not in seen:
            problems.append(f"no pure-Python {d} wheel")
    return problems


def update_manifest():
    """Download every pinned wheel and write their names into ``blender_manifest.toml``."""
    download_all(list(PLATFORMS), WHEEL_DIR)
    pins = {normalise(d): v for d, v in {**BINARY, **PURE}.items()}
    names = sorted(
        n.name
        for n in WHEEL_DIR.glob("*.whl")
        if pins.get(parse_wheel(n.name)[0]) == parse_wheel(n.name)[1]
        and wheel_platform(n.name) is not None
        and parse_wheel(n.name)[2] in ("py3", *(f"cp{p.replace('.', '')}" for p in PYTHONS))
    )
    problems = expected_wheels(names)
    if problems:
        fail("; ".join(problems))
    path = ROOT / "blender_manifest.toml"
    text = path.read_text()
    text = re.sub(r"^wheels = \[[^\]]*\]", _toml_list("wheels", [f"./wheels/{n}" for n in names]), text, flags=re.M)
    path.write_text(text)
    print(f"{path}: {len(names)} wheels")


def download_wheels(names, platforms):
    """pip-download the pinned wheels when some that the manifest lists are missing from wheels/."""
    want = [n for n in names if wheel_fits(n, platforms)]
    if any(not (WHEEL_DIR / n).is_file() for n in want):
        print(f"downloading the wheels for {', '.join(platforms)} into {WHEEL_DIR}")
        download_all(platforms, WHEEL_DIR)
    still = [n for n in want if not (WHEEL_DIR / n).is_file()]
    if still:
        fail(f"wheels listed in blender_manifest.toml are missing from {WHEEL_DIR}: {', '.join(still)}")


def _toml_list(key, values):
    body = "".join(f'  "{v}",\n' for v in values)
    return f"{key} = [\n{body}]"


def python_tag(py):
    """``"3.11"`` -> ``"cp311"``."""
    return "cp" + py.replace(".", "")


def wheel_fits_python(name, py):
    """True if the wheel is pure Python or compiled for Python ``py``."""
    tag = parse_wheel(name)[2]
    return wheel_platform(name) == "any" or tag == python_tag(py)


def _manifest_for(platforms, wheels, py):
    """The manifest text narrowed to ``platforms``, ``wheels`` and the Blender range of ``py``."""
    text = (ROOT / "blender_manifest.toml").read_text()
    text = re.sub(r"^platforms = \[[^\]]*\]", _toml_list("platforms", platforms), text, flags=re.M)
    text = re.sub(r"^wheels = \[[^\]]*\]", _toml_list("wheels", [f"./wheels/{n}" for n in wheels]), text, flags=re.M)
    low, high = BLENDER_RANGES[py]
    text = re.sub(r'^blender_version_min = "[^"]*"', f'blender_version_min = "{low}"', text, flags=re.M)
    text = re.sub(r"^blender_version_max = .*\n", "", text, flags=re.M)
    if high is not None:
        text = text.replace(
            f'blender_version_min = "{low}"\n', f'blender_version_min = "{low}"\nblender_version_max = "{high}"\n'
        )
    return text


def stage(platforms, wheel_names, staging, py):
    """Copy the package into ``staging`` with the manifest narrowed to ``platforms`` and ``py``."""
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
    chosen = [n for n in wheel_names if wheel_fits(n, platforms) and wheel_fits_python(n, py)]
    for name in chosen:
        dst = staging / "wheels" / name
        try:
            os.link(WHEEL_DIR / name, dst)
        except OSError:
            shutil.copy2(WHEEL_DIR / name, dst)
    (staging / "blender_manifest.toml").write_text(_manifest_for(platforms, chosen, py))
    return staging


def run_tool(tool, *args):
    proc = subprocess.run([sys.executable, str(tool), *args], capture_output=True, text=True)
    out = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        fail(f"blender_ext {args[0]} failed:\n{out}")
    return out


def zip_name(m, platform, py):
    """``metric_pseudomesh-0.1.0-linux_x64-py311.zip``."""
    return f"{m['id']}-{m['version']}-{platform.replace('-', '_')}-py{python_tag(py)[2:]}.zip"


def build(platforms=None, output_dir=None, download=True, pythons=PYTHONS):
    """Build one zip per platform and Python; returns the list of zip paths (platform-major)."""
    m = manifest()
    platforms = list(platforms or m.get("platforms", PLATFORMS))
    unknown = [p for p in platforms if p not in PLATFORMS]
    if unknown:
        fail(f"unknown platform(s) {', '.join(unknown)}; known: {', '.join(PLATFORMS)}")
    names = [os.path.basename(w) for w in m.get("wheels", [])]
    if download:
        download_wheels(names, platforms)
    tool, tags = bpy_tools()
    tag_args = [f"--valid-tags={tags}"] if tags else []
    out_dir = Path(output_dir or ROOT / "dist").resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    made = {}
    for py in pythons:
        staging = stage(platforms, names, ROOT / "build" / "extension", py)
        print(run_tool(tool, "validate", *tag_args, str(staging)))
        raw = ROOT / "build" / f"zips-{python_tag(py)}"
        shutil.rmtree(raw, ignore_errors=True)
        raw.mkdir(parents=True)
        print(
            run_tool(
                tool, "build", "--source-dir", str(staging), "--output-dir", str(raw), "--split-platforms", *tag_args
            )
        )
        for p in platforms:
            built = raw / f"{m['id']}-{m['version']}-{p.replace('-', '_')}.zip"
            if not built.is_file():
                fail(f"the builder did not write {built}")
            made[(p, py)] = out_dir / zip_name(m, p, py)
            os.replace(built, made[(p, py)])
        shutil.rmtree(raw, ignore_errors=True)
    zips = [made[(p, py)] for p in platforms for py in pythons]
    for z in zips:
        print(f"{z}  {z.stat().st_size / 1e6:.1f} MB")
    return zips


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--platform",
        action="append",
        choices=sorted(PLATFORMS),
        help="build only this platform (repeatable; default: the manifest's)",
    )
    parser.add_argument(
        "--python", action="append", choices=PYTHONS, help="build only for this Python (repeatable; default: both)"
    )
    parser.add_argument("--output-dir", default=None, help="where the zips go (default: dist/)")
    parser.add_argument("--no-download", action="store_true", help="fail instead of downloading missing wheels")
    parser.add_argument(
        "--update-manifest",
        action="store_true",
        help="download every pinned wheel and rewrite the manifest's wheel list",
    )
    args = parser.parse_args(argv)
    if args.update_manifest:
        update_manifest()
        return 0
    build(args.platform, args.output_dir, download=not args.no_download, pythons=tuple(args.python or PYTHONS))
    return 0


if __name__ == "__main__":
    sys.exit(main())
