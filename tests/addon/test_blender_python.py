"""The installed extension in Blender's own Python: every operator on every shared data set.

A venv that holds nothing but the pinned ``bpy`` (``make blender-python``, cached in
``~/.cache/metric-pseudomesh``; ``MPM_BLENDER_PYTHON`` names its interpreter) is what a Blender
user has: numpy and little else, no scipy, meshio, Pillow, matplotlib or tqdm. The linux-x64 zip
is installed there with ``extensions.package_install_files``, as a user would, and a child
process runs every operator, as a click does, on the MMG, SU2 (both), Gmsh (.msh, .pos with
triangles and with points only), VTK (.vtu, .vtk) and image inputs, then bad inputs. Each step
prints one JSON line; the tests read them.

The input files Blender cannot get from the shared data (VTK, Gmsh) are written here by the
engine and meshio in the project venv.
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from scripts.shared_data import shared_data_dir

ROOT = Path(__file__).resolve().parents[2]
DATA = shared_data_dir()
MMG = DATA / "mmg_naca_supersonic" / "naca-multiSols.mesh"
SU2_TRANSONIC = DATA / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"
SU2_LAMINAR = DATA / "su2_naca0012_laminar" / "mesh_NACA0012_lam_hybrid_v1.su2"
PORTRAIT = DATA / "riemann_portrait" / "Georg_Friedrich_Bernhard_Riemann.jpeg"

CHILD = r"""
import json, os, sys, time, traceback
zip_path, user_dir, inputs = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
os.environ["BLENDER_USER_RESOURCES"] = user_dir
import bpy

def emit(**kw):
    print("STEP " + json.dumps(kw), flush=True)

def scene_state():
    return (sorted(o.name for o in bpy.data.objects), sorted(m.name for m in bpy.data.meshes),
            {m.name: sorted(a.name for a in m.attributes) for m in bpy.data.meshes},
            {o.name: [m.name for m in o.modifiers] for o in bpy.data.objects})

def active(name):
    view_layer = bpy.context.view_layer
    for o in view_layer.objects.selected:
        o.select_set(False)
    obj = bpy.data.objects.get(name)
    if obj is not None:
        view_layer.objects.active = obj
        obj.select_set(True)
    return obj is not None

def import_metric(label, path, hessian_of="", metric_field="", domain=""):
    # operators remember their last properties: pass every option
    return step(label, bpy.ops.metric_pseudomesh.import_metric, filepath=path, hessian_of=hessian_of,
                metric_field=metric_field, domain=domain)

def step(label, op, **kw):
    before = scene_state()
    t0 = time.perf_counter()
    try:
        res = sorted(op("EXEC_DEFAULT", True, **kw))    # as a click: with its undo push
        error = None
    except Exception as exc:          # an operator that raises: bpy turns reports into RuntimeError
        res, error = ["RAISED"], str(exc)
    after = scene_state()
    new = sorted(set(after[0]) - set(before[0]))
    emit(label=label, result=res, error=error, new=new, seconds=round(time.perf_counter() - t0, 2),
         changed=after != before, active=getattr(bpy.context.active_object, "name", None))
    return res

res = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
pkg = "bl_ext.user_default.metric_pseudomesh"
importable = {}
for mod in ("scipy", "meshio", "PIL", "matplotlib", "tqdm", "numba"):
    try:
        __import__(mod)
        importable[mod] = True
    except ImportError:
        importable[mod] = False
emit(label="install", result=sorted(res), enabled=pkg in bpy.context.preferences.addons,
     importable=importable)
s = bpy.context.scene.metric_pseudomesh
s.compute_quality = True

# the background compile, started as enabling in the UI starts it, then the first Trace
import importlib
warmup = importlib.import_module(pkg + ".addon.warmup")
t0 = time.perf_counter()
warmup.start()
fractions = []
while not warmup.ready():
    time.sleep(0.05)
    fractions.append(warmup.status()[0])
emit(label="warm-up", seconds=round(time.perf_counter() - t0, 2), error=repr(warmup.status()[2]),
     monotone=fractions == sorted(fractions), samples=len(fractions))
bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13")
s.size_scale = 1.0
from numba.core import event   # kernels the first Trace compiles (or loads from the cache)
compiled = []
class _Compiles(event.Listener):
    def on_start(self, ev):
        pass
    def on_end(self, ev):
        compiled.append(getattr(getattr(ev.data.get("dispatcher"), "py_func", None), "__qualname__", "?"))
listener = _Compiles()
event.register("numba:compile", listener)
from numba.core import caching   # a cache hit fires no compile event: count those too
_load = caching.Cache.load_overload
def _counted_load(self, sig, target_context):
    cres = _load(self, sig, target_context)
    if cres is not None:
        compiled.append("cache: " + self._name)
    return cres
caching.Cache.load_overload = _counted_load
t0 = time.perf_counter()
first = sorted(bpy.ops.metric_pseudomesh.trace())
event.unregister("numba:compile", listener)
caching.Cache.load_overload = _load
emit(label="first trace", result=first, seconds=round(time.perf_counter() - t0, 2), points=s.last_points,
     engine_seconds=round(s.last_time, 2), compiled=compiled)
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
for c in list(bpy.data.collections):
    bpy.data.collections.remove(c)
for m in list(bpy.data.meshes):
    bpy.data.meshes.remove(m)

def trace(label, obj, size_scale):
    if not active(obj):
        emit(label=label, result=["NO SOURCE OBJECT"], error=None, new=[])
        return None
    s.size_scale = size_scale
    r = step(label, bpy.ops.metric_pseudomesh.trace)
    major, minor = bpy.data.objects.get(obj + " major"), bpy.data.objects.get(obj + " minor")
    emit(label=label + " points", points=(len(major.data.points) if major else 0) + (len(minor.data.points) if minor else 0),
         last_points=s.last_points)
    return r

# analytic metric: trace, glyphs (both kinds), smooth, export, frame, clear
step("add_analytic_metric", bpy.ops.metric_pseudomesh.add_analytic_metric, metric="eq13", cells_per_unit=3)
trace("trace eq13", "eq13", 3.0)
active("eq13")
step("report", bpy.ops.metric_pseudomesh.report, filepath=os.path.join(inputs["out"], "eq13_report.png"))
emit(label="report file", size=os.path.getsize(os.path.join(inputs["out"], "eq13_report.png")))
active("eq13")
step("add_glyphs", bpy.ops.metric_pseudomesh.add_glyphs)
active("eq13")
step("add_glyphs in place", bpy.ops.metric_pseudomesh.add_glyphs, in_place=True)
active("eq13")
step("smooth_metric", bpy.ops.metric_pseudomesh.smooth_metric, iterations=3)
active("eq13")
out_sol = os.path.join(inputs["out"], "eq13.sol")
step("export_metric", bpy.ops.metric_pseudomesh.export_metric, filepath=out_sol)
emit(label="export_metric files", files=sorted(f for f in os.listdir(inputs["out"]) if f.startswith("eq13.")))
active("eq13")
step("frame_for_render", bpy.ops.metric_pseudomesh.frame_for_render, resolution=64, samples=1)
active("eq13")
step("clear", bpy.ops.metric_pseudomesh.clear)
import_metric("import exported", out_sol.replace(".sol", ".mesh"))

# every shared data set and format
import_metric("import MMG fluid", inputs["mmg"], hessian_of="norm(f1)/f4", domain="f6")
for o in [o for o in bpy.data.objects if o.name.startswith("naca-multiSols")]:
    bpy.data.objects.remove(o)
import_metric("import MMG", inputs["mmg"], hessian_of="norm(f1)/f4")
trace("trace MMG", "naca-multiSols", 2.0)
active("naca-multiSols")
s.solution_attribute = "solution"
step("hessian_metric MMG", bpy.ops.metric_pseudomesh.hessian_metric, output="metric_h")
import_metric("import SU2 transonic", inputs["su2_transonic"], hessian_of="mach")
trace("trace SU2 transonic", "mesh_NACA0012_inv", 1.0)
def growth_record(label):
    emit(label=label, message=s.last_message, band=s.last_spacing_band, slow_share=s.last_slow_growth_share,
         band_slow=s.last_band_slow_growth)
growth_record("SU2 raw quality")
# the panel's Gradation (MMG's hgrad), then a factor it refuses
s.gradation = 1.3
trace("trace SU2 graded", "mesh_NACA0012_inv", 1.0)
growth_record("SU2 graded quality")
s.gradation = 0.5
active("mesh_NACA0012_inv")
step("bad gradation", bpy.ops.metric_pseudomesh.trace)
s.gradation = 0.0
import_metric("import SU2 laminar", inputs["su2_laminar"])
for key in ("msh", "pos_triangles", "pos_points", "vtu", "vtk"):
    name = os.path.splitext(os.path.basename(inputs[key]))[0]
    import_metric("import " + key, inputs[key])
    trace("trace " + key, name, 1.0)
import_metric("import portrait", inputs["portrait"])
# filled (the default): the image mesh is a lattice, traced as the grid field the command line
# makes of the file (its cross field on a subsampled grid, close singularity pairs cancelled)
trace("trace portrait", "Georg_Friedrich_Bernhard_Riemann", 6.0)
step("tensor_surfaces", bpy.ops.metric_pseudomesh.tensor_surfaces, resolution=12)

# bad input: an error report naming the problem, the scene unchanged
for key in sorted(inputs["bad"]):
    import_metric("bad " + key, inputs["bad"][key])
import_metric("bad hessian_of", inputs["mmg"], hessian_of="__import__('os')")
# bad input to the other operators: a missing folder, a metric that is not SPD, a bad size
# expression, a missing grid file
active("mesh_NACA0012_inv")
step("bad export_metric folder", bpy.ops.metric_pseudomesh.export_metric,
     filepath=os.path.join(inputs["out"], "no_such_folder", "m.sol"))
active("view_tt")
mesh = bpy.data.objects["view_tt"].data
attr = mesh.attributes["metric"]
vals = [0.0] * (3 * len(mesh.vertices))
vals[0:3] = [1.0, 2.0, 1.0]          # vertex 0: det < 0
attr.data.foreach_set("vector", vals)
step("bad trace non-SPD", bpy.ops.metric_pseudomesh.trace)
step("bad tensor_surfaces hr", bpy.ops.metric_pseudomesh.tensor_surfaces, resolution=8, hr="0.1+*r")
step("bad tensor_surfaces file", bpy.ops.metric_pseudomesh.tensor_surfaces, resolution=8, source="FILE",
     filepath=os.path.join(inputs["out"], "no_such_grid.npz"))
step("clear_numba_cache", bpy.ops.metric_pseudomesh.clear_numba_cache)
emit(label="done")
os._exit(0)     # bpy 4.2 crashes in static destructors at exit (see conftest.py)
"""


def _write_inputs(folder):
    """The VTK, Gmsh and bad inputs (paths by key), written by the engine and meshio."""
    import meshio

    from engine.io import grid_triangles, grid_vertices
    from engine.io.vtk import write_vtu

    ny, nx = 13, 17
    v = grid_vertices(ny, nx, spacing=(1.0 / (nx - 1), 1.0 / (ny - 1)))
    t = grid_triangles(ny, nx)
    h1, h2 = 0.02 + 0.1 * v[:, 0], 0.05 + 0.05 * v[:, 1]
    metric = np.column_stack([h1**-2, np.zeros(len(v)), h2**-2])
    paths = {"out": str(folder / "out")}
    (folder / "out").mkdir()
    paths["vtu"] = str(folder / "square.vtu")
    write_vtu(paths["vtu"], v, t, point_data={"u": v[:, 0] ** 2}, metric=metric)
    tensors = np.zeros((len(v), 3, 3))
    tensors[:, 0, 0], tensors[:, 1, 1], tensors[:, 2, 2] = metric[:, 0], metric[:, 2], 1.0
    pts = np.column_stack([v, np.zeros(len(v))])
    mesh = meshio.Mesh(pts, [("triangle", t)], point_data={"metric": tensors.reshape(len(v), 9)})
    paths["vtk"] = str(folder / "legacy.vtk")
    meshio.write(paths["vtk"], mesh, file_format="vtk", binary=False)
    paths["msh"] = str(folder / "gmsh.msh")
    meshio.write(paths["msh"], mesh, file_format="gmsh22", binary=False)
    # .pos: a tensor view on triangles (TT), and on points only (TP: the reader triangulates)
    lines = ['View "metric" {']
    for tri in t:
        xy = v[tri]
        vals = ",".join(f"{m[0]:g},{m[1]:g},0,{m[1]:g},{m[2]:g},0,0,0,1" for m in metric[tri])
        lines.append(f"TT({','.join(f'{x:g},{y:g},0' for x, y in xy)}){{{vals}}};")
    lines.append("};")
    paths["pos_triangles"] = str(folder / "view_tt.pos")
    Path(paths["pos_triangles"]).write_text("\n".join(lines) + "\n")
    lines = ['View "metric" {']
    for (x, y), m in zip(v, metric):
        lines.append(f"TP({x:g},{y:g},0){{{m[0]:g},{m[1]:g},0,{m[1]:g},{m[2]:g},0,0,0,1}};")
    lines.append("};")
    paths["pos_points"] = str(folder / "view_tp.pos")
    Path(paths["pos_points"]).write_text("\n".join(lines) + "\n")
    bad = folder / "bad"
    bad.mkdir()
    (bad / "garbage.vtu").write_bytes(b"\x00\x01 not xml at all")
    (bad / "empty.vtk").write_text("")
    (bad / "garbage.msh").write_text("hello\nworld\n")
    (bad / "text.png").write_text("not an image")
    mesh_text = Path(MMG).read_text()
    (bad / "truncated.mesh").write_text(mesh_text[: len(mesh_text) // 3])
    paths["bad"] = {p.stem + p.suffix.replace(".", "_"): str(p) for p in sorted(bad.iterdir())}
    paths.update(mmg=str(MMG), su2_transonic=str(SU2_TRANSONIC), su2_laminar=str(SU2_LAMINAR), portrait=str(PORTRAIT))
    return paths


@pytest.fixture(scope="module")
def blender_run(linux_zip, blender_python, tmp_path_factory):
    """{label: step record} of the child run in Blender's own Python (and its stdout/stderr)."""
    folder = tmp_path_factory.mktemp("blender-python")
    inputs = _write_inputs(folder)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    # compiled kernels kept beside the bpy-only venv between runs (one folder per engine source,
    # engine/_jit.py); the cold first compile in a user directory is scripts/bench_blender_python.py's
    env["NUMBA_CACHE_DIR"] = str(Path(blender_python).parents[1] / "numba_cache")
    proc = subprocess.run(
        [blender_python, "-c", CHILD, str(linux_zip), str(folder / "user"), json.dumps(inputs)],
        capture_output=True,
        text=True,
        env=env,
        timeout=1500,
    )
    steps = {}
    for line in proc.stdout.splitlines():
        if line.startswith("STEP "):
            rec = json.loads(line[5:])
            steps[rec["label"]] = rec
    return steps, proc, inputs


OPERATOR_STEPS = [
    "add_analytic_metric",
    "trace eq13",
    "report",
    "add_glyphs",
    "add_glyphs in place",
    "smooth_metric",
    "export_metric",
    "frame_for_render",
    "clear",
    "import exported",
    "import MMG fluid",
    "import MMG",
    "trace MMG",
    "hessian_metric MMG",
    "import SU2 transonic",
    "trace SU2 transonic",
    "trace SU2 graded",
    "import SU2 laminar",
    "import msh",
    "trace msh",
    "import pos_triangles",
    "trace pos_triangles",
    "import pos_points",
    "trace pos_points",
    "import vtu",
    "trace vtu",
    "import vtk",
    "trace vtk",
    "import portrait",
    "trace portrait",
    "tensor_surfaces",
    "clear_numba_cache",
]


def test_runs_to_the_end_without_a_traceback(blender_run):
    steps, proc, _ = blender_run
    tail = f"exit {proc.returncode}\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    assert proc.returncode == 0 and "done" in steps, tail
    assert "Traceback" not in proc.stdout + proc.stderr, tail


def test_the_environment_is_blenders(blender_run):
    """Only bpy's own packages in the venv: what the extension needs, it brings as wheels."""
    steps, proc, _ = blender_run
    install = steps["install"]
    assert install["result"] == ["FINISHED"] and install["enabled"], proc.stdout[-3000:]
    # installed wheels: everything but scipy (not needed, not bundled)
    assert install["importable"] == {
        "scipy": False,
        "meshio": True,
        "PIL": True,
        "matplotlib": True,
        "tqdm": True,
        "numba": True,
    }


def test_background_compile_then_a_quick_first_trace(blender_run):
    """Enable -> warm-up in a thread (progress rising to 100 %) -> the first Trace of eq13 at
    its defaults (7 × 9 units, 71 × 91 vertices) compiles nothing and loads no kernel the
    warm-up did not (the grid-field topology kernels once did: 2.3 s): a few seconds at most
    here (target 2 s on the reference machine, measured by scripts/bench_blender_python.py)."""
    steps, proc, _ = blender_run
    warm = steps["warm-up"]
    assert warm["error"] == "None" and warm["monotone"] and warm["samples"] > 0, warm
    first = steps["first trace"]
    assert first["result"] == ["FINISHED"] and first["points"] > 1000, first
    assert first["compiled"] == [], first
    assert first["seconds"] < 10, first


@pytest.mark.parametrize("label", OPERATOR_STEPS)
def test_every_operator_finishes(blender_run, label):
    steps, proc, _ = blender_run
    assert label in steps, f"step {label!r} never ran:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    rec = steps[label]
    assert rec["result"] == ["FINISHED"], rec
    if label.startswith(("import", "add_analytic")):
        assert len(rec["new"]) == 1, rec
    if label.startswith("trace") and label != "trace SU2 graded":  # that one replaces the raw trace's curves
        assert {n.split(" ")[-1] for n in rec["new"]} >= {"major", "minor"}, rec
    if label.startswith("trace"):
        pts = steps[label + " points"]
        assert pts["points"] == pts["last_points"] > 50, pts
    if label == "report":
        assert steps["report file"]["size"] > 10_000, steps["report file"]
    if label == "add_glyphs":
        assert rec["new"] == ["eq13 glyphs"], rec
    if label in ("add_glyphs in place", "smooth_metric", "hessian_metric MMG", "frame_for_render"):
        assert rec["changed"] or rec["new"], rec
    if label == "tensor_surfaces":
        assert len(rec["new"]) >= 1, rec


def test_gradation_bounds_the_growth_the_panel_measures(blender_run):
    """The panel's Gradation in Blender's own Python: the note names it, and the share of the
    spacing samples where the metric's sizes grow by at most 1.3 per metric unit (Last Run panel)
    rises above the raw metric's (SU2 transonic, the same size scale)."""
    raw, graded = blender_run[0]["SU2 raw quality"], blender_run[0]["SU2 graded quality"]
    assert "gradation" not in raw["message"] and "gradation 1.3: " in graded["message"], (raw, graded)
    assert 0.0 < raw["slow_share"] < 0.9 and graded["slow_share"] > raw["slow_share"] + 0.05, (raw, graded)
    assert 0.0 < graded["band_slow"] <= 1.0 and 0.0 < graded["band"] <= 1.0, graded


def test_export_writes_the_metric_and_the_mesh(blender_run):
    steps, _, _ = blender_run
    assert steps["export_metric files"]["files"] == ["eq13.mesh", "eq13.sol"]


@pytest.mark.parametrize("key", ["empty_vtk", "garbage_msh", "garbage_vtu", "text_png", "truncated_mesh"])
def test_bad_input_is_a_report_and_the_scene_is_unchanged(blender_run, key):
    steps, _, inputs = blender_run
    rec = steps[f"bad {key}"]
    assert rec["result"] in (["CANCELLED"], ["RAISED"]), rec
    assert not rec["changed"] and not rec["new"], rec
    name = Path(inputs["bad"][key]).name
    assert rec["error"] is not None and name in rec["error"] and "Traceback" not in rec["error"], rec


@pytest.mark.parametrize(
    "label, words",
    [
        ("bad hessian_of", ["__import__"]),
        ("bad trace non-SPD", ["view_tt", "metric", "positive-definite"]),
        ("bad tensor_surfaces hr", ["0.1+*r"]),
        ("bad tensor_surfaces file", ["no_such_grid.npz"]),
        ("bad export_metric folder", ["no_such_folder"]),
        ("bad gradation", ["Gradation must be 0 (off) or a factor above 1", "0.5"]),
    ],
)
def test_bad_input_to_other_operators_is_a_report_naming_it(blender_run, label, words):
    rec = blender_run[0][label]
    assert rec["result"] == ["RAISED"] and not rec["changed"] and not rec["new"], rec
    assert all(w in rec["error"] for w in words) and "unexpected" not in rec["error"], rec
