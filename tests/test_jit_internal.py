"""``njit_inner`` and ``njit_borrowing`` functions have no CPython wrapper: a call from Python would crash the
interpreter. Check statically that no Python-level code in the project refers to one (only
numba-compiled function bodies may), and that the decorators are what engine._jit says."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
INNER_DECORATORS = {"njit_inner", "njit_borrowing"}
JIT_DECORATORS = {"njit", "njit_inline"} | INNER_DECORATORS


def _decorators(fn):
    names = set()
    for d in fn.decorator_list:
        node = d.func if isinstance(d, ast.Call) else d
        if isinstance(node, ast.Name):
            names.add(node.id)
        elif isinstance(node, ast.Attribute):
            names.add(node.attr)
    return names


def _project_files():
    for folder in ("engine", "addon", "scripts", "tests"):
        yield from sorted((ROOT / folder).rglob("*.py"))
    yield ROOT / "__init__.py"


def _inner_functions():
    """name -> module file of every ``@njit_inner`` / ``@njit_borrowing`` function of the engine."""
    found = {}
    for path in sorted((ROOT / "engine").rglob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef) and _decorators(node) & INNER_DECORATORS:
                found[node.name] = path.name
    return found


def _python_references(tree, names):
    """(name, line) of references to ``names`` outside compiled function bodies and imports."""
    hits = []

    def visit(node):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            return
        if isinstance(node, ast.FunctionDef) and _decorators(node) & JIT_DECORATORS:
            return  # compiled code may call inner functions
        if isinstance(node, ast.Name) and node.id in names:
            hits.append((node.id, node.lineno))
        elif isinstance(node, ast.Attribute) and node.attr in names:
            hits.append((node.attr, node.lineno))
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return hits


def test_inner_functions_exist():
    inner = _inner_functions()
    # the per-stage and per-seed kernels of the tracing are inner: the point of the decorator
    for name in ("rk_step", "integrate_half", "_segment_candidates_once", "_trace_line", "_distances_at"):
        assert name in inner


def test_no_python_code_calls_an_inner_function():
    inner = set(_inner_functions())
    offenders = []
    for path in _project_files():
        for name, line in _python_references(ast.parse(path.read_text()), inner):
            offenders.append(f"{path.relative_to(ROOT)}:{line}: {name}")
    assert not offenders, "njit_inner functions referenced from Python (would crash):\n" + "\n".join(offenders)


def test_checker_finds_a_python_reference():
    src = "from engine.integrate import rk_step\n\ndef f():\n    return rk_step(1)\n\n@njit\ndef g():\n    return rk_step(2)\n"
    assert _python_references(ast.parse(src), {"rk_step"}) == [("rk_step", 4)]


def test_inner_kernels_run_through_their_python_callers():
    import numpy as np

    from engine.fields import AnalyticField
    from engine.placement import trace

    pm = trace(AnalyticField("eq13", size_scale=4.0))
    assert pm.n_lines > 0 and np.isfinite(pm.points).all()


def test_cache_folder_follows_every_engine_source(tmp_path):
    """numba checks a cached kernel against its own file only; kernels inline code of other
    modules, so the cache folder is named after a hash of all engine sources."""
    import shutil

    import numba

    from engine import _jit

    copy = tmp_path / "engine"
    shutil.copytree(ROOT / "engine", copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert _jit.source_stamp(str(copy)) == _jit.STAMP
    (copy / "fields.py").write_text((copy / "fields.py").read_text() + "\n# an edit\n")
    assert _jit.source_stamp(str(copy)) != _jit.STAMP
    if numba.config.CACHE_DIR:
        assert numba.config.CACHE_DIR.endswith(f"engine-{_jit.STAMP}")
