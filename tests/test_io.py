"""Readers and writers (engine.io) on the real files in ../shared/data and on written files."""

import os

import numpy as np
import pytest

from engine.errors import SourceError
from engine.expressions import evaluate
from engine.io import grid_triangles, medit, metric_rows, read_source, split_quadrilaterals
from engine.io.su2 import read_restart

MMG = "mmg_naca_supersonic/naca-multiSols.mesh"
SU2_T = "su2_naca0012_transonic/mesh_NACA0012_inv.su2"
SU2_L = "su2_naca0012_laminar/mesh_NACA0012_lam_hybrid_v1.su2"
PORTRAIT = "riemann_portrait/Georg_Friedrich_Bernhard_Riemann.jpeg"


def triangle_areas(v, t):
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return 0.5 * ((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1]))


def p0_gradient(v, t, u):
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    det = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]
    du1, du2 = u[t[:, 1]] - u[t[:, 0]], u[t[:, 2]] - u[t[:, 0]]
    return np.column_stack([(du1 * e2[:, 1] - du2 * e1[:, 1]) / det, (du2 * e1[:, 0] - du1 * e2[:, 0]) / det])


# ----------------------------------------------------------------------------------------------
# real files
# ----------------------------------------------------------------------------------------------
def test_mmg_supersonic_reads_with_its_nine_fields(data_dir):
    d = read_source(data_dir / MMG)
    assert d.n_vertices == 15102 and len(d.triangles) == 30100
    assert list(d.fields) == [f"f{k}" for k in range(9)]
    assert [d.kinds[f"f{k}"] for k in range(9)] == ["scalar", "vector"] + ["scalar"] * 6 + ["tensor"]
    assert d.fields["f1"].shape == (15102, 2) and d.fields["f8"].shape == (15102, 3)
    np.testing.assert_array_equal(d.fields["f8"][0], [2.0, 0.0, 10.0])
    mach = evaluate("norm(f1)/f4", d.fields)
    wall = d.fields["f6"] < 1e-3  # wall distance
    assert wall.sum() > 50
    assert mach[wall].min() < 0.05  # about 0 at the wall (no slip)
    far_upstream = d.vertices[:, 0] < -10
    assert abs(np.median(mach[far_upstream]) - 1.5) < 0.01  # free stream Mach 1.5
    assert 1.5 < mach.max() < 1.8


def test_su2_transonic_mach_derived_and_shock_on_upper_surface(data_dir):
    d = read_source(data_dir / SU2_T)
    assert d.n_vertices == 5233 and len(d.triangles) == 10216
    assert any("mach derived" in n and "1.4" in n for n in d.notes)
    mach = d.fields["mach"]
    # free stream M = 0.8 at the far field (radius 20)
    far = np.hypot(*d.vertices.T) > 15
    assert abs(np.median(mach[far]) - 0.8) < 0.02
    g = np.hypot(*p0_gradient(d.vertices, d.triangles, mach).T)
    c = d.vertices[d.triangles].mean(axis=1)
    # near the airfoil, away from the stagnation point and trailing-edge singularities (2% chord)
    near = (c[:, 0] > 0.02) & (c[:, 0] < 0.98) & (np.abs(c[:, 1]) < 0.5)
    k = np.flatnonzero(near)[np.argmax(g[near])]
    assert c[k, 1] > 0  # upper surface
    assert abs(c[k, 0] - 0.62) < 0.05


def test_su2_laminar_quadrilaterals_are_triangulated(data_dir):
    d = read_source(data_dir / SU2_L)
    assert d.n_vertices == 8741
    assert len(d.triangles) == 9080 + 2 * 4076
    assert any("4076 quadrilaterals" in n for n in d.notes)
    area = np.abs(triangle_areas(d.vertices, d.triangles))
    assert area.min() > 0
    # the domain is the 40 x 40-ish far-field disc minus the airfoil (area about 0.082 for NACA 0012)
    r = 20.0
    total = area.sum()
    assert abs(total - (np.pi * r * r - 0.0822)) < 0.05 * np.pi * r * r
    assert "Mach" in d.fields and np.array_equal(d.fields["mach"], d.fields["Mach"])
    assert not any("mach derived" in n for n in d.notes)


def test_airfoil_hole_stays_a_hole(data_dir):
    from engine.fields import P1Field

    d = read_source(data_dir / SU2_T)
    f = P1Field(d.vertices, d.triangles, np.tile([1.0, 0.0, 1.0], (d.n_vertices, 1)))
    inside = f.inside(np.array([[0.3, 0.0], [0.5, 0.01], [0.3, 0.2], [-1.0, 0.0]]))
    assert inside.tolist() == [False, False, True, True]


def test_portrait_reads_as_903_by_986(data_dir):
    d = read_source(data_dir / PORTRAIT)
    assert d.grid_shape == (986, 903)
    assert d.n_vertices == 903 * 986
    g = d.fields["grey"]
    assert 0.0 <= g.min() and g.max() <= 1.0
    assert d.vertices[903 * 5 + 7].tolist() == [7.0, 5.0]
    # y up: the image's top row is the last grid row
    from PIL import Image

    top_left = np.asarray(Image.open(data_dir / PORTRAIT).convert("F"))[0, 0] / 255.0
    assert g.reshape(986, 903)[-1, 0] == pytest.approx(top_left)
    assert len(d.triangles) == 2 * 902 * 985


# ----------------------------------------------------------------------------------------------
# writers and round trips
# ----------------------------------------------------------------------------------------------
def _random_mesh(rng, n=40):
    from scipy.spatial import Delaunay

    v = rng.uniform(-3, 7, (n, 2))
    return v, Delaunay(v).simplices.astype(np.int64)


def test_medit_round_trip_is_bit_for_bit(tmp_path):
    rng = np.random.default_rng(1)
    v, t = _random_mesh(rng)
    v[0] = [1e-300, -1.2345678901234567e10]
    scalar = rng.normal(size=len(v)) * 1e-7
    vector = rng.normal(size=(len(v), 2))
    tensor = rng.uniform(0.1, 5, (len(v), 3))
    medit.write_mesh(tmp_path / "a.mesh", v, t)
    medit.write_sol(tmp_path / "a.sol", [("s", "scalar", scalar), ("v", "vector", vector), ("m", "tensor", tensor)])
    d = read_source(tmp_path / "a.mesh")
    assert d.vertices.tobytes() == v.tobytes()
    assert np.array_equal(d.triangles, t)
    assert d.fields["f0"].tobytes() == scalar.tobytes()
    assert d.fields["f1"].tobytes() == np.ascontiguousarray(vector).tobytes()
    assert d.fields["f2"].tobytes() == tensor.tobytes()
    assert [d.kinds[k] for k in ("f0", "f1", "f2")] == ["scalar", "vector", "tensor"]


def test_medit_rewrite_of_real_file_round_trips(tmp_path, data_dir):
    d = read_source(data_dir / MMG)
    medit.write_mesh(tmp_path / "b.mesh", d.vertices, d.triangles)
    medit.write_sol(tmp_path / "b.sol", [(k, d.kinds[k], d.fields[k]) for k in d.fields])
    e = read_source(tmp_path / "b.mesh")
    assert np.array_equal(e.vertices, d.vertices) and np.array_equal(e.triangles, d.triangles)
    for k in d.fields:
        assert np.array_equal(e.fields[k], d.fields[k])


def test_vtu_round_trip_of_metric_and_fields(tmp_path):
    from engine.io.vtk import write_vtu

    rng = np.random.default_rng(2)
    v, t = _random_mesh(rng)
    metric = np.column_stack([rng.uniform(1, 4, len(v)), rng.uniform(-0.5, 0.5, len(v)), rng.uniform(1, 4, len(v))])
    u = rng.normal(size=len(v))
    write_vtu(tmp_path / "m.vtu", v, t, {"u": u}, metric)
    d = read_source(tmp_path / "m.vtu")
    assert np.array_equal(d.vertices, v)
    assert d.kinds["metric"] == "tensor" and d.kinds["u"] == "scalar"
    assert np.array_equal(metric_rows("metric", "tensor", d.fields["metric"]), metric)
    assert np.array_equal(d.fields["u"], u)


def test_gmsh_msh_nodedata_tensor(tmp_path):
    import meshio

    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    full = np.zeros((4, 9))
    full[:, 0], full[:, 1], full[:, 3], full[:, 4], full[:, 8] = [1, 2, 3, 4], 0.5, 0.5, [5, 6, 7, 8], 9.0
    three = np.column_stack([[1, 2, 3, 4], [0.1] * 4, [2, 2, 2, 2]]).astype(float)
    m = meshio.Mesh(v, [("quad", np.array([[0, 1, 2, 3]]))], point_data={"M": full, "M3": three})
    meshio.write(tmp_path / "q.msh", m, file_format="gmsh22", binary=False)
    d = read_source(tmp_path / "q.msh")
    assert len(d.triangles) == 2
    np.testing.assert_array_equal(
        metric_rows("M", d.kinds["M"], d.fields["M"]), np.column_stack([[1, 2, 3, 4], [0.5] * 4, [5, 6, 7, 8]])
    )
    np.testing.assert_array_equal(metric_rows("M3", d.kinds["M3"], d.fields["M3"]), three)


def test_gmsh_pos_tensor_views(tmp_path):
    text = (
        '// a 2-triangle tensor view\nView "metric" {\n'
        "TT(0,0,0, 1,0,0, 0,1,0){1,0,0,0,4,0,0,0,1, 2,0,0,0,4,0,0,0,1, 3,0,0,0,4,0,0,0,1};\n"
        "TT(1,0,0, 1,1,0, 0,1,0){2,0,0,0,4,0,0,0,1, 5,0.5,0,0.5,4,0,0,0,1, 3,0,0,0,4,0,0,0,1};\n"
        "};\n"
        'View "u" {\nST(0,0,0, 1,0,0, 0,1,0){0,1,2};\nST(1,0,0, 1,1,0, 0,1,0){1,7,2};\n};\n'
    )
    (tmp_path / "v.pos").write_text(text)
    d = read_source(tmp_path / "v.pos")
    assert d.n_vertices == 4 and len(d.triangles) == 2
    M = metric_rows("metric", d.kinds["metric"], d.fields["metric"])
    k = int(np.flatnonzero((d.vertices == [1.0, 1.0]).all(axis=1))[0])
    np.testing.assert_array_equal(M[k], [5.0, 0.5, 4.0])
    assert d.fields["u"][k] == 7.0
    # points only: Delaunay of the points
    (tmp_path / "p.pos").write_text(
        'View "m" {\n'
        + "".join(f"TP({x},{y},0){{1,0,0,0,2,0,0,0,1}};\n" for x, y in [(0, 0), (1, 0), (0, 1), (1, 1), (0.5, 0.4)])
        + "};\n"
    )
    d = read_source(tmp_path / "p.pos")
    assert d.n_vertices == 5 and len(d.triangles) == 4


def test_quadrilaterals_split_along_the_shorter_diagonal():
    v = np.array([[0, 0], [3, 0], [3.2, 1], [0, 1]], float)
    t = split_quadrilaterals(v, [[0, 1, 2, 3]])
    assert sorted(map(sorted, t.tolist())) == [[0, 1, 3], [1, 2, 3]]
    assert abs(np.abs(triangle_areas(v, t)).sum() - 3.1) < 1e-12


def test_grid_triangles_cover_the_grid():
    t = grid_triangles(3, 4)
    v = np.array([[i, j] for j in range(3) for i in range(4)], float)
    assert len(t) == 12 and (triangle_areas(v, t) > 0).all() and triangle_areas(v, t).sum() == 6.0


# ----------------------------------------------------------------------------------------------
# bad input
# ----------------------------------------------------------------------------------------------
def test_truncated_mesh_names_file_and_line(tmp_path, data_dir):
    text = (data_dir / MMG).read_text()
    cut = text[: len(text) // 2]
    (tmp_path / "t.mesh").write_text(cut)
    with pytest.raises(SourceError, match=r"t\.mesh:\d+: file ends early \(truncated\?\) while reading Triangles"):
        medit.read_mesh(tmp_path / "t.mesh")


def test_truncated_sol_is_an_error(tmp_path, data_dir):
    text = (data_dir / MMG.replace(".mesh", ".sol")).read_text()
    (tmp_path / "t.sol").write_text(text[: len(text) - 5000])
    with pytest.raises(SourceError, match="truncated"):
        medit.read_sol(tmp_path / "t.sol", 15102)


def test_vertex_count_mismatch_between_mesh_and_sol(tmp_path):
    rng = np.random.default_rng(3)
    v, t = _random_mesh(rng)
    medit.write_mesh(tmp_path / "c.mesh", v, t)
    medit.write_sol(tmp_path / "c.sol", [("s", "scalar", np.ones(len(v) - 1))])
    with pytest.raises(
        SourceError, match=rf"c\.sol:\d+: the solution has {len(v) - 1} vertices but the mesh has {len(v)}"
    ):
        read_source(tmp_path / "c.mesh")


def test_triangle_index_out_of_range(tmp_path):
    (tmp_path / "d.mesh").write_text(
        "MeshVersionFormatted 2\nDimension 2\nVertices\n3\n0 0 0\n1 0 0\n0 1 0\nTriangles\n1\n1 2 4 0\nEnd\n"
    )
    with pytest.raises(SourceError, match=r"d\.mesh:10: triangle 1 uses vertex 4, but the file has 3 vertices"):
        medit.read_mesh(tmp_path / "d.mesh")


def test_not_a_number_in_mesh(tmp_path):
    (tmp_path / "e.mesh").write_text("MeshVersionFormatted 2\nDimension 2\nVertices\n3\n0 0 0\n1 zero 0\n0 1 0\nEnd\n")
    with pytest.raises(SourceError, match=r"e\.mesh:6: .*'zero' is not a number"):
        medit.read_mesh(tmp_path / "e.mesh")


def test_unreadable_image(tmp_path):
    (tmp_path / "bad.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 10)
    with pytest.raises(SourceError, match=r"bad\.png: not a readable image"):
        read_source(tmp_path / "bad.png")


def test_su2_restart_short_row_and_row_count(tmp_path):
    (tmp_path / "r.csv").write_text('"PointID","x","y","Mach"\n0, 0, 0, 0.5\n1, 1, 0\n')
    with pytest.raises(SourceError, match=r"r\.csv:3: row 1 has 3 values but the header names 4 columns"):
        read_restart(tmp_path / "r.csv")
    (tmp_path / "s.csv").write_text('"PointID","x","y","Mach"\n0, 0, 0, 0.5\n1, 1, 0, 0.4\n')
    with pytest.raises(SourceError, match="the restart has 2 rows but the mesh has 3 points"):
        read_restart(tmp_path / "s.csv", 3)
    cols, notes = read_restart(tmp_path / "s.csv", 2)
    assert cols["mach"].tolist() == [0.5, 0.4] and notes == []


def test_unknown_extension_and_missing_file(tmp_path):
    (tmp_path / "x.xyz").write_text("1 2 3")
    with pytest.raises(SourceError, match="unknown file type '.xyz'"):
        read_source(tmp_path / "x.xyz")
    with pytest.raises(SourceError, match="no such file"):
        read_source(tmp_path / "missing.mesh")
    assert not os.path.exists(tmp_path / "missing.mesh")
