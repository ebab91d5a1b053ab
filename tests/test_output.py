"""Pseudo-mesh writers: .npz, legacy .vtk (binary and ASCII), .svg and .png."""

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image

from engine.errors import EngineError
from engine.output import FAMILY_COLOURS, supported_extensions, write_pseudomesh
from engine.pseudomesh import PseudoMesh
from engine.stops import STOP_DOMAIN, STOP_PROXIMITY


def small_pseudomesh():
    """Three lines on [0, 4] x [0, 2]: two major (horizontal, one only near the top), one minor."""
    lines = [
        np.c_[np.linspace(0, 4, 9), np.full(9, 1.9)],  # major, top
        np.c_[np.linspace(0, 2, 5), np.full(5, 1.0)],  # major, middle, left half
        np.c_[np.full(6, 3.5), np.linspace(0, 2, 6)],
    ]  # minor, right
    pts = np.concatenate(lines)
    offsets = np.array([0, 9, 14, 20])
    P = len(pts)
    rng = np.random.default_rng(0)
    return PseudoMesh(
        pts,
        offsets,
        [0, 0, 1],
        (0, 0, 4, 2),
        stop_reason=[[STOP_DOMAIN, STOP_DOMAIN], [STOP_DOMAIN, STOP_PROXIMITY], [STOP_PROXIMITY, STOP_DOMAIN]],
        line_origin=[0, 1, 0],
        anisotropy=rng.random(P),
        sizes=rng.random((P, 2)) + 0.1,
        arclength=np.concatenate([np.linspace(0, 8, 9), np.linspace(0, 4, 5), np.linspace(0, 5, 6)]),
        params={"seed": 0},
        source={"name": "test"},
    )


# ----------------------------------------------------------------------------------------------
# an independent reader of legacy VTK POLYDATA (what the writer must produce)
# ----------------------------------------------------------------------------------------------
class _Tokens:
    def __init__(self, data):
        self.data, self.pos = data, 0

    def line(self):
        end = self.data.index(b"\n", self.pos)
        text = self.data[self.pos : end].decode("ascii")
        self.pos = end + 1
        return text

    def values(self, n, binary, dtype):
        if binary:
            size = np.dtype(dtype).itemsize * n
            arr = np.frombuffer(self.data[self.pos : self.pos + size], dtype=dtype)
            self.pos += size
            if self.data[self.pos : self.pos + 1] == b"\n":
                self.pos += 1
            return arr
        out = []
        while len(out) < n:
            out.extend(self.line().split())
        return np.array(out, dtype=float if dtype.endswith("f8") else np.int64)


def read_vtk_polydata(path):
    """(points (P, 3), lines [arrays of point ids], cell arrays {name: values}, point arrays)."""
    t = _Tokens(open(path, "rb").read())
    assert t.line().startswith("# vtk DataFile Version")
    t.line()  # title
    fmt = t.line()
    assert fmt in ("ASCII", "BINARY")
    binary = fmt == "BINARY"
    assert t.line() == "DATASET POLYDATA"
    kind, n, typ = t.line().split()
    assert kind == "POINTS" and typ == "double"
    points = t.values(3 * int(n), binary, ">f8").reshape(-1, 3)
    kind, n_lines, size = t.line().split()
    assert kind == "LINES"
    flat = t.values(int(size), binary, ">i4")
    lines, k = [], 0
    for _ in range(int(n_lines)):
        lines.append(np.asarray(flat[k + 1 : k + 1 + flat[k]]))
        k += 1 + flat[k]
    assert k == int(size)
    arrays = {"CELL_DATA": {}, "POINT_DATA": {}}
    section = None
    while t.pos < len(t.data):
        head = t.line().split()
        if not head:
            continue
        if head[0] in arrays:
            section, count = head[0], int(head[1])
        elif head[0] == "SCALARS":
            assert t.line() == "LOOKUP_TABLE default"
            dtype = ">i4" if head[2] == "int" else ">f8"
            arrays[section][head[1]] = t.values(count, binary, dtype)
        elif head[0] == "FIELD":
            for _ in range(int(head[2])):
                name, ncomp, ntup, typ = t.line().split()
                assert int(ncomp) == 1 and int(ntup) == count
                arrays[section][name] = t.values(count, binary, ">i4" if typ == "int" else ">f8")
        else:
            raise AssertionError(f"unexpected VTK line {head}")
    return points, lines, arrays["CELL_DATA"], arrays["POINT_DATA"]


# ----------------------------------------------------------------------------------------------
# tests
# ----------------------------------------------------------------------------------------------
def test_npz_round_trip(tmp_path):
    pm = small_pseudomesh()
    path = write_pseudomesh(pm, tmp_path / "pm.npz")
    back = PseudoMesh.load_npz(path)
    for name in ("points", "offsets", "family", "stop_reason", "line_origin", "anisotropy", "sizes", "arclength"):
        assert np.array_equal(getattr(back, name), getattr(pm, name)), name
    assert back.params == {"seed": 0} and back.source == {"name": "test"}


@pytest.mark.parametrize("binary", [True, False])
def test_vtk_polydata_lines_with_family(tmp_path, binary):
    pm = small_pseudomesh()
    path = tmp_path / "pm.vtk"
    write_pseudomesh(pm, path, binary=binary)
    points, lines, cells, point_data = read_vtk_polydata(path)
    assert np.array_equal(points[:, :2], pm.points) and np.all(points[:, 2] == 0)
    assert len(lines) == pm.n_lines
    for i, ids in enumerate(lines):
        assert np.array_equal(ids, np.arange(pm.offsets[i], pm.offsets[i + 1]))
    assert np.array_equal(cells["family"], [0, 0, 1])
    assert np.array_equal(cells["line_origin"], [0, 1, 0])
    assert np.array_equal(cells["stop_start"], pm.stop_reason[:, 0])
    assert np.array_equal(cells["stop_end"], pm.stop_reason[:, 1])
    assert np.array_equal(point_data["anisotropy"], pm.anisotropy)  # exact, also in ASCII
    assert np.array_equal(point_data["arclength"], pm.arclength)
    assert np.array_equal(point_data["h1"], pm.sizes[:, 0]) and np.array_equal(point_data["h2"], pm.sizes[:, 1])


def test_vtk_leaves_out_arrays_that_were_not_computed(tmp_path):
    pm = small_pseudomesh()
    pm.arclength = np.full(pm.n_points, np.nan)
    pm.sizes = np.full((pm.n_points, 2), np.nan)
    path = tmp_path / "PM.VTK"  # extensions are case-insensitive
    write_pseudomesh(pm, path)
    _, _, cells, point_data = read_vtk_polydata(path)
    assert set(point_data) == {"anisotropy"}
    assert set(cells) == {"family", "line_origin", "stop_start", "stop_end"}


def test_svg_groups_families_with_y_up_and_aspect_kept(tmp_path):
    pm = small_pseudomesh()
    path = tmp_path / "pm.svg"
    write_pseudomesh(pm, path, size=800)
    root = ET.parse(path).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    w, h = float(root.get("width")), float(root.get("height"))
    assert max(w, h) == 800 and w / h == pytest.approx(2.0, rel=0.02)
    rect = root.find("s:rect", ns)
    assert rect.get("fill") == "#ffffff"
    groups = {g.get("id"): g for g in root.findall("s:g", ns)}
    assert groups["major"].get("stroke") == FAMILY_COLOURS[0] != groups["minor"].get("stroke") == FAMILY_COLOURS[1]
    major = [
        np.array([p.split(",") for p in pl.get("points").split()], float)
        for pl in groups["major"].findall("s:polyline", ns)
    ]
    assert len(major) == 2 and len(groups["minor"].findall("s:polyline", ns)) == 1
    # the top line (y = 1.9) is drawn above the middle one (y = 1.0): smaller pixel row
    assert major[0][:, 1].max() < major[1][:, 1].min()
    assert np.allclose(major[0][:, 1], major[0][0, 1])
    # x grows to the right; the 4-unit line spans the picture minus its margins
    assert np.all(np.diff(major[0][:, 0]) > 0)
    assert major[0][-1, 0] - major[0][0, 0] == pytest.approx(w * 0.98, rel=0.02)


def _hex(c):
    return np.array([int(c[k : k + 2], 16) for k in (1, 3, 5)])


def test_png_quick_look(tmp_path):
    pm = small_pseudomesh()
    path = tmp_path / "pm.png"
    write_pseudomesh(pm, path, size=400)
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    H, W, _ = img.shape
    assert max(W, H) == 400 and W / H == pytest.approx(2.0, rel=0.02)
    assert (img[0, 0] == 255).all() and (img[H // 2 + 20, W // 8] == 255).all()  # white background
    major, minor = _hex(FAMILY_COLOURS[0]), _hex(FAMILY_COLOURS[1])

    def near(colour):
        return np.abs(img - colour).sum(axis=2) < 60

    rows_major = np.flatnonzero(near(major).any(axis=1))
    cols_minor = np.flatnonzero(near(minor).any(axis=0))
    # major lines at y = 1.9 (near the top: y up) and y = 1.0 (the middle row)
    assert rows_major.min() < 0.1 * H
    assert np.any(np.abs(rows_major - H / 2) < 3)
    assert not np.any(rows_major > 0.6 * H)
    # the minor line at x = 3.5 of 4
    assert cols_minor.size and np.all(np.abs(cols_minor - 0.875 * W) < 0.02 * W)


def test_unknown_extension_names_the_supported_ones(tmp_path):
    pm = small_pseudomesh()
    with pytest.raises(EngineError) as err:
        write_pseudomesh(pm, tmp_path / "pm.obj")
    for ext in supported_extensions():
        assert ext in str(err.value)
    assert set(supported_extensions()) == {".npz", ".vtk", ".svg", ".png"}
    with pytest.raises(EngineError, match="no extension"):
        write_pseudomesh(pm, tmp_path / "pm")
    with pytest.raises(EngineError, match="binary"):
        write_pseudomesh(pm, tmp_path / "pm.png", binary=True)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("ext", [".npz", ".vtk", ".svg", ".png"])
def test_unwritable_output_leaves_nothing(tmp_path, ext):
    pm = small_pseudomesh()
    with pytest.raises(EngineError, match="does not exist"):
        write_pseudomesh(pm, tmp_path / "missing" / f"pm{ext}")
    # the target is a directory: the rename fails after the data was written to a temporary file
    target = tmp_path / f"dir{ext}"
    target.mkdir()
    (target / "inside").write_bytes(b"previous")
    with pytest.raises(EngineError, match="cannot write"):
        write_pseudomesh(pm, target)
    assert sorted(os.listdir(tmp_path)) == [f"dir{ext}"]
    assert (target / "inside").read_bytes() == b"previous"


def test_empty_pseudomesh_writes_valid_files(tmp_path):
    pm = PseudoMesh(np.zeros((0, 2)), [0], np.zeros(0, np.int8), (0, 0, 1, 1))
    for ext in supported_extensions():
        write_pseudomesh(pm, tmp_path / f"empty{ext}")
    points, lines, cells, _ = read_vtk_polydata(tmp_path / "empty.vtk")
    assert len(points) == 0 and lines == [] and len(cells["family"]) == 0
    assert ET.parse(tmp_path / "empty.svg").getroot().get("width")
    assert Image.open(tmp_path / "empty.png").size[0] > 0


def test_written_files_get_the_usual_permissions(tmp_path):
    """Atomic writes go through a private temporary file; the result must not stay 0600."""
    import os
    import stat

    from engine.io.atomic import write_atomic

    old = os.umask(0o022)
    try:
        write_atomic(tmp_path / "a.bin", lambda f: f.write(b"x"))
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / "a.bin").st_mode) == 0o644
