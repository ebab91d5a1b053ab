"""--domain EXPR (engine.sources.restrict_domain): only the part of a file where EXPR > 0 is kept,
e.g. the fluid of the MMG supersonic case, whose mesh covers the aerofoil's inside too."""

import numpy as np
import pytest
from helpers import grid_mesh, run_engine

from engine.errors import ParameterError, SourceError
from engine.io import SourceData, read_source
from engine.placement import trace
from engine.sources import load_field, load_source, restrict_domain

MMG = "mmg_naca_supersonic/naca-multiSols.mesh"


def naca_inside(xy, margin=2e-3):
    """Points inside the NACA 0012 profile of unit chord (x in [0, 1]), ``margin`` deep."""
    x, y = xy[:, 0], xy[:, 1]
    xc = np.clip(x, 0.0, 1.0)
    yt = 0.6 * (0.2969 * np.sqrt(xc) - 0.1260 * xc - 0.3516 * xc**2 + 0.2843 * xc**3 - 0.1015 * xc**4)
    return (x > margin) & (x < 1.0 - margin) & (np.abs(y) < yt - margin)


def test_the_mmg_fluid_is_traced_and_the_aerofoil_inside_is_not(data_dir):
    path = str(data_dir / MMG)
    whole = load_field(path, hessian_of="norm(f1)/f4")
    fluid = load_field(path, hessian_of="norm(f1)/f4", domain="f6")
    assert len(fluid.triangles) < len(whole.triangles)
    # the profile's inside is outside the restricted field, and no line goes there
    probe = np.array([[0.3, 0.0], [0.5, 0.02], [0.05, 0.0]])
    assert whole.inside(probe).all() and not fluid.inside(probe).any()
    assert naca_inside(trace(whole, seed=0).points).sum() > 50  # the unrestricted trace draws lines inside
    pm = trace(fluid, seed=0)
    assert pm.n_lines > 1000 and naca_inside(pm.points).sum() == 0
    assert fluid.describe()["name"] == whole.describe()["name"]


def test_restriction_keeps_fields_and_names_vertices_as_the_file_does():
    v, t = grid_mesh(5, 5)
    u = v[:, 0] - 0.5  # the right half
    data = SourceData(
        "sq.mesh",
        "medit",
        v,
        t,
        {"u": u, "m": np.tile([1.0, 0, 1], (25, 1))},
        {"u": "scalar", "m": "tensor"},
        index_base=1,
    )
    part = restrict_domain(data, "u")
    assert (part.vertices[:, 0] >= 0.25).all() and len(part.triangles) == 16
    assert part.fields["m"].shape == (len(part.vertices), 3) and np.allclose(
        part.fields["u"], part.vertices[:, 0] - 0.5
    )
    assert part.triangles.max() == len(part.vertices) - 1
    # vertex 0 of the part is the file's vertex 2 (0-based; Medit counts from 1: "vertex 3")
    assert np.allclose(part.vertices[0], v[2]) and part.vertex_name(0) == "vertex 3"
    assert "domain: where u > 0, 16 of 32 triangles (15 vertices)" in part.notes
    assert restrict_domain(part, "u - 0.3").vertex_name(0) == "vertex 4"  # restricted twice
    assert restrict_domain(data, "") is data and restrict_domain(data, None) is data
    assert len(data.triangles) == 32 and data.vertex_ids is None  # the input is untouched


@pytest.mark.parametrize(
    "expr, words",
    [
        ("u - 10", "--domain 'u - 10': the expression is > 0 on no triangle"),
        ("w", "--domain 'w': unknown field 'w'"),
        ("u +", "--domain 'u +': not a valid expression"),
        ("m", "must be one number per vertex"),
        ("log(u)", "the value is NaN or infinite at vertex"),
    ],
)
def test_bad_domains_name_the_file_and_the_option(expr, words):
    v, t = grid_mesh(5, 5)
    data = SourceData(
        "sq.mesh", "medit", v, t, {"u": v[:, 0] - 0.5, "m": np.ones((25, 3))}, {"u": "scalar", "m": "tensor"}
    )
    with pytest.raises(SourceError) as err:
        restrict_domain(data, expr)
    assert str(err.value).startswith("sq.mesh: ") and words in str(err.value)


def test_cli_domain_and_its_errors(data_dir, tmp_path):
    out = tmp_path / "fluid.npz"
    r = run_engine(
        "trace", data_dir / MMG, "--hessian-of", "norm(f1)/f4", "--domain", "f6", "-o", out, "--size-scale", "3"
    )
    assert r.returncode == 0, r.stderr
    with np.load(out) as z:
        assert naca_inside(z["points"]).sum() == 0 and len(z["family"]) > 50
    bad = tmp_path / "bad.npz"
    r = run_engine("trace", data_dir / MMG, "--hessian-of", "norm(f1)/f4", "--domain", "f99", "-o", bad)
    assert r.returncode == 2 and "--domain 'f99': unknown field 'f99'" in r.stderr and not bad.exists()
    r = run_engine("trace", "eq13", "--domain", "f6", "-o", bad)
    assert r.returncode == 2 and "built-in analytic metric" in r.stderr and not bad.exists()


def test_load_source_records_the_domain(data_dir):
    ms = load_source(str(data_dir / MMG), hessian_of="norm(f1)/f4", domain="f6")
    assert ms.description["domain"] == "f6" and any(n.startswith("domain: where f6 > 0") for n in ms.notes)
    assert len(ms.vertices) < len(read_source(str(data_dir / MMG)).vertices)
    with pytest.raises(ParameterError):
        load_field("eq13", domain="x")
