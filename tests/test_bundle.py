"""Static guard: every module the engine or the add-on imports is in the standard library,
in Blender's own Python, or bundled as a wheel in the extension zip.

Every ``import`` and ``from ... import`` in ``engine/`` and ``addon/`` counts, also the lazy
ones inside functions and ``importlib.import_module("literal")`` calls. The bundled set is
``scripts/build_extension.py``'s BINARY + PURE pins; the manifest must list a wheel for each
of them on every platform and Python.
"""

import ast
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import build_extension  # noqa: E402

# what `pip install bpy` brings (= what Blender bundles), and Blender's own modules
BLENDER_PYTHON = {
    "numpy",
    "requests",
    "Cython",
    "zstandard",
    "certifi",
    "idna",
    "urllib3",
    "charset_normalizer",
    "bpy",
    "bpy_extras",
    "bpy_types",
    "mathutils",
    "bmesh",
    "gpu",
    "gpu_extras",
    "bl_ui",
    "bl_operators",
    "idprop",
    "aud",
    "freestyle",
    "imbuf",
    "bl_math",
    "rna_prop_ui",
    "addon_utils",
    "bgl",
    "blf",
    "_bpy",
}


def imported_modules(path):
    """{top-level module name: first line importing it} of a Python file (absolute imports only)."""
    tree = ast.parse(Path(path).read_text(), filename=str(path))
    found = {}
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and not node.args[0].value.startswith(".")
        ):
            names = [node.args[0].value]
        for name in names:
            found.setdefault(name.split(".")[0], node.lineno)
    return found


def third_party_imports():
    """{module: [file:line, ...]} of every import in engine/ and addon/ outside the stdlib."""
    out = {}
    for folder in ("engine", "addon"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for module, line in imported_modules(path).items():
                if module in sys.stdlib_module_names or module in ("engine", "addon"):
                    continue
                out.setdefault(module, []).append(f"{path.relative_to(ROOT)}:{line}")
    return out


def test_every_import_is_blenders_or_bundled():
    allowed = BLENDER_PYTHON | build_extension.import_names()
    missing = {m: where for m, where in third_party_imports().items() if m not in allowed}
    assert not missing, (
        "imported but neither in Blender's Python nor bundled "
        f"(add a wheel to scripts/build_extension.py or replace it): {missing}"
    )


def test_the_guard_sees_lazy_and_importlib_imports(tmp_path):
    src = tmp_path / "m.py"
    src.write_text(
        "import os\n\ndef f():\n    from scipy import ndimage\n    import importlib\n"
        "    importlib.import_module('PIL.Image')\n    from . import sibling\n"
    )
    assert imported_modules(src) == {"os": 1, "scipy": 4, "importlib": 5, "PIL": 6}


def test_scipy_is_not_needed():
    """scipy's wheels are ~35 MB each: the engine does its own filtering, components, Delaunay."""
    assert "scipy" not in third_party_imports()


def test_the_manifest_lists_every_pinned_wheel():
    with open(ROOT / "blender_manifest.toml", "rb") as f:
        manifest = tomllib.load(f)
    names = [Path(w).name for w in manifest["wheels"]]
    assert build_extension.expected_wheels(names) == []
    assert sorted(manifest["platforms"]) == sorted(build_extension.PLATFORMS)


@pytest.mark.parametrize(
    "name, expected",
    [
        ("numba-0.68.1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", "linux-x64"),
        ("matplotlib-3.9.4-cp313-cp313-manylinux_2_17_x86_64.manylinux2014_x86_64.whl", "linux-x64"),
        ("pillow-11.3.0-cp311-cp311-macosx_11_0_arm64.whl", "macos-arm64"),
        ("pillow-11.3.0-cp311-cp311-win_amd64.whl", "windows-x64"),
        ("meshio-5.3.5-py3-none-any.whl", "any"),
        ("pillow-11.3.0-cp311-cp311-macosx_10_10_x86_64.whl", None),
    ],
)
def test_wheel_platforms(name, expected):
    assert build_extension.wheel_platform(name) == expected
