"""The engine runs without scipy (Blender's Python has numpy only): no module imports it, and
the code paths that used it (image Hessians, surface components, Gmsh point views) run with
scipy made unimportable."""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_no_engine_or_addon_module_imports_scipy():
    offenders = []
    for folder in ("engine", "addon"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module:
                    names = [node.module]
                offenders += [f"{path.relative_to(ROOT)}:{node.lineno}" for n in names if n.split(".")[0] == "scipy"]
    assert not offenders, "scipy imported at " + ", ".join(offenders)


def test_scipy_free_code_paths_run_without_scipy(tmp_path):
    pos = tmp_path / "points.pos"
    pos.write_text(
        'View "m" {\n'
        + "".join(f"TP({i * 0.5},{j * 0.25},0){{1,0,0,0,2,0,0,0,1}};\n" for i in range(6) for j in range(5))
        + "};\n"
    )
    script = textwrap.dedent(f"""
        import sys
        sys.modules["scipy"] = None  # any scipy import now raises ImportError
        import numpy as np
        from engine.hessian import hessian_grid
        from engine.surfaces import surface_components
        from engine.sources import read_source
        H = hessian_grid(np.random.default_rng(0).normal(size=(20, 30)), "gaussian", sigma=1.5)
        sid, counts = surface_components(6, np.array([[0, 1, 2], [3, 4, 5]]))
        d = read_source({str(pos)!r})
        assert H.shape == (20, 30, 3) and counts.tolist() == [1, 1] and len(d.triangles) == 2 * 5 * 4
        print("ok")
    """)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    run = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr
