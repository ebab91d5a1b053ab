"""Binary Medit (.meshb/.solb, libMeshb format) and the fast ASCII Medit path (issue 13, item 3)."""

import os
from pathlib import Path

import numpy as np
import pytest
from helpers import run_engine

from engine.errors import SourceError
from engine.io import medit, meshb, read_source

ROOT = Path(__file__).resolve().parents[1]


def small_mesh():
    """A 3 x 3 vertex grid: 4 triangles and 2 quadrilaterals, vertex references, three fields."""
    xs = np.array([0.0, 0.5, 1.25])
    v = np.array([(x, y) for y in xs for x in xs]) + 1e-3 * np.arange(9)[:, None]
    t = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]])
    q = np.array([[3, 4, 7, 6], [4, 5, 8, 7]])
    refs = np.arange(9) % 3
    m = np.column_stack([1.0 + np.arange(9), 0.1 * np.arange(9), 2.0 + np.arange(9) ** 2])
    fields = [
        ("s", "scalar", np.linspace(-1, 1, 9) / 3),
        ("v", "vector", np.arange(18.0).reshape(9, 2) / 7),
        ("m", "tensor", m),
    ]
    return v, t, q, refs, fields


@pytest.mark.parametrize("version", [1, 2, 3, 4])
@pytest.mark.parametrize("byteorder", ["little", "big"])
def test_round_trip_every_version_and_byte_order(tmp_path, version, byteorder):
    v, t, q, refs, fields = small_mesh()
    medit.write_meshb(tmp_path / "a.meshb", v, t, q, refs, version=version, byteorder=byteorder)
    medit.write_solb(tmp_path / "a.solb", fields, version=version, byteorder=byteorder)
    raw = (tmp_path / "a.meshb").read_bytes()
    assert raw[:4] == (b"\x01\0\0\0" if byteorder == "little" else b"\0\0\0\x01")
    mm = medit.read_mesh(tmp_path / "a.meshb")
    real = np.float32 if version == 1 else np.float64
    np.testing.assert_array_equal(mm.vertices, v.astype(real).astype(np.float64))
    np.testing.assert_array_equal(mm.triangles, t)
    np.testing.assert_array_equal(mm.quadrilaterals, q)
    np.testing.assert_array_equal(mm.vertex_refs, refs)
    got = medit.read_sol(tmp_path / "a.solb", 9)
    assert [(n, k) for n, k, _ in got] == [("f0", "scalar"), ("f1", "vector"), ("f2", "tensor")]
    for (_, _, a), (_, _, b) in zip(got, fields):
        np.testing.assert_array_equal(a, np.asarray(b).astype(real).astype(np.float64))
    # through read_source: the .solb of the same stem is the companion
    d = read_source(tmp_path / "a.meshb")
    assert d.sol_path == str(tmp_path / "a.solb") and d.index_base == 1
    assert len(d.triangles) == 4 + 2 * 2 and set(d.fields) == {"f0", "f1", "f2"}


def test_binary_and_ascii_read_the_same(tmp_path):
    v, t, q, refs, fields = small_mesh()
    medit.write_mesh(tmp_path / "a.mesh", v, t, q, refs)
    medit.write_sol(tmp_path / "a.sol", fields)
    medit.write_meshb(tmp_path / "b.meshb", v, t, q, refs)
    medit.write_solb(tmp_path / "b.solb", fields)
    a, b = read_source(tmp_path / "a.mesh"), read_source(tmp_path / "b.meshb")
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    for k in a.fields:
        np.testing.assert_array_equal(a.fields[k], b.fields[k])
    # a .meshb may take an ASCII .sol (and a .mesh a .solb), by --sol or by stem
    c = read_source(tmp_path / "a.mesh", sol=str(tmp_path / "b.solb"))
    np.testing.assert_array_equal(c.fields["f2"], a.fields["f2"])
    os.remove(tmp_path / "b.solb")
    os.rename(tmp_path / "a.sol", tmp_path / "b.sol")
    assert read_source(tmp_path / "b.meshb").sol_path == str(tmp_path / "b.sol")


def test_files_written_by_independent_writers(tmp_path):
    meshio = pytest.importorskip("meshio")
    v, t, _, _, _ = small_mesh()
    for ints, version in ((np.int32, 3), (np.int64, 4)):
        p = tmp_path / f"meshio{version}.meshb"
        meshio.write(str(p), meshio.Mesh(v, [("triangle", t.astype(ints))]), file_format="medit")
        assert int.from_bytes(p.read_bytes()[4:8], "little") == version
        mm = medit.read_mesh(p)
        np.testing.assert_array_equal(mm.vertices, v)
        np.testing.assert_array_equal(mm.triangles, t)


def test_meshb_written_by_mmg(tmp_path):
    mmgpy = pytest.importorskip("mmgpy")
    from engine.io import grid_triangles

    v, t = small_mesh()[0], grid_triangles(3, 3)  # every vertex used (MMG drops the others)
    p = tmp_path / "mmg.meshb"
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path)
        mmgpy.MmgMesh2D(v, t.astype(np.int32)).save(str(p))
    finally:
        os.chdir(cwd)
    mm = medit.read_mesh(p)
    np.testing.assert_array_equal(mm.vertices, v)
    # MMG may renumber nothing here, but it may reorient: compare triangles as vertex sets
    assert sorted(map(sorted, mm.triangles.tolist())) == sorted(map(sorted, t.tolist()))


@pytest.mark.parametrize("kind", ["meshb", "solb"])
@pytest.mark.parametrize("version", [1, 3, 4])
def test_every_truncation_is_a_clear_error(tmp_path, kind, version):
    v, t, q, refs, fields = small_mesh()
    data = (
        meshb.meshb_bytes(v, t, q, refs, version=version)
        if kind == "meshb"
        else meshb.solb_bytes(fields, version=version)
    )
    p = tmp_path / f"cut.{kind}"
    read = medit.read_mesh if kind == "meshb" else medit.read_sol
    for n in range(len(data)):
        p.write_bytes(data[:n])
        with pytest.raises(SourceError, match=r"cut\.%s" % kind) as exc:
            read(p)
        msg = str(exc.value)
        assert "byte" in msg or n == 0, (n, msg)
        if n >= 8:
            assert "truncated" in msg, (n, msg)


def test_bad_binary_files(tmp_path):
    v, t, q, refs, fields = small_mesh()
    good = meshb.meshb_bytes(v, t, q, refs)
    p = tmp_path / "bad.meshb"
    p.write_bytes(b"\x01\0\0\0" + (7).to_bytes(4, "little") + good[8:])
    with pytest.raises(SourceError, match=r"bad\.meshb: byte 4: version 7 is not a libMeshb version"):
        medit.read_mesh(p)
    p.write_bytes(b"\x05\0\0\0" + good[4:])
    with pytest.raises(SourceError, match=r"bad\.meshb: (not a binary Medit|binary file)"):
        read_source(p)
    # a triangle naming vertex 10 of 9
    tt = t.copy()
    tt[1, 2] = 9
    p.write_bytes(meshb.meshb_bytes(v, tt))
    with pytest.raises(
        SourceError,
        match=r"bad\.meshb: Triangles at byte \d+: triangle 2 uses vertex 10, but the file "
        r"has 9 vertices \(1\.\.9\)",
    ):
        medit.read_mesh(p)
    # a next-keyword position pointing into the records
    raw = bytearray(good)
    raw[24:28] = (30).to_bytes(4, "little")  # Vertices (at byte 20) says the next keyword is at 30
    p.write_bytes(bytes(raw))
    with pytest.raises(SourceError, match=r"bad\.meshb: byte \d+: Vertices: \d+ records .* run past the next keyword"):
        medit.read_mesh(p)
    # solution count differs from the mesh
    s = tmp_path / "bad.solb"
    s.write_bytes(meshb.solb_bytes(fields))
    with pytest.raises(
        SourceError,
        match=r"bad\.solb: SolAtVertices at byte 20: the solution has 9 vertices but the "
        r"mesh has 8",
    ):
        medit.read_sol(s, 8)
    with pytest.raises(SourceError, match="give the .mesh/.meshb file"):
        read_source(s)


def test_cli_convert_writes_meshb_and_solb_and_traces_them(tmp_path):
    xs = np.linspace(0.0, 1.0, 12)
    v = np.array([(x, y) for y in xs for x in xs])
    from engine.io import grid_triangles

    m = np.column_stack([np.full(len(v), 400.0), np.zeros(len(v)), np.full(len(v), 100.0)])
    medit.write_mesh(tmp_path / "g.mesh", v, grid_triangles(12, 12))
    medit.write_sol(tmp_path / "g.sol", [("m", "tensor", m)])

    def cli(*args):
        return run_engine(*args, cwd=tmp_path, check=True)

    cli("convert", "g.mesh", "b.meshb")
    assert (tmp_path / "b.meshb").is_file() and (tmp_path / "b.solb").is_file()
    assert meshb.is_binary((tmp_path / "b.solb").read_bytes())
    cli("convert", "g.mesh", "only.solb")
    assert meshb.is_binary((tmp_path / "only.solb").read_bytes())
    info = cli("info", "b.meshb").stdout
    assert "b.solb" in info and "f0" in info
    cli("trace", "b.meshb", "-o", "b.npz", "--quiet")
    cli("trace", "g.mesh", "-o", "a.npz", "--quiet")
    a, b = np.load(tmp_path / "a.npz"), np.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(a["points"], b["points"])


# ----------------------------------------------------------------------------------------------
# the fast ASCII path gives what the token reader gives, and falls back to it for anything odd
# ----------------------------------------------------------------------------------------------
def _same_as_tokens(path, sol=None):
    fast = medit.read_mesh(path)
    slow = medit._read_mesh_tokens(str(path))
    for k in ("vertices", "triangles", "quadrilaterals", "edges", "vertex_refs"):
        np.testing.assert_array_equal(getattr(fast, k), getattr(slow, k))
    if sol:
        f, s = medit.read_sol(sol), medit._read_sol_tokens(str(sol))
        assert [(n, k) for n, k, _ in f] == [(n, k) for n, k, _ in s]
        for (_, _, a), (_, _, b) in zip(f, s):
            np.testing.assert_array_equal(a, b)


def test_fast_ascii_equals_token_reader_on_the_shared_mmg_file():
    from scripts.shared_data import shared_data_dir

    d = shared_data_dir() / "mmg_naca_supersonic"
    if not (d / "naca-multiSols.mesh").is_file():
        pytest.skip("shared data not found")
    _same_as_tokens(d / "naca-multiSols.mesh", d / "naca-multiSols.sol")


@pytest.mark.parametrize(
    "variant",
    ["plain", "comments", "same-line-keyword", "float-indices", "nan", "crlf", "dimension3", "unknown-block", "tabs"],
)
def test_fast_ascii_equals_token_reader(tmp_path, variant):
    text = (
        "MeshVersionFormatted 2\nDimension 2\nVertices\n4\n0 0 1\n1 0 2\n1 1 3\n0 1 4\n"
        "Triangles\n2\n1 2 3 0\n1 3 4 0\nEnd\n"
    )
    sol = "MeshVersionFormatted 2\nDimension 2\nSolAtVertices\n4\n1 3\n1 0 2\n1 0 2\n2 0.5 3\n1 0 2\nEnd\n"
    if variant == "comments":
        text = "# made by hand\n" + text.replace("1 1 3\n", "1 1 3 # top right\n")
        sol = sol.replace("1 3\n", "1 3 # one tensor\n")
    elif variant == "same-line-keyword":
        text = text.replace("1 3 4 0\nEnd", "1 3 4 0 End")
        sol = sol.replace("1 0 2\nEnd", "1 0 2 End")
    elif variant == "float-indices":
        text = text.replace("1 2 3 0", "1.0 2 3e0 0")
    elif variant == "nan":
        sol = sol.replace("2 0.5 3", "nan 0.5 3")
    elif variant == "crlf":
        text, sol = text.replace("\n", "\r\n"), sol.replace("\n", "\r\n")
    elif variant == "dimension3":
        text = text.replace("Dimension 2", "Dimension 3").replace(" 1\n", " 0 1\n").replace(" 2\n1 1", " 0 2\n1 1")
        text = text.replace("1 1 3\n", "1 1 0 3\n").replace("0 1 4\n", "0 1 0 4\n")
    elif variant == "unknown-block":
        text = text.replace("Triangles", "Corners\n2\n1 3\nRidges 0\nTriangles")
    elif variant == "tabs":
        text = text.replace(" ", "\t")
    (tmp_path / "x.mesh").write_text(text)
    (tmp_path / "x.sol").write_text(sol)
    _same_as_tokens(tmp_path / "x.mesh", tmp_path / "x.sol")
