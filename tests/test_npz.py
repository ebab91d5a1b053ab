"""engine.io.npz: the one writer and reader of the engine's .npz files."""

import json
import os

import numpy as np
import pytest

from engine.errors import EngineError, SourceError
from engine.io.npz import json_entry, load_npz, save_npz
from engine.pseudomesh import PseudoMesh
from engine.surfaces import load_surfaces_npz


def test_round_trip_keeps_arrays_and_stores_dicts_as_json(tmp_path):
    path = tmp_path / "a.npz"
    save_npz(path, {"x": np.arange(5), "meta": {"a": [1, 2]}, "name": "eq13", "rows": [1, 2]})
    z = load_npz(path, "test", required=("x", "meta"))
    assert np.array_equal(z["x"], np.arange(5))
    assert json_entry(z, "meta", path) == {"a": [1, 2]}
    assert json_entry(z, "rows", path) == [1, 2]
    assert str(z["name"]) == "eq13"  # a str is stored as it is
    assert json_entry(z, "absent", path, default={}) == {}
    assert [p.name for p in tmp_path.iterdir()] == ["a.npz"]  # no temporary file left


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: None, "no such test file"),
        (lambda p: p.mkdir(), "is a directory, not a test .npz file"),
        (lambda p: p.write_text("not a zip"), "not a test .npz file (not a zip archive)"),
        (lambda p: np.savez(p, y=np.ones(2)), "not a test file (array 'x' is missing)"),
    ],
)
def test_every_failure_names_the_file_and_the_problem(tmp_path, make, words):
    path = tmp_path / "f.npz"
    make(path)
    with pytest.raises(SourceError) as err:
        load_npz(path, "test", required=("x",), error=SourceError)
    assert str(err.value) == f"{path}: {words}"


def test_a_corrupt_member_is_an_error_naming_the_file(tmp_path):
    path = tmp_path / "c.npz"
    np.savez(path, x=np.arange(1000.0))
    data = bytearray(path.read_bytes())
    start = data.index(b"\x93NUMPY")
    data[start : start + 10] = b"garbage!!!"  # the member's .npy header
    path.write_bytes(bytes(data))
    with pytest.raises(EngineError, match=r"c\.npz: cannot read the test \.npz"):
        load_npz(path, "test")


def test_bad_json_names_the_array(tmp_path):
    path = tmp_path / "j.npz"
    np.savez(path, meta=np.array("{not json"))
    with pytest.raises(EngineError, match=r"j\.npz: array 'meta' is not valid JSON"):
        json_entry(load_npz(path, "test"), "meta", path)


def test_pseudomesh_and_surfaces_files_go_through_it(tmp_path):
    pm = PseudoMesh(np.zeros((2, 2)), np.array([0, 2]), np.array([0], np.int8), np.array([0, 0, 1, 1.0]))
    pm.save_npz(tmp_path / "pm.npz")
    back = PseudoMesh.load_npz(tmp_path / "pm.npz")
    assert back.n_lines == 1 and np.array_equal(back.offsets, [0, 2])
    with pytest.raises(EngineError, match="no such pseudo-mesh file"):
        PseudoMesh.load_npz(tmp_path / "none.npz")
    # a surfaces file whose family 0 lacks its faces
    np.savez(
        tmp_path / "s.npz",
        families=np.array([0]),
        bbox=np.zeros(6),
        verts_0=np.zeros((3, 3)),
        surface_id_0=np.zeros(1, np.int32),
        **{k: np.array(json.dumps({})) for k in ("params", "source", "stats", "timings")},
    )
    with pytest.raises(EngineError, match=r"s\.npz: not a tensor-surfaces file \(array 'faces_0' is missing\)"):
        load_surfaces_npz(tmp_path / "s.npz")
    assert os.path.exists(tmp_path / "s.npz")  # inputs untouched


def test_members_that_deflate_poorly_are_stored_and_the_file_is_the_same_each_time(tmp_path):
    """Random coordinates deflate to ~95 % of their size: stored; a repetitive array is deflated;
    both read back exactly, and two writes of the same arrays are the same bytes."""
    import zipfile

    rng = np.random.default_rng(0)
    arrays = {
        "points": rng.random((20000, 2)),
        "family": np.repeat(np.arange(4, dtype=np.int8), 50000),
        "meta": {"engine": "x"},
        "small": np.arange(10.0),
    }
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    save_npz(a, arrays)
    save_npz(b, arrays)
    assert a.read_bytes() == b.read_bytes()
    with zipfile.ZipFile(a) as z:
        kinds = {i.filename: i.compress_type for i in z.infolist()}
    assert kinds["points.npy"] == zipfile.ZIP_STORED
    assert kinds["family.npy"] == kinds["meta.npy"] == kinds["small.npy"] == zipfile.ZIP_DEFLATED
    back = load_npz(a, "test")
    assert np.array_equal(back["points"], arrays["points"]) and np.array_equal(back["family"], arrays["family"])
    assert json.loads(str(back["meta"])) == {"engine": "x"}
    with np.load(a) as z:  # numpy's own reader
        assert np.array_equal(z["points"], arrays["points"])
