"""Golden outputs: refactorings and speed-ups must not change what the engine computes.

Each case runs the command line as a user does and hashes every array of the ``.npz`` it writes
(the ``meta`` JSON minus its timings and input folders too). The hashes live in ``tests/golden/outputs.json``.
A change that alters output on purpose updates them in the same commit, saying why:

    .venv/bin/python tests/test_golden.py --update

The comparison is exact, so the cases run with the host CPU's extensions out of the picture
(``helpers.pinned_environment``): numba compiles for a generic x86-64, numpy, OpenBLAS and glibc's libm
take their baseline code paths. Without that, a machine with AVX-512 and one with only AVX2 (or
FMA) round differently in the last place, and a tracer amplifies one ulp into other lines: the
hashes made on one CI machine failed on the next. The file is valid for x86-64 Linux with the
pinned numpy, numba and llvmlite; a case that fails lists the arrays that differ.
"""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from helpers import pinned_environment  # noqa: E402

from scripts.shared_data import shared_data_dir  # noqa: E402

DATA = shared_data_dir()
GOLDEN = Path(__file__).parent / "golden" / "outputs.json"

CASES = {
    "eq13": ["trace", "eq13"],
    "eq12": ["trace", "eq12"],
    "eq12_paper": ["trace", "eq12", "--preset", "paper"],
    "mmg": ["trace", str(DATA / "mmg_naca_supersonic" / "naca-multiSols.mesh"), "--hessian-of", "norm(f1)/f4"],
    "su2": ["trace", str(DATA / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"), "--hessian-of", "mach"],
    "portrait": [
        "trace",
        str(DATA / "riemann_portrait" / "Georg_Friedrich_Bernhard_Riemann.jpeg"),
        "--size-scale",
        "4",
    ],
    "topology_su2": [
        "topology",
        str(DATA / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"),
        "--hessian-of",
        "mach",
    ],
    "surfaces": ["surfaces", "spherical", "--resolution", "16"],
}


def _is_timing(name):
    return "time" in name.lower() or "timing" in name.lower()


def _meta_without_timings(text):
    """The meta JSON without timings, and with absolute paths cut to their file name.

    The shared data sits in another folder on CI than on a developer's machine (a fresh clone
    is checked out elsewhere), so an input file's folder is not part of what the engine computes.
    """

    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if not _is_timing(k)}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        if isinstance(obj, str) and os.path.isabs(obj):
            return Path(obj).name
        return obj

    return json.dumps(strip(json.loads(text)), sort_keys=True)


def _is_json(text):
    try:
        return isinstance(json.loads(text), (dict, list))
    except ValueError:
        return False


def array_hashes(path):
    """{array name: sha256 of its dtype, shape and bytes} of an .npz (meta without timings)."""
    out = {}
    with np.load(path, allow_pickle=False) as data:
        for name in sorted(data.files):
            if _is_timing(name):
                continue
            arr = data[name]
            if arr.dtype.kind == "U" and arr.ndim == 0 and _is_json(str(arr)):
                blob = _meta_without_timings(str(arr)).encode()
            else:
                blob = f"{arr.dtype.str}{arr.shape}".encode() + np.ascontiguousarray(arr).tobytes()
            out[name] = hashlib.sha256(blob).hexdigest()[:16]
    return out


def run_case(name, folder, env=None):
    out = Path(folder) / f"{name}.npz"
    env = pinned_environment() if env is None else env
    cmd = [sys.executable, "-m", "engine", *CASES[name], "-o", str(out)]
    if CASES[name][0] == "trace":
        cmd.append("--quiet")
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stderr[-3000:]}"
    return array_hashes(out)


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_output(name, tmp_path):
    golden = json.loads(GOLDEN.read_text())
    assert name in golden, f"no golden hashes for {name}: run tests/test_golden.py --update"
    got = run_case(name, tmp_path)
    differ = sorted(k for k in set(got) | set(golden[name]) if got.get(k) != golden[name].get(k))
    assert not differ, f"{name}: arrays differ from the golden output: {differ}"


def test_hashes_see_a_one_ulp_change(tmp_path):
    a = tmp_path / "a.npz"
    b = tmp_path / "b.npz"
    x = np.linspace(0.0, 1.0, 7)
    np.savez(a, x=x)
    np.savez(b, x=np.nextafter(x, 2.0))
    assert array_hashes(a)["x"] != array_hashes(b)["x"]


def test_the_pinned_environment_hides_the_host_cpu():
    probe = (
        "from numpy.core._multiarray_umath import __cpu_dispatch__ as d, __cpu_features__ as f\n"
        "from numba.core import config\n"
        "print([x for x in d if f[x]], config.CPU_NAME, repr(config.CPU_FEATURES))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=pinned_environment(), timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["[]", "generic", "''"], proc.stdout


if __name__ == "__main__" and "--update" in sys.argv:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        hashes = {name: run_case(name, tmp) for name in sorted(CASES)}
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
    print(f"{GOLDEN}: {len(hashes)} cases")
