"""The two families in two threads (engine.placement: the minor family beside the major one).

The families never look at each other, so a trace in one thread and a trace in two give the
same pseudo-mesh, array for array; the lines come phase by phase (separatrices, then each probe
round), major before minor within a phase. Progress, cancellation and errors go through the
calling thread, and no helper thread outlives a trace.
"""

import threading

import numpy as np
import pytest

from engine.errors import Cancelled, ParameterError
from engine.fields import AnalyticField
from engine.io import read_source
from engine.placement import trace
from engine.sources import load_source
from scripts.shared_data import shared_data_dir

SU2 = shared_data_dir() / "su2_naca0012_transonic" / "mesh_NACA0012_inv.su2"
ARRAYS = ("points", "offsets", "family", "stop_reason", "line_origin", "anisotropy", "sizes", "arclength")


@pytest.fixture(scope="module")
def su2_field():
    if not SU2.exists():
        pytest.fail(f"shared data not found: {SU2}")
    return load_source(read_source(str(SU2)), hessian_of="mach").to_field()


def _assert_same(a, b):
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.timings["seeds_popped"] == b.timings["seeds_popped"]
    assert a.timings["seeds_rejected"] == b.timings["seeds_rejected"]
    assert a.timings["probe_rounds"] == b.timings["probe_rounds"]


@pytest.mark.parametrize("case", ["su2", "eq13"])
def test_one_thread_and_two_trace_the_same_pseudomesh(case, su2_field):
    field = su2_field if case == "su2" else AnalyticField("eq13")
    one = trace(field, seed=1, threads=1)
    two = trace(field, seed=1, threads=2)
    assert one.n_lines > 200 and (one.family == 0).any() and (one.family == 1).any()
    if case == "su2":
        assert (one.line_origin == 1).sum() > 50  # separatrices of both families
    _assert_same(one, two)
    _assert_same(two, trace(field, seed=1))  # the default (two threads on this machine's 2 cores)


def test_lines_come_phase_by_phase_major_first(su2_field):
    pm = trace(su2_field, seed=0, threads=2)
    origin, family = pm.line_origin, pm.family
    n_sep = int((origin == 1).sum())
    assert np.all(origin[:n_sep] == 1) and np.all(origin[n_sep:] == 0)  # separatrices first
    assert np.all(np.diff(family[:n_sep].astype(int)) >= 0)  # their major lines, then minor
    # every heap phase is a run of major lines then a run of minor ones: the family changes
    # from minor back to major only where a probe round begins (at most rounds - 1 times)
    back = int(np.sum(np.diff(family[n_sep:].astype(int)) < 0))
    assert back <= pm.timings["probe_rounds"] - 1


def _helpers_alive():
    names = ("pseudomesh-minor-family", "pseudomesh-probes", "pseudomesh-cross-field")
    return [t for t in threading.enumerate() if t.name in names and t.is_alive()]


def test_a_cancel_after_the_topology_leaves_no_probe_helper():
    """With two threads the probes are spread beside the topology: a cancel at the poll after
    the topology waits for that helper, then goes on."""
    field = AnalyticField("eq13", size_scale=0.1)  # many probes, no topology: the helper is still running
    polls = []

    def cancel():
        polls.append(1)
        return len(polls) == 2  # the first poll is before the topology, the second after it

    with pytest.raises(Cancelled):
        trace(field, cancel=cancel, threads=2, separatrices=False, isotropic="blank", max_cells=float("inf"))
    assert len(polls) == 2
    assert not _helpers_alive()


def test_probes_spread_beside_the_topology_are_those_spread_after_it():
    """The early probes (two threads, a field that is not filled) are the trace's probes: the
    same probe rounds and seeds as one thread, and the main thread waited for them no longer
    than they took."""
    field = AnalyticField("eq13")
    one, two = trace(field, seed=3, threads=1), trace(field, seed=3, threads=2)
    _assert_same(one, two)
    assert two.timings["probes_wait"] <= two.timings["probes"] + 1e-3
    assert one.timings["probes_wait"] >= one.timings["probes"]


def test_a_filled_metrics_cross_field_and_probes_are_computed_beside_other_work(su2_field, monkeypatch):
    """Two threads on a filled metric (SU2): the cross field is computed in a helper beside the
    topology (started before it), the probes in a helper beside the separatrices; the families
    wait for the probes no longer than they took, the output is one thread's, and no helper
    outlives the trace."""
    import engine.crossfield as crossfield
    import engine.topology as topology

    events = []
    cross_field, separatrix_seeds = crossfield.cross_field, topology.separatrix_seeds

    def traced_cross_field(field, *a, **k):
        events.append(("cross field", threading.current_thread().name))
        return cross_field(field, *a, **k)

    def traced_topology(field, *a, **k):
        events.append(("topology", threading.current_thread().name))
        return separatrix_seeds(field, *a, **k)

    monkeypatch.setattr(crossfield, "cross_field", traced_cross_field)
    monkeypatch.setattr(topology, "separatrix_seeds", traced_topology)
    two = trace(su2_field, seed=2, threads=2)
    # the helper starts before the topology; which of the two calls comes first is the scheduler's
    assert sorted(events) == [("cross field", "pseudomesh-cross-field"), ("topology", "MainThread")], events
    assert two.timings["probes_wait"] <= two.timings["probes"] + 1e-3
    assert not _helpers_alive()
    events.clear()
    one = trace(su2_field, seed=2, threads=1)
    assert events == [("topology", "MainThread"), ("cross field", "MainThread")], events
    _assert_same(one, two)


def test_an_error_in_the_cross_field_helper_is_raised_in_the_trace(su2_field, monkeypatch):
    import engine.crossfield as crossfield

    def broken(field, *a, **k):
        raise RuntimeError("cross field broke")

    monkeypatch.setattr(crossfield, "cross_field", broken)
    with pytest.raises(RuntimeError, match="cross field broke"):
        trace(su2_field, threads=2)
    assert not _helpers_alive()


def test_cancel_during_the_saturation_stops_both_families(su2_field):
    ticks = []

    def cancel():
        ticks.append(1)
        return len(ticks) > 4  # after the topology, the probes and a first batch

    with pytest.raises(Cancelled):
        trace(su2_field, cancel=cancel, threads=2)
    assert len(ticks) == 5
    assert not _helpers_alive()


def test_an_error_in_the_progress_callback_stops_the_helper_and_is_raised(su2_field):
    def progress(fraction, message):
        if message.startswith("tracing"):
            raise RuntimeError("the caller's progress bar broke")

    with pytest.raises(RuntimeError, match="progress bar broke"):
        trace(su2_field, progress=progress, threads=2)
    assert not _helpers_alive()


def test_threads_must_be_one_or_two():
    for bad in (0, 3, "2"):
        with pytest.raises(ParameterError, match="threads must be 1 or 2"):
            trace(AnalyticField("eq13"), threads=bad)


def test_a_family_run_keeps_no_store_for_the_other_family():
    """Each family's _Saturation has an item store of its own family only: the other one has no
    room for items and is never grown, even when the family's own store grows."""
    from engine.params import resolve
    from engine.placement import _param_vector, _Saturation, metric_probes

    field = AnalyticField("eq12", size_scale=0.4)
    p = resolve("default")
    sat = _Saturation(field, _param_vector(p), 1)
    cap = len(sat.stores[1].tree.item_xy)
    probes = metric_probes(field.data, np.asarray(field.bbox, np.float64), p["probe_spacing"], 0)
    xy, tensors = np.ascontiguousarray(probes[:, :2]), np.ascontiguousarray(probes[:, 3:6])
    sat.push(xy, np.ones(len(xy), np.int64), np.full(len(xy), 0.5), tensors)
    sat.run_heap(lambda *a: None)
    assert sat.n_lines > 50 and (sat.lines.family[: sat.n_lines] == 1).all()
    assert len(sat.stores[1].tree.item_xy) > cap  # grown
    assert len(sat.stores[0].tree.item_xy) == 0 and sat.stores[0].tree.counts[1] == 0


@pytest.mark.parametrize(
    "name, kw, filled", [("eq11", {}, True), ("eq12", {}, False), ("eq12", {"eps": 0.0}, True), ("eq13", {}, False)]
)
def test_the_fill_guess_before_the_topology_matches_the_fill(name, kw, filled):
    """The probes are spread beside the topology only when the field will not be filled (they
    would be spread on the wrong field): the guess agrees with what the trace then does."""
    from engine.params import resolve
    from engine.placement import _fill_expected

    field = AnalyticField(name, **kw)
    assert _fill_expected(field, resolve("default")) is filled
    assert not _fill_expected(field, resolve("default", isotropic="blank"))
    pm = trace(field, seed=0)
    assert ("cross_singularities" in pm.extras or any("filled with" in m for m in pm.messages)) is filled


@pytest.mark.parametrize("kind", ["p1", "grid"])
def test_isotropic_nodes_on_a_degenerate_curve_make_no_fill_guess(kind):
    """eq13 sampled on a small grid: 4 of its 48 nodes lie on a degenerate curve (isotropic), but
    no triangle or cell is isotropic at every node; the topology finds no isotropic region, and
    the guess agrees (it once counted nodes: a cross field computed for nothing)."""
    from engine.eigen import anisotropy
    from engine.params import resolve
    from engine.placement import _fill_expected
    from engine.warmup import _tiny_field

    field = _tiny_field(kind)
    assert np.mean(anisotropy(np.reshape(field.tensors, (-1, 3))) < 1e-3) > 0.05
    assert not _fill_expected(field, resolve("default"))
    pm = trace(field, seed=0)
    assert "cross_singularities" not in pm.extras and not any("filled with" in m for m in pm.messages)


def test_the_fill_guess_on_a_cfd_metric(su2_field):
    from engine.params import resolve
    from engine.placement import _fill_expected

    assert _fill_expected(su2_field, resolve("default"))
    assert any("filled with" in m for m in trace(su2_field, seed=0).messages)
