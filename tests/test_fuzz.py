"""The fuzz corpus of issue 17: hostile inputs through the CLI, one regression case per row.

Every input is generated here, in tmp_path (no committed binaries). Each bad input must give
what the README promises: exit code 2, one ``error:`` line naming the problem and the file
(or the option), no traceback, nothing written, every input byte-identical afterwards, within a
wall-time and memory limit. Ctrl-C gives "interrupted" and exit 130. A property-based test
(hypothesis) feeds random small meshes and tensors, degenerate and extreme ones included, to
the engine: it must raise one of the engine's own errors or return a result, nothing else.
"""

import hashlib
import os
import signal
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
WALL_LIMIT = 30.0  # seconds per CLI run (startup with a warm numba cache is about 1 s)
RSS_LIMIT_MB = 1500  # peak resident memory of the CLI process


# ----------------------------------------------------------------------------------------------
# input writers
# ----------------------------------------------------------------------------------------------
def write_medit(d, stem, vertices, triangles, tensors=None, tri_text=None):
    """``stem.mesh`` (+ ``stem.sol`` with one tensor field when ``tensors`` is given)."""
    lines = ["MeshVersionFormatted 2", "Dimension 2", "Vertices", str(len(vertices))]
    lines += [f"{x!r} {y!r} 0" for x, y in vertices]
    lines += ["Triangles", str(len(tri_text) if tri_text is not None else len(triangles))]
    if tri_text is not None:
        lines += tri_text
    else:
        lines += [f"{a + 1} {b + 1} {c + 1} 0" for a, b, c in triangles]
    lines += ["End"]
    mesh = d / f"{stem}.mesh"
    mesh.write_text("\n".join(lines) + "\n")
    if tensors is not None:
        t = np.asarray(tensors, np.float64).reshape(-1, 3)
        sol = ["MeshVersionFormatted 2", "Dimension 2", "SolAtVertices", str(len(t)), "1 3"]
        sol += [" ".join(repr(float(v)) for v in row) for row in t]
        sol += ["End"]
        (d / f"{stem}.sol").write_text("\n".join(sol) + "\n")
    return mesh


def unit_square(d, stem, tensor, n=2):
    """An n x n vertex grid on the unit square, the same tensor at every vertex."""
    xs = np.linspace(0.0, 1.0, n)
    v = [(float(x), float(y)) for y in xs for x in xs]
    t = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            t += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return write_medit(d, stem, v, t, [tensor] * len(v))


def collinear_mesh(d):
    v = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]
    return write_medit(d, "flat", v, [(0, 1, 2), (1, 2, 3)], [(1.0, 0.0, 2.0)] * 4)


def collinear_pos(d):
    p = d / "line.pos"
    body = "".join(f"TP({i}, 0, 0){{1, 0, 0, 0, 2, 0, 0, 0, 1}};\n" for i in range(10))
    p.write_text('View "metric" {\n' + body + "};\n")
    return p


def tensor_pos(d, n=6):
    """A valid TT tensor view on an n x n grid of the unit square."""
    xs = np.linspace(0.0, 1.0, n)
    recs = []
    for j in range(n - 1):
        for i in range(n - 1):
            p = [(xs[i], xs[j]), (xs[i + 1], xs[j]), (xs[i + 1], xs[j + 1]), (xs[i], xs[j + 1])]
            for tri in ((p[0], p[1], p[2]), (p[0], p[2], p[3])):
                xyz = ", ".join(f"{x!r}, {y!r}, 0" for x, y in tri)
                vals = ", ".join(["100, 0, 0, 0, 400, 0, 0, 0, 1"] * 3)
                recs.append(f"TT({xyz}){{{vals}}};")
    return 'View "metric" {\n' + "\n".join(recs) + "\n};\n"


def truncated_pos(d):
    text = tensor_pos(d)
    p = d / "cut.pos"
    p.write_text(text[: len(text) // 2])
    return p


def su2_bad_triangle(d):
    """A 3-point .su2 whose triangle names point 7, with a restart holding Mach."""
    p = d / "bad.su2"
    p.write_text("NDIME= 2\nNELEM= 1\n5 0 1 7 0\nNPOIN= 3\n0.0 0.0 0\n1.0 0.0 1\n0.0 1.0 2\nNMARK= 0\n")
    (d / "bad.csv").write_text('"PointID","x","y","Mach"\n0,0.0,0.0,0.5\n1,1.0,0.0,0.7\n2,0.0,1.0,0.9\n')
    return p


def png_bytes(width, height, rows):
    """A greyscale 8-bit PNG; ``rows(j)`` gives row j's bytes (streamed, so huge images are cheap)."""

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    comp = zlib.compressobj(9)
    parts = []
    for j in range(height):
        parts.append(comp.compress(b"\0" + rows(j)))
    parts.append(comp.flush())
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", b"".join(parts)) + chunk(b"IEND", b"")


def textured_png(d, name, width, height):
    """Grey levels of a smooth periodic texture (compresses well, nontrivial Hessian)."""
    period = 64
    x = np.arange(width)
    base = [
        (128 + 100 * np.sin(2 * np.pi * (x / period + j / (2 * period)))).astype(np.uint8).tobytes()
        for j in range(2 * period)
    ]
    p = d / name
    p.write_bytes(png_bytes(width, height, lambda j: base[j % (2 * period)]))
    return p


def black_png(d, name, width, height):
    row = bytes(width)
    p = d / name
    p.write_bytes(png_bytes(width, height, lambda j: row))
    return p


# ----------------------------------------------------------------------------------------------
# running the CLI
# ----------------------------------------------------------------------------------------------
def _env():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
    return env


def run_cli(args, cwd, timeout=120):
    """(exit code, stdout, stderr, wall seconds, peak RSS in MB) of ``python -m engine ARGS``."""
    out_path, err_path = Path(cwd) / ".stdout", Path(cwd) / ".stderr"
    with open(out_path, "w") as fo, open(err_path, "w") as fe:
        t0 = time.perf_counter()
        p = subprocess.Popen(
            [sys.executable, "-m", "engine", *map(str, args)], cwd=cwd, env=_env(), stdout=fo, stderr=fe
        )
        deadline = t0 + timeout
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                pid, status, usage = os.wait4(p.pid, 0)
                break
            time.sleep(0.02)
        wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    stdout, stderr = out_path.read_text(), err_path.read_text()
    out_path.unlink()
    err_path.unlink()
    return p.returncode, stdout, stderr, wall, usage.ru_maxrss / 1024.0


def snapshot(root):
    """Every file under ``root``: path -> sha256 (symbolic links: their target)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
            p = os.path.join(dirpath, name)
            rel = os.path.relpath(p, root)
            if name in (".stdout", ".stderr"):
                continue
            if os.path.islink(p):
                out[rel] = "link -> " + os.readlink(p)
            else:
                with open(p, "rb") as f:
                    out[rel] = hashlib.sha256(f.read()).hexdigest()
    return out


def expect_clean_error(tmp_path, args, pattern, names, wall_limit=WALL_LIMIT):
    """Run the CLI on prepared inputs and check every promise for a bad input."""
    import re

    before = snapshot(tmp_path)
    code, out, err, wall, rss = run_cli(args, tmp_path)
    assert "Traceback" not in err, err
    assert code == 2, (code, err[-2000:])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) >= 1 and lines[-1].startswith("error: "), err[-2000:]
    message = lines[-1]
    assert re.search(pattern, message), (pattern, message)
    for name in names:
        assert name in message, (name, message)
    assert snapshot(tmp_path) == before, "an input changed or an output was written"
    assert wall < wall_limit, f"{wall:.1f} s"
    assert rss < RSS_LIMIT_MB, f"{rss:.0f} MB"
    return message


# ----------------------------------------------------------------------------------------------
# the table of issue 17 (row numbers in the ids)
# ----------------------------------------------------------------------------------------------
CASES = {
    # 1: all triangles collinear (zero area), trace and topology
    "1-trace-collinear-mesh": (
        lambda d: ["trace", collinear_mesh(d), "-o", "out.npz"],
        r"all 2 triangles have zero area",
        ["flat.mesh"],
    ),
    "1-topology-collinear-mesh": (
        lambda d: ["topology", collinear_mesh(d), "-o", "out.npz"],
        r"all 2 triangles have zero area",
        ["flat.mesh"],
    ),
    # 2: Gmsh .pos with 10 collinear TP points
    "2-pos-collinear-points": (lambda d: ["trace", collinear_pos(d), "-o", "out.npz"], r"(?i)collinear", ["line.pos"]),
    # 3: .su2 triangle naming point 7 of 3
    "3-su2-point-out-of-range": (
        lambda d: ["trace", su2_bad_triangle(d), "--hessian-of", "Mach", "-o", "out.npz"],
        r"bad\.su2:3: element 0 \(a triangle\) uses point 7, but the file has 3 points",
        ["bad.su2"],
    ),
    # 4: a 400-digit integer in the expression
    "4-expression-huge-integer": (
        lambda d: ["trace", unit_square(d, "m", (100.0, 0.0, 400.0), n=4), "--hessian-of", "1" * 400, "-o", "out.npz"],
        r"too large for a float",
        ["m.mesh", "--hessian-of"],
    ),
    # 5: very long / deep expressions
    "5-expression-20000-terms": (
        lambda d: [
            "trace",
            unit_square(d, "m", (100.0, 0.0, 400.0), n=4),
            "--hessian-of",
            " + ".join(["f0"] * 20000),
            "-o",
            "out.npz",
        ],
        r"longer than 1000 characters",
        ["m.mesh", "--hessian-of"],
    ),
    "5-expression-100000-minus": (
        lambda d: [
            "trace",
            unit_square(d, "m", (100.0, 0.0, 400.0), n=4),
            "--hessian-of=" + "-" * 100000 + "f0",
            "-o",
            "out.npz",
        ],
        r"longer than 1000 characters",
        ["m.mesh", "--hessian-of"],
    ),
    "5-expression-3000-powers": (
        lambda d: [
            "trace",
            unit_square(d, "m", (100.0, 0.0, 400.0), n=4),
            "--hessian-of",
            "f0" + "**f0" * 3000,
            "-o",
            "out.npz",
        ],
        r"longer than 1000 characters",
        ["m.mesh", "--hessian-of"],
    ),
    "5-expression-deep-but-short": (
        lambda d: [
            "trace",
            unit_square(d, "m", (100.0, 0.0, 400.0), n=4),
            "--hessian-of=" + "-" * 990 + "f0[0]",
            "-o",
            "out.npz",
        ],
        r"nested too deeply",
        ["m.mesh", "--hessian-of"],
    ),
    # 6: a 13500 x 13500 black PNG (Pillow's decompression bomb)
    "6-png-decompression-bomb": (
        lambda d: ["trace", black_png(d, "bomb.png", 13500, 13500), "-o", "out.npz"],
        r"13500 x 13500 = .* pixels; the limit is .*--max-pixels",
        ["bomb.png"],
    ),
    # 7: seeds outside 0 .. 2^63 - 1
    "7-seed-2^70": (
        lambda d: ["trace", "eq13", "--seed", str(2**70), "-o", "out.npz"],
        r"seed must be an integer in 0 \.\. 2\^63 - 1",
        ["1180591620717411303424"],
    ),
    "7-seed-2^63": (
        lambda d: ["trace", "eq13", "--seed", str(2**63), "-o", "out.npz"],
        r"seed must be an integer in 0 \.\. 2\^63 - 1",
        [str(2**63)],
    ),
    # 9: meshio's sys.exit on garbage
    "9-garbage-vtu": (
        lambda d: ["trace", _write(d / "garbage.vtu", b"\x07garbage<xml oops" * 50), "-o", "out.npz"],
        r"cannot be read as vtu",
        ["garbage.vtu"],
    ),
    "9-empty-vtk": (
        lambda d: ["trace", _write(d / "empty.vtk", b""), "-o", "out.npz"],
        r"cannot be read as vtk \(Illegal VTK header",
        ["empty.vtk"],
    ),
    "9-garbage-msh": (
        lambda d: ["trace", _write(d / "garbage.msh", b"hello world\nthis is not gmsh\n"), "-o", "out.npz"],
        r"cannot be read as gmsh",
        ["garbage.msh"],
    ),
    # 10: tiny size scale on an analytic metric
    "10-size-scale-1e-9": (
        lambda d: ["trace", "eq13", "--size-scale", "1e-9", "-o", "out.npz"],
        r"about 9\.4\de\+20 unit cells .*the limit is 50000.*--size-scale.*--max-cells",
        ["eq13"],
    ),
    # 11: isotropic h = 1e-6 on the unit square
    "11-isotropic-h-1e-6": (
        lambda d: ["trace", unit_square(d, "iso", (1e12, 0.0, 1e12)), "-o", "out.npz"],
        r"about 1e\+12 unit cells.*--max-cells",
        ["iso.mesh"],
    ),
    # 12: very anisotropic sizes on the unit square
    "12-h1-1e-5-h2-0.1": (
        lambda d: ["trace", unit_square(d, "aniso", (1e10, 0.0, 100.0)), "-o", "out.npz"],
        r"about 1e\+06 unit cells.*--max-cells",
        ["aniso.mesh"],
    ),
    "12-h1-1e-8-h2-1": (
        lambda d: ["trace", unit_square(d, "aniso", (1e16, 0.0, 1.0)), "-o", "out.npz"],
        r"about 1e\+08 unit cells.*--max-cells",
        ["aniso.mesh"],
    ),
    # 13: Gaussian sigma far beyond the image
    "13-image-sigma-1e6": (
        lambda d: ["trace", textured_png(d, "small.png", 64, 48), "--image-sigma", "1e6", "-o", "out.npz"],
        r"--image-sigma 1e\+06 px is larger than the image \(64 x 48 px\)",
        ["small.png"],
    ),
    "13-image-sigma-work": (
        lambda d: ["trace", textured_png(d, "wide.png", 1500, 1500), "--image-sigma", "1000", "-o", "out.npz"],
        r"pixel-taps per filter pass; the limit is .*--max-filter-work",
        ["wide.png"],
    ),
    # 14: steps and iterations that never end
    "14-max-step-1e-12": (
        lambda d: ["trace", "eq13", "--max-step", "1e-12", "-o", "out.npz"],
        r"--max-step 1e-12 .*--max-cells",
        ["eq13"],
    ),
    "14-smooth-1e8": (
        lambda d: ["convert", unit_square(d, "m", (100.0, 0.0, 400.0), n=8), "out.mesh", "--smooth", "100000000"],
        r"--smooth 100000000 on 64 vertices .*--max-smooth-work",
        ["m.mesh"],
    ),
    # 15: an 8000 x 8000 textured PNG
    "15-png-8000x8000": (
        lambda d: ["trace", textured_png(d, "big.png", 8000, 8000), "-o", "out.npz"],
        r"8000 x 8000 = 6\.4e\+07 pixels; the limit is 4e\+06.*--max-pixels",
        ["big.png"],
    ),
    # 16: never write over an input (same path, companion file, links)
    "16-convert-onto-itself": (
        lambda d: ["convert", unit_square(d, "m", (100.0, 0.0, 400.0)), d / "m.mesh", "--size-scale", "2"],
        r"this output is the input file .*overwrite",
        ["m.mesh"],
    ),
    "16-convert-onto-its-sol": (
        lambda d: ["convert", unit_square(d, "m", (100.0, 0.0, 400.0)), d / "m.sol"],
        r"this output is the input file .*overwrite",
        ["m.sol"],
    ),
    "16-convert-companion-hard-link": (
        lambda d: _hard_link_case(d),
        r"this output is the input file .*overwrite",
        ["alias.sol", "m.sol"],
    ),
    "16-trace-onto-symlinked-input": (
        lambda d: _symlink_case(d),
        r"this output is the input file .*overwrite",
        ["link.png", "small.png"],
    ),
    # 17: a .pos cut in half (no closing };)
    "17-pos-truncated": (
        lambda d: ["trace", truncated_pos(d), "-o", "out.npz"],
        r"(?i)truncated|unclosed|ends",
        ["cut.pos"],
    ),
    # Smaller: vertices numbered as the file counts them (Medit from 1)
    "S-medit-vertex-numbered-from-1": (
        lambda d: ["trace", _non_spd_vertex_3(d), "-o", "out.npz"],
        r"the first is at vertex 3 \(x, y\) = \(1, 1\)",
        ["nanv.mesh"],
    ),
    "S-non-integer-triangle-index": (
        lambda d: [
            "trace",
            write_medit(
                d,
                "frac",
                [(0, 0), (1, 0), (1, 1), (0, 1)],
                [],
                [(1.0, 0.0, 2.0)] * 4,
                tri_text=["1 2 3 0", "1 3.5 4 0"],
            ),
            "-o",
            "out.npz",
        ],
        r"frac\.mesh:12: triangle 2: vertex number '3\.5' is not an integer",
        ["frac.mesh"],
    ),
    "S-non-manifold-names-the-file": (
        lambda d: [
            "trace",
            write_medit(
                d,
                "nm",
                [(0, 0), (1, 0), (1, 1), (0, 1), (2, 0.5)],
                [(0, 1, 2), (0, 2, 3), (0, 2, 4)],
                [(1.0, 0.0, 2.0)] * 5,
            ),
            "-o",
            "out.npz",
        ],
        r"edge between vertices 1 and 3 is shared by more than two triangles",
        ["nm.mesh"],
    ),
    "S-vertex-at-1e300": (
        lambda d: [
            "trace",
            write_medit(d, "far", [(0, 0), (1e300, 0), (0, 1)], [(0, 1, 2)], [(1.0, 0.0, 2.0)] * 3),
            "-o",
            "out.npz",
        ],
        r"unit cells.*--max-cells",
        ["far.mesh"],
    ),
}

XFAIL = {}


def _write(path, data):
    path.write_bytes(data)
    return path


def _non_spd_vertex_3(d):
    t = [(1.0, 0.0, 2.0)] * 4
    t[2] = (1.0, 0.0, -1.0)  # the third vertex in the file: vertex 3 as Medit counts
    return write_medit(d, "nanv", [(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 1, 2), (0, 2, 3)], t)


def _hard_link_case(d):
    mesh = unit_square(d, "m", (100.0, 0.0, 400.0))
    os.link(d / "m.sol", d / "alias.sol")  # convert m.mesh alias.mesh would write alias.sol
    return ["convert", mesh, d / "alias.mesh"]


def _symlink_case(d):
    png = textured_png(d, "small.png", 64, 48)
    os.symlink(png, d / "link.png")
    return ["trace", png, "-o", d / "link.png"]


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_names_the_problem_writes_nothing_and_leaves_inputs_alone(tmp_path, case, request):
    if case in XFAIL:
        request.applymarker(pytest.mark.xfail(reason=XFAIL[case], strict=False))
    build, pattern, names = CASES[case]
    d = tmp_path / "in"
    d.mkdir()
    args = build(d)
    expect_clean_error(tmp_path, args, pattern, names)


# ----------------------------------------------------------------------------------------------
# what the bounds and scale-relative checks must still accept
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("stem, tensor", [("huge", (1e300, 0.0, 1e300)), ("tiny", (1e-300, 0.0, 1e-300))])
def test_huge_and_tiny_spd_tensors_are_spd(tmp_path, stem, tensor):
    mesh = unit_square(tmp_path, stem, tensor)
    code, out, err, wall, rss = run_cli(["convert", mesh, "out.sol"], tmp_path)
    assert code == 0, err
    assert (tmp_path / "out.sol").is_file()


def test_sizes_larger_than_the_domain_get_a_note_that_does_not_contradict_itself(tmp_path):
    mesh = unit_square(tmp_path, "big", (1e-2, 0.0, 1e-4))  # h1 = 10, h2 = 100 on the unit square
    code, out, err, wall, rss = run_cli(["trace", mesh, "-o", "out.npz", "--quiet"], tmp_path)
    assert code == 0, err
    notes = [ln for ln in err.splitlines() if ln.startswith("note: ")]
    assert any("unit cells" in n and "--size-scale" in n for n in notes), err
    assert not any("isotropic" in n for n in notes), err


def test_the_limits_are_options(tmp_path):
    code, out, err, wall, rss = run_cli(["trace", "eq13", "--max-cells", "100", "-o", "a.npz"], tmp_path)
    assert code == 2 and "about 945 unit cells" in err and "--max-cells" in err, err
    assert not (tmp_path / "a.npz").exists()
    code, out, err, wall, rss = run_cli(
        ["trace", "eq13", "--size-scale", "0.1", "--max-cells", "1e6", "--quiet", "--max-step", "0.25", "-o", "b.npz"],
        tmp_path,
    )
    assert code == 0 and (tmp_path / "b.npz").is_file(), err


# ----------------------------------------------------------------------------------------------
# row 8: Ctrl-C
# ----------------------------------------------------------------------------------------------
def _trace_with_sitecustomize(tmp_path, source):
    """``python -m engine trace eq13 -o x.npz`` in ``tmp_path`` with ``source`` as its
    sitecustomize (loaded before the engine runs): the completed process."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(source)
    env = _env()
    env["PYTHONPATH"] = os.pathsep.join([str(hook), str(ROOT)])
    p = subprocess.run(
        [sys.executable, "-m", "engine", "trace", "eq13", "-o", str(tmp_path / "x.npz")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return p


def test_ctrl_c_ending_a_string_exec_exits_130(tmp_path):
    """A KeyboardInterrupt that ends a string exec() (numba builds functions that way while it
    imports) leaves CPython's "unhandled KeyboardInterrupt" flag set though the CLI catches it;
    under ``python -m`` a normal exit then dies by SIGINT (-2). The race the timed Ctrl-C test
    met once in CI (a SIGINT inside numba's import), made deterministic: a sitecustomize makes
    the trace command raise it from a string exec."""
    p = _trace_with_sitecustomize(
        tmp_path,
        "import engine.cli.trace as t\n\n\ndef run(args):\n    exec('raise KeyboardInterrupt')\n\n\nt.run = run\n",
    )
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.rstrip().endswith("interrupted") and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "x.npz").exists()


def test_ctrl_c_inside_a_constructor_prints_no_destructor_traceback(tmp_path):
    """The timed Ctrl-C test met this in a run (delay 0.8 s): the interrupt landed while
    llvmlite built an ObjectRef, whose __del__ then failed when the traceback was freed, and
    Python printed "Exception ignored in ... Traceback" after "interrupted". Made deterministic:
    a sitecustomize makes the trace command interrupt itself holding such an object."""
    p = _trace_with_sitecustomize(
        tmp_path,
        "import engine.cli.trace as t\n\n\n"
        "class HalfBuilt:\n    def __del__(self):\n        self.missing_attribute\n\n\n"
        "def run(args):\n    obj = HalfBuilt()\n    raise KeyboardInterrupt\n\n\nt.run = run\n",
    )
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.rstrip().endswith("interrupted") and "Traceback" not in p.stderr, p.stderr


@pytest.mark.parametrize(
    "raising",
    [
        # CPython, a Ctrl-C inside a class body's __set_name__ (numpy importing platform)
        'raise RuntimeError("Error calling __set_name__") from KeyboardInterrupt()',
        # an extension module whose initialisation was interrupted (numba's _helperlib)
        "try:\n        raise KeyboardInterrupt\n    except KeyboardInterrupt:\n"
        '        raise ImportError("numpy._core.multiarray failed to import")',
        # numba, a Ctrl-C while a kernel's wrapper boxed its result (the tracer, in CI)
        'raise SystemError("returned a result with an exception set") from KeyboardInterrupt()',
    ],
    ids=["runtime-error", "import-error", "system-error"],
)
def test_ctrl_c_wrapped_by_the_code_it_landed_in_exits_130(tmp_path, raising):
    """The timed Ctrl-C test met all three in one CI run (delays 0.3, 0.8, 1.5 s): the
    interrupt arrived as another exception whose cause or context is the KeyboardInterrupt,
    and the CLI printed its traceback and exited 1. Made deterministic here."""
    p = _trace_with_sitecustomize(
        tmp_path,
        f"import engine.cli.trace as t\n\n\ndef run(args):\n    {raising}\n\n\nt.run = run\n",
    )
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.rstrip().endswith("interrupted") and "Traceback" not in p.stderr, p.stderr


def test_ctrl_c_that_numpy_prints_and_replaces_by_a_bare_import_error_exits_130(tmp_path):
    """The timed Ctrl-C test met this in a fresh-clone CI run (delay 0.3 s): the interrupt
    landed in numpy's C ``import_array`` while numba imported ``_helperlib``, which printed it
    through ``sys.excepthook`` (a "Traceback ... KeyboardInterrupt" on stderr) and raised an
    ImportError chained to nothing, so the CLI printed that too and exited 1. Made
    deterministic: a sitecustomize makes the trace command do what import_array does."""
    p = _trace_with_sitecustomize(
        tmp_path,
        "import sys\nimport engine.cli.trace as t\n\n\ndef run(args):\n"
        "    try:\n        raise KeyboardInterrupt\n    except KeyboardInterrupt:\n"
        "        sys.excepthook(*sys.exc_info())  # PyErr_Print\n"
        "    raise ImportError('numpy._core.multiarray failed to import')\n\n\nt.run = run\n",
    )
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.rstrip().endswith("interrupted") and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "x.npz").exists()


def test_the_quick_exit_still_runs_atexit_handlers_and_flushes_output(tmp_path):
    """``python -m engine`` ends with ``os._exit`` (no interpreter teardown, engine/__main__.py):
    what a normal exit does that matters must still happen: an exit handler registered during
    the run runs, and output still in the buffers (stdout to a pipe, no newline) arrives."""
    flag = tmp_path / "atexit-ran"
    p = _trace_with_sitecustomize(
        tmp_path,
        "import atexit, sys\nimport engine.cli.trace as t\n\n\n"
        f"def run(args):\n    atexit.register(lambda: open({str(flag)!r}, 'w').close())\n"
        "    sys.stdout.write('buffered, no newline')\n    return 3\n\n\nt.run = run\n",
    )
    assert p.returncode == 3, (p.returncode, p.stderr)
    assert p.stdout == "buffered, no newline", p.stdout
    assert flag.exists()


def test_the_console_script_exits_as_python_m_engine_does(tmp_path):
    """``metric-pseudomesh`` (engine.cli:console_main, pyproject.toml) ends the same quick way:
    its output and exit code as ``python -m engine``'s, exit handlers run."""
    code = (
        "import atexit, sys\n"
        "atexit.register(lambda: print('handler ran'))\n"
        "sys.argv = ['metric-pseudomesh', 'list']\n"
        "from engine.cli import console_main\n"
        "console_main()\n"
        "print('not reached')\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=120
    )
    ref = subprocess.run(
        [sys.executable, "-m", "engine", "list"], cwd=tmp_path, env=_env(), capture_output=True, text=True
    )
    assert p.returncode == ref.returncode == 0, p.stderr
    assert p.stdout == ref.stdout + "handler ran\n"


def test_a_real_error_with_no_interrupt_behind_it_still_fails_loudly(tmp_path):
    p = _trace_with_sitecustomize(
        tmp_path, "import engine.cli.trace as t\n\n\ndef run(args):\n    raise SystemError('boom')\n\n\nt.run = run\n"
    )
    assert p.returncode == 1 and "SystemError: boom" in p.stderr, (p.returncode, p.stderr)


@pytest.mark.parametrize("delay", [0.3, 0.8, 1.5])
def test_ctrl_c_is_a_clean_interrupted_exit_130(tmp_path, delay):
    """SIGINT while numba imports (first second) or while tracing: no traceback, nothing written."""
    out = tmp_path / "x.npz"
    p = subprocess.Popen(
        # size scale 0.15: a 3.8-s run here (0.3 ended in 2.2 s, before the 1.5-s signal, once the
        # first run compiled faster; 0.2, 2.7 s, once the tracer got faster, 2026-12-25): the
        # signal always lands in it
        [
            sys.executable,
            "-m",
            "engine",
            "trace",
            "eq12",
            "--size-scale",
            "0.15",
            "--max-cells",
            "100000",
            "-o",
            str(out),
        ],
        cwd=tmp_path,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=60)
    assert p.returncode != 0, "the run finished before the signal: make it longer"
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    assert stderr.rstrip().endswith("interrupted"), stderr
    assert not out.exists() and not list(tmp_path.glob(".tmp-*"))


# ----------------------------------------------------------------------------------------------
# property-based: random small meshes and tensors, degenerate and extreme ones included
# ----------------------------------------------------------------------------------------------
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_EXTREME = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    1e-300,
    -1e-300,
    1e300,
    -1e300,
    5e-324,
    1e-12,
    1e12,
    float("nan"),
    float("inf"),
    float("-inf"),
]
_coord = st.one_of(st.floats(-3.0, 3.0, allow_nan=False), st.sampled_from([0.0, 1.0, 1e-300, 1e300, -1e300, 1e-9]))
_entry = st.one_of(st.floats(-10.0, 1e4, allow_nan=False), st.sampled_from(_EXTREME))


_GRID = [(float(i % 3) / 2, float(i // 3) / 2) for i in range(9)]
_GRID_TRIS = [(a, a + 1, a + 4) for a in (0, 1, 3, 4)] + [(a, a + 4, a + 3) for a in (0, 1, 3, 4)]
_size = st.one_of(
    st.floats(0.05, 2.0), st.floats(0.05, 2.0), st.floats(1e-3, 1e3), st.sampled_from([1e-150, 1e150, 1e-8, 1e8])
)  # extreme sizes a quarter of the time


@st.composite
def spd_tensor(draw):
    h1, h2 = draw(_size), draw(_size)
    a = draw(st.floats(0.0, 3.2))
    c, s = np.cos(a), np.sin(a)
    l1, l2 = h1**-2.0, h2**-2.0
    return (l1 * c * c + l2 * s * s, (l1 - l2) * c * s, l1 * s * s + l2 * c * c)


@st.composite
def small_metric_meshes(draw):
    """(vertices, triangles, tensors): often a valid 3 x 3 grid of the unit square with SPD
    tensors, otherwise random points, indices (sometimes out of range) and raw entries."""
    grid = draw(st.booleans())
    if grid:
        verts = list(_GRID)
        if draw(st.integers(0, 4)) == 0:  # one vertex moved anywhere (folds, slivers, far away)
            verts[draw(st.integers(0, 8))] = (draw(_coord), draw(_coord))
    else:
        verts = draw(st.lists(st.tuples(_coord, _coord), min_size=3, max_size=9))
    n = len(verts)
    if grid and draw(st.integers(0, 3)) > 0:
        tris = draw(st.lists(st.sampled_from(_GRID_TRIS), min_size=1, max_size=8, unique=True))
    else:
        index = st.integers(-1, n) if draw(st.integers(0, 3)) == 0 else st.integers(0, n - 1)
        tris = draw(st.lists(st.tuples(index, index, index), min_size=1, max_size=8))
    entry = st.tuples(_entry, _entry, _entry) if draw(st.integers(0, 2)) == 0 else spd_tensor()
    if draw(st.booleans()):
        tens = [draw(entry)] * n  # one tensor everywhere (isotropic or not)
    else:
        tens = draw(st.lists(entry, min_size=n, max_size=n))
    return verts, tris, tens


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(small_metric_meshes(), st.sampled_from(["linear", "log"]), st.sampled_from([1.0, 0.3, 1e-6, 1e6]))
def test_random_meshes_give_a_result_or_an_engine_error(case, interpolation, size_scale):
    from engine import trace
    from engine.errors import EngineError
    from engine.fields import P1Field

    verts, tris, tens = case
    try:
        field = P1Field(verts, tris, tens, interpolation=interpolation, size_scale=size_scale, name="random")
        pm = trace(field, max_cells=2000, separatrices=True)
    except EngineError:
        OUTCOMES["error"] += 1
        return
    OUTCOMES["traced"] += 1
    assert pm.n_lines >= 0 and np.isfinite(pm.points).all()


OUTCOMES = {"error": 0, "traced": 0}


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(small_metric_meshes(), st.sampled_from([None, "f0[0]", "f0[0]*f0[2]", "norm(f0)"]), st.sampled_from([0, 3]))
def test_random_medit_files_read_to_a_field_or_an_engine_error(tmp_path_factory, case, hessian_of, smooth):
    from engine.errors import EngineError
    from engine.sources import load_field

    verts, tris, tens = case
    d = tmp_path_factory.mktemp("medit")
    tri_text = [f"{a + 1} {b + 1} {c + 1} 0" for a, b, c in tris]
    path = write_medit(d, "r", verts, [], tens, tri_text=tri_text)
    before = snapshot(d)
    try:
        field = load_field(str(path), hessian_of=hessian_of, smooth=smooth)
        field.unit_cells()
    except EngineError:
        pass
    assert snapshot(d) == before
