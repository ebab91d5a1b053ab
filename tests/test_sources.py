"""Metric sources (engine.sources): choosing and building metrics, CLI info/convert, bad input."""

import json
import os

import numpy as np
import pytest
from scipy.spatial import Delaunay

from engine.cli import main
from engine.errors import MetricError, ParameterError, SourceError
from engine.expressions import evaluate
from engine.fields import AnalyticField, GridField, P1Field
from engine.io import medit, read_source
from engine.sources import load_field, load_source

MMG = "mmg_naca_supersonic/naca-multiSols.mesh"
SU2_T = "su2_naca0012_transonic/mesh_NACA0012_inv.su2"
PORTRAIT = "riemann_portrait/Georg_Friedrich_Bernhard_Riemann.jpeg"


def small_case(tmp_path, name="c", tensors=None, scalar=None, n=8):
    """A little .mesh/.sol pair on [0, 1]²; returns the .mesh path."""
    g = np.linspace(0, 1, n)
    X, Y = np.meshgrid(g, g)
    v = np.column_stack([X.ravel(), Y.ravel()])
    t = Delaunay(v).simplices
    fields = []
    if scalar is not None:
        fields.append(("u", "scalar", scalar(v)))
    if tensors is not None:
        fields.append(("m", "tensor", tensors(v)))
    medit.write_mesh(tmp_path / f"{name}.mesh", v, t)
    if fields:
        medit.write_sol(tmp_path / f"{name}.sol", fields)
    return str(tmp_path / f"{name}.mesh")


# ---------------------------------------------------------------------------- expressions
def test_expressions_are_parsed_safely():
    f = {"f0": np.array([1.0, 4.0]), "f1": np.array([[3.0, 4.0], [0.0, 2.0]])}
    np.testing.assert_allclose(evaluate("norm(f1)/f0", f), [5.0, 0.5])
    np.testing.assert_allclose(evaluate("sqrt(abs(-f0)) + log(f0) * 0 + f1[1] ** 2", f), [17.0, 6.0])
    np.testing.assert_allclose(evaluate("max(f0, 2)", f), [2.0, 4.0])
    for bad in (
        "__import__('os').system('true')",
        "f0.__class__",
        "(lambda: 1)()",
        "open('x')",
        "f0 if f0 else f0",
        "[f0]",
        "f0 @ f0",
    ):
        with pytest.raises(SourceError):
            evaluate(bad, f)
    with pytest.raises(SourceError, match="unknown field 'f9'; available fields: f0, f1"):
        evaluate("norm(f9)", f)
    with pytest.raises(SourceError, match="not a valid expression"):
        evaluate("f0 +", f)


# ---------------------------------------------------------------------------- real cases
def test_mmg_hessian_of_mach(data_dir):
    f = load_field(str(data_dir / MMG), hessian_of="norm(f1)/f4")
    assert isinstance(f, P1Field) and len(f.vertices) == 15102
    d = f.describe()
    src = d["source"]
    assert src["of"] == "norm(f1)/f4" and src["method"] == "lsq"
    L = src["domain_size"]
    assert src["hmin"] == pytest.approx(1e-4 * L) and src["hmax"] == pytest.approx(L / 20)
    h = f.tensors[:, 0] ** -0.5
    assert h.min() >= src["hmin"] * (1 - 1e-9) and h.max() <= src["hmax"] * (1 + 1e-9)
    # the shock and boundary layer get small sizes near the airfoil, the upstream region hmax
    up = f.vertices[:, 0] < -10
    assert np.median(np.linalg.eigvalsh(_mats(f.tensors[up]))[:, 1] ** -0.5) == pytest.approx(src["hmax"])
    near = np.hypot(f.vertices[:, 0] - 0.5, f.vertices[:, 1]) < 1
    assert np.median(np.linalg.eigvalsh(_mats(f.tensors[near]))[:, 1] ** -0.5) < 0.05 * src["hmax"]


def _mats(r):
    return np.stack([np.stack([r[:, 0], r[:, 1]], -1), np.stack([r[:, 1], r[:, 2]], -1)], -2)


def test_mmg_needs_a_choice_and_lists_the_fields(data_dir):
    with pytest.raises(
        SourceError, match=r"which metric\? .*available fields: f0 \(scalar\), f1 \(vector\).*f8 \(tensor\)"
    ):
        load_field(str(data_dir / MMG))
    ms = load_source(str(data_dir / MMG))
    assert ms.metric is None and list(ms.fields) == [f"f{k}" for k in range(9)]
    f = load_field(str(data_dir / MMG), metric_field="f8")
    np.testing.assert_array_equal(f.metric(np.array([[0.5, 1.0]]))[0], [2.0, 0.0, 10.0])
    with pytest.raises(SourceError, match="is a scalar, not a tensor"):
        load_field(str(data_dir / MMG), metric_field="f0")
    with pytest.raises(SourceError, match="unknown field 'f12'"):
        load_field(str(data_dir / MMG), metric_field="f12")


def test_su2_default_is_hessian_of_mach(data_dir):
    ms = load_source(str(data_dir / SU2_T))
    assert ms.description["of"] == "mach"
    assert any("default choice" in n for n in ms.notes)
    f = ms.to_field()
    assert isinstance(f, P1Field) and f.inside(np.array([[0.3, 0.0]])).tolist() == [False]


def test_portrait_is_a_grid_field(data_dir):
    ms = load_source(str(data_dir / PORTRAIT))
    f = ms.to_field()
    assert isinstance(f, GridField) and f.shape == (986, 903)
    assert f.bbox.tolist() == [0.0, 0.0, 902.0, 985.0]
    h = np.linalg.eigvalsh(_mats(ms.metric)) ** -0.5
    assert h.min() >= 2.0 * (1 - 1e-9)  # default hmin: 2 px
    assert ms.description["method"] == "gaussian" and ms.description["sigma_px"] == 2.0
    s10 = load_source(str(data_dir / PORTRAIT), smooth=10, relax=0.1)
    # smoothing lowers the anisotropy spread (the paper's Fig. 11 observation)
    an0 = np.hypot(0.5 * (ms.metric[:, 0] - ms.metric[:, 2]), ms.metric[:, 1]) / (
        0.5 * (ms.metric[:, 0] + ms.metric[:, 2])
    )
    m = s10.metric
    an10 = np.hypot(0.5 * (m[:, 0] - m[:, 2]), m[:, 1]) / (0.5 * (m[:, 0] + m[:, 2]))
    assert (
        np.abs(np.diff(an10.reshape(986, 903), axis=1)).mean()
        < 0.7 * np.abs(np.diff(an0.reshape(986, 903), axis=1)).mean()
    )


def test_complexity_option(tmp_path):
    path = small_case(tmp_path, scalar=lambda v: np.sin(3 * v[:, 0]) * v[:, 1] ** 2 + v[:, 0] ** 2, n=20)
    ms = load_source(path, hessian_of="f0", complexity=300.0, hmin=1e-6, hmax=10.0)
    from engine.operations import complexity, vertex_areas

    assert complexity(ms.metric, vertex_areas(ms.vertices, ms.triangles)) == pytest.approx(300.0, rel=1e-9)
    with pytest.raises(ParameterError, match="only one of --C, --error and --complexity"):
        load_source(path, hessian_of="f0", complexity=300.0, C=1.0)


def test_operations_applied_in_order(tmp_path):
    path = small_case(
        tmp_path, tensors=lambda v: np.column_stack([1 + 99 * (v[:, 0] > 0.5), 0 * v[:, 0], np.ones(len(v))])
    )
    base = load_source(path)
    assert base.description["field"] == "f0"
    sm = load_source(path, smooth=5, relax=0.5)
    assert sm.description["smooth"] == {"iterations": 5, "relax": 0.5}
    assert np.ptp(sm.metric[:, 0]) < np.ptp(base.metric[:, 0])
    gr = load_source(path, hgrad=1.3)
    assert (gr.metric[:, 0] >= base.metric[:, 0] - 1e-12).all() and (gr.metric[:, 0] > base.metric[:, 0] + 1).any()
    an = load_source(path, max_anisotropy=2.0)
    h = np.linalg.eigvalsh(_mats(an.metric)) ** -0.5
    assert (h[:, 0] / h[:, 1] <= 2.0 + 1e-9).all()
    cl = load_source(path, hmin=0.2)
    assert (cl.metric[:, 0] <= 25.0 + 1e-9).all()
    # intersection with itself is itself
    it = load_source(path, intersect=path)
    np.testing.assert_allclose(it.metric, base.metric, rtol=1e-9)


def test_log_interpolation_choice(tmp_path):
    path = small_case(tmp_path, tensors=lambda v: np.column_stack([1 + 99 * v[:, 0], 0 * v[:, 0], 100 - 99 * v[:, 0]]))
    lin = load_field(path)
    log = load_field(path, interpolation="log")
    assert lin.interpolation == "linear" and log.interpolation == "log"
    # log-Euclidean interpolation between diag(1,100) and diag(100,1) keeps det; linear grows it
    mid = np.array([[3.5 / 7, 0.5]])
    ml, mg = lin.metric(mid)[0], log.metric(mid)[0]
    assert ml[0] * ml[2] > mg[0] * mg[2]


def test_non_spd_metric_and_fix_spd(tmp_path):
    def tens(v):
        m = np.tile([2.0, 0.0, 3.0], (len(v), 1))
        m[3] = [1.0, 2.0, 1.0]  # indefinite
        m[10] = [-1.0, 0.0, 1.0]
        return m

    path = small_case(tmp_path, tensors=tens)
    with pytest.raises(
        MetricError,
        match=r"field f0: 2 of 64 tensors are NaN/infinite or not symmetric positive-definite; "
        r"the first is at vertex 4 .*--fix-spd",
    ):  # row 3, numbered from 1 as Medit does
        load_field(path)
    f = load_field(path, fix_spd=True)
    assert (np.linalg.eigvalsh(_mats(f.tensors)) > 0).all()
    assert any("--fix-spd: clamped the eigenvalues of 2 tensors" in n for n in f.notes)


def test_nan_in_solution(tmp_path):
    def u(v):
        a = v[:, 0] ** 2
        a[5] = np.nan
        return a

    path = small_case(tmp_path, scalar=u)
    with pytest.raises(SourceError, match=r"--hessian-of 'f0': 1 values are NaN or infinite; the first at vertex 6"):
        load_field(path)


def test_analytic_sources_still_work():
    f = load_field("eq12", eps=0.02, size_scale=2.0)
    assert isinstance(f, AnalyticField) and f.eps == 0.02 and f.size_scale == 2.0
    with pytest.raises(ParameterError, match="--smooth apply to file sources only"):
        load_field("eq11", smooth=3)
    with pytest.raises(SourceError, match="unknown source 'eq99'"):
        load_field("eq99")


# ---------------------------------------------------------------------------- CLI
def test_cli_info(data_dir, capsys):
    assert main(["info", str(data_dir / MMG)]) == 0
    out = capsys.readouterr().out
    assert "15102 vertices, 30100 triangles" in out and "f8" in out and "tensor" in out
    assert main(["info", "--json", str(data_dir / SU2_T)]) == 0
    info = json.loads(capsys.readouterr().out)
    mach = next(f for f in info["fields"] if f["name"] == "mach")
    assert mach["min"][0] < 0.05 and 1.2 < mach["max"][0] < 1.5
    assert info["default_metric"] == "hessian of mach"


def test_cli_convert_round_trips_into_medit(tmp_path, data_dir, capsys):
    out = tmp_path / "mmg_mach.mesh"
    args = ["convert", str(data_dir / MMG), str(out), "--hessian-of", "norm(f1)/f4", "--smooth", "10", "--relax", "0.1"]
    assert main(args) == 0
    ms = load_source(str(data_dir / MMG), hessian_of="norm(f1)/f4", smooth=10, relax=0.1)
    back = read_source(out)
    assert back.fields["f0"].tobytes() == ms.metric.tobytes()  # bit for bit
    assert np.array_equal(back.vertices, ms.vertices)
    vtu = tmp_path / "m.vtu"
    assert main(["convert", str(data_dir / SU2_T), str(vtu)]) == 0
    d = read_source(vtu)
    assert "mach" in d.fields and d.kinds["metric"] == "tensor"


def test_cli_bad_input_exit_2_and_nothing_written(tmp_path, data_dir, capsys):
    out = tmp_path / "o.mesh"
    cases = [
        ["convert", str(data_dir / MMG), str(out)],  # no choice of metric
        ["convert", str(data_dir / MMG), str(out), "--hessian-of", "norm(f1)/f44"],
        ["convert", str(data_dir / MMG), str(out), "--metric-field", "f3"],
        ["convert", str(data_dir / MMG), str(out), "--hessian-of", "f0", "--hmin", "2", "--hmax", "1"],
        ["convert", str(tmp_path / "missing.su2"), str(out)],
        ["info", str(tmp_path / "missing.png")],
    ]
    for args in cases:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert err.startswith("error: "), err
    bad_png = tmp_path / "bad.png"
    bad_png.write_bytes(b"not an image")
    assert main(["convert", str(bad_png), str(out)]) == 2
    assert "not a readable image" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["bad.png"]


def _bad_inputs(tmp_path, data_dir):
    """(label, SOURCE args, expected message regex): every bad input of issue 3 §5, in a folder of its own."""
    src = tmp_path / "in"
    src.mkdir()
    text = (data_dir / MMG).read_text()
    (src / "trunc.mesh").write_text(text[: len(text) // 2])
    g = np.linspace(0, 1, 6)
    X, Y = np.meshgrid(g, g)
    v = np.column_stack([X.ravel(), Y.ravel()])
    t = Delaunay(v).simplices
    medit.write_mesh(src / "count.mesh", v, t)
    medit.write_sol(src / "count.sol", [("u", "scalar", np.ones(len(v) - 2))])
    medit.write_mesh(src / "spd.mesh", v, t)
    m = np.tile([2.0, 0.0, 3.0], (len(v), 1))
    m[7] = [1.0, 2.0, 1.0]
    medit.write_sol(src / "spd.sol", [("m", "tensor", m)])
    medit.write_mesh(src / "nan.mesh", v, t)
    u = v[:, 0] ** 2
    u[4] = np.nan
    medit.write_sol(src / "nan.sol", [("u", "scalar", u)])
    (src / "bad.jpg").write_bytes(b"\xff\xd8\xff\xe0 truncated jpeg")
    return [
        ("truncated mesh", [str(src / "trunc.mesh")], r"trunc\.mesh:\d+: file ends early"),
        (
            "vertex counts differ",
            [str(src / "count.mesh")],
            r"count\.sol:\d+: the solution has 34 vertices but the mesh has 36",
        ),
        ("non-SPD tensors", [str(src / "spd.mesh")], r"1 of 36 tensors .* the first is at vertex 8 .*--fix-spd"),
        ("NaN in solution", [str(src / "nan.mesh")], r"1 values are NaN or infinite; the first at vertex 5"),
        (
            "unknown field",
            [str(data_dir / MMG), "--hessian-of", "f9"],
            r"unknown field 'f9'; available fields: f0, f1, .*f8",
        ),
        ("unreadable image", [str(src / "bad.jpg")], r"bad\.jpg: not a readable image"),
    ]


@pytest.mark.parametrize("command", ["trace", "convert", "topology"])
def test_cli_every_bad_input_exits_2_with_a_clear_error_and_writes_nothing(tmp_path, data_dir, capsys, command):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for label, source_args, message in _bad_inputs(tmp_path, data_dir):
        if command == "trace":
            args = ["trace", *source_args, "-o", str(out_dir / "o.npz"), "--quiet"]
        elif command == "convert":
            args = ["convert", *source_args, str(out_dir / "o.mesh")]
        else:
            args = ["topology", *source_args, "-o", str(out_dir / "o.npz")]
        assert main(args) == 2, label
        err = capsys.readouterr().err
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, (label, err)
        assert __import__("re").search(message, err), (label, err)
        assert os.listdir(out_dir) == [], (label, os.listdir(out_dir))
    # the repair option turns the non-SPD case into a success
    spd = str(tmp_path / "in" / "spd.mesh")
    assert main(["convert", spd, str(out_dir / "fixed.mesh"), "--fix-spd"]) == 0
    assert "--fix-spd: clamped the eigenvalues of 1 tensors" in capsys.readouterr().out
