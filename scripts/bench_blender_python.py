"""Benchmark of the installed extension in Blender's own Python (``make bench``).

The linux-x64 zip is installed into a fresh Blender user directory of the bpy-only venv
(``make blender-python``; ``MPM_BLENDER_PYTHON`` names its interpreter). Each session (a fresh
process, as a Blender start) enables the extension, starts the background compile as the UI
does, waits until it is ready, then runs the first Trace of eq13 at its defaults (7 × 9 units,
71 × 91 vertices, size scale 1). The first session compiles (empty numba cache); the next ones
load the cache. Prints enable→ready and the first Trace (operator wall time, engine time);
target: first Trace after ready ≤ 2 s. Exit code 1 if missed.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
TARGET_FIRST_TRACE = 2.0
RUNS = 3

SESSION = r"""
import importlib, json, os, sys, time
zip_path, user_dir, install = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
os.environ["BLENDER_USER_RESOURCES"] = user_dir
import bpy
pkg = "bl_ext.user_default.metric_pseudomesh"
t0 = time.perf_counter()
if install:
    bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
else:
    import addon_utils
    addon_utils.enable(pkg, default_set=True)
t_enabled = time.perf_counter() - t0
warmup = importlib.import_module(pkg + ".addon.warmup")
t0 = time.perf_counter()
warmup.start()
while not warmup.ready():
    time.sleep(0.02)
t_ready = time.perf_counter() - t0
bpy.ops.metric_pseudomesh.add_analytic_metric(metric="eq13")
s = bpy.context.scene.metric_pseudomesh
t0 = time.perf_counter()
res = bpy.ops.metric_pseudomesh.trace()
t_trace = time.perf_counter() - t0
print("RESULT " + json.dumps(dict(enable=t_enabled, ready=t_ready, trace=t_trace, engine=s.last_time,
                                  points=s.last_points, result=sorted(res), error=repr(warmup.status()[2]))), flush=True)
os._exit(0)
"""


def blender_python():
    default = Path.home() / ".cache" / "metric-pseudomesh" / "blender-python-5.0.1" / "bin" / "python"
    path = Path(os.environ.get("MPM_BLENDER_PYTHON") or default)
    if not path.is_file():
        sys.exit(f"error: {path}: no bpy-only venv; run `make blender-python`")
    return str(path)


def session(python, zip_path, user_dir, install):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    proc = subprocess.run(
        [python, "-c", SESSION, str(zip_path), str(user_dir), "1" if install else "0"],
        capture_output=True,
        text=True,
        env=env,
        timeout=1200,
    )
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        sys.exit(f"error: session failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("RESULT ") :])


def main():
    import build_extension

    python = blender_python()
    with tempfile.TemporaryDirectory(prefix="mpm-bench-blender-") as tmp:
        tmp = Path(tmp)
        zip_path = build_extension.build(["linux-x64"], tmp / "dist", pythons=("3.11",))[0]
        user = tmp / "user"
        cold = session(python, zip_path, user, install=True)
        warm = [session(python, zip_path, user, install=False) for _ in range(RUNS)]
    print(f"\n{'session':<28}{'enable→ready':>14}{'first Trace':>13}{'engine':>9}{'points':>9}")
    print(
        f"{'first (compiles)':<28}{cold['ready']:>13.2f}s{cold['trace']:>12.2f}s{cold['engine']:>8.2f}s{cold['points']:>9}"
    )
    med = {k: statistics.median(w[k] for w in warm) for k in ("ready", "trace", "engine")}
    print(
        f"{f'later (cache), median of {RUNS}':<28}{med['ready']:>13.2f}s{med['trace']:>12.2f}s{med['engine']:>8.2f}s"
        f"{warm[0]['points']:>9}"
    )
    worst = max([cold["trace"]] + [w["trace"] for w in warm])
    ok = worst <= TARGET_FIRST_TRACE and all(r["result"] == ["FINISHED"] for r in [cold, *warm])
    print(
        f"first Trace after ready: worst {worst:.2f} s, target ≤ {TARGET_FIRST_TRACE:.0f} s: {'ok' if ok else 'MISSED'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
