"""The pantograph on a reduced body in Exudyn (converters/exudyn_pantograph.py) against our
engines: the body engine integrates the same equations with its own compiled HHT loop,
the full engine the whole line; a short EN 50318 line (4 spans, 1 m elements) through the
example script's own functions (examples/exudyn_pantograph.py --small)."""

import importlib.util
import sys
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.errors import InputError, SolverError
from catenary_io.flexbody import write_body
from catenary_io.pantograph import read_pantograph
from solvers.body_engine import DENSE_LIMIT, track_of
from solvers.interaction import simulate
from solvers.statistics import statistics
from tests.conftest import EXAMPLES

pytest.importorskip("exudyn")

from converters.exudyn_pantograph import run_pantograph_exudyn  # noqa: E402

QUANTITIES = ("mean", "std", "max", "min", "uplift_mm")


def _example():
    spec = importlib.util.spec_from_file_location("exudyn_example",
                                                  EXAMPLES / "exudyn_pantograph.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def example():
    return _example()


@pytest.fixture(scope="module")
def short(example):
    """(line, body line, body) of EN 50318 in 4 spans of 1 m elements, the body of the
    Done-when: modes to 2.5 x 20 Hz, attachment vectors at the droppers' ends and every
    contact-wire node, the exact bending (637 coordinates; with the droppers' attachment
    vectors alone and cubic bending, 484 coordinates, its minimum is 3.9 % high)."""
    return example.line_and_body(4, 1.0, f_max=50.0, every_node=True)


def test_exudyn_runs_the_en50318_pantograph_as_our_engines_do(example, short, tmp_path,
                                                              monkeypatch):
    """The example at its small size: Exudyn's statistics within 0.3 % of our body
    engine's (the same equations, another integrator: Exudyn's generalized-alpha at the
    spectral radius of our HHT alpha) and within 3 % of the full engine on the whole
    line (the body engine is within 0.9 % of it there); the force histories within 1 N of
    the body engine's; no solution file written."""
    monkeypatch.chdir(tmp_path)
    line, body, _ = short
    runs = dict(example.compare(line, body, (250.0,), 1))
    assert list(tmp_path.iterdir()) == []
    full, ours, exu = (statistics(runs[k], 0) for k in ("full", "body", "exudyn"))
    for q in QUANTITIES:
        assert getattr(exu, q) == pytest.approx(getattr(ours, q), rel=3e-3), q
        assert getattr(exu, q) == pytest.approx(getattr(full, q), rel=0.03), q
    assert exu.mean == pytest.approx(120.0, rel=0.05)  # EN 50318's static force
    a, b = runs["body"], runs["exudyn"]
    np.testing.assert_array_equal(b.t, a.t)
    np.testing.assert_allclose(b.pans[0].force, a.pans[0].force, rtol=0, atol=1.0)
    np.testing.assert_allclose(b.pans[0].head, a.pans[0].head, rtol=0, atol=1e-4)
    np.testing.assert_allclose(b.support_uplift, a.support_uplift, rtol=0, atol=1e-4)
    assert b.engine == "exudyn" and b.info["dof"] == body.n and b.info["wall_s"] > 0
    assert b.info["slack_steps"] > 0  # the droppers slacken, in Exudyn as in our engine
    text = example.row("exudyn", b, full)
    assert text.split()[:3] == ["exudyn", "250", f"{exu.mean:.2f}"]


def test_two_pantographs_on_the_body_file_run_as_in_our_body_engine(short, tmp_path):
    """Two pantographs 60 m apart on the body read back from its file (the trailing one
    loses contact now and then): each one's contact force within 1 N of our body
    engine's at every step, and the same steps out of contact."""
    line, body, reduced = short
    path = tmp_path / "body.h5"
    write_body(path, reduced, line.model.name, track=track_of(line))
    pan = read_pantograph("en50318")
    pans = [Pan(pan, 0.0, "leading"), Pan(pan, 60.0, "trailing")]
    s = InteractionSettings(speed_kmh=250, run_in=1, run_out=1, end=120.0)
    ours, exu = simulate(body, pans, s), run_pantograph_exudyn(str(path), pans, s)
    for i in range(2):
        assert exu.pans[i].name == ours.pans[i].name
        np.testing.assert_allclose(exu.pans[i].force, ours.pans[i].force, rtol=0, atol=1.0)
        lost = ours.pans[i].contacts == 0
        assert np.mean(lost != (exu.pans[i].contacts == 0)) < 1e-3
    assert (ours.pans[1].contacts == 0).any()


def test_a_chain_of_bodies_runs_as_in_our_body_engine(tmp_path):
    """EN 50318 in 5 spans reduced to a chain of two bodies (its folder, as ``catenary
    reduce --chain`` writes it): Exudyn on the joined chain within 0.3 % of our body
    engine's statistics and 1 N of its force at every step."""
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318
    from converters.chain import reduce_line_chain
    from converters.simulate import load_line

    model = build_model(generate(en50318(5).with_changes(element_length=1.0)))
    chain = reduce_line_chain(model, tmp_path, 400, fmax=20.0, check=False)
    assert len(chain.bodies) == 2
    pan = [Pan(read_pantograph("en50318"))]
    s = InteractionSettings(speed_kmh=250, run_in=1, run_out=1)
    ours, exu = simulate(load_line(str(tmp_path)), pan, s), run_pantograph_exudyn(
        str(tmp_path), pan, s)
    np.testing.assert_allclose(exu.pans[0].force, ours.pans[0].force, rtol=0, atol=1.0)
    a, b = statistics(ours, 0), statistics(exu, 0)
    for q in QUANTITIES:
        assert getattr(b, q) == pytest.approx(getattr(a, q), rel=3e-3), q


def test_what_exudyn_cannot_run_is_refused_before_it_starts(short, monkeypatch):
    line, body, _ = short
    pan = [Pan(read_pantograph("en50318"))]
    s = InteractionSettings(speed_kmh=250)
    with pytest.raises(InputError, match="no pantograph"):
        run_pantograph_exudyn(body, [], s)
    with pytest.raises(InputError, match="reduced body or chain"):
        run_pantograph_exudyn(line, pan, s)
    with pytest.raises(InputError, match="too coarse for the body's highest"):
        run_pantograph_exudyn(body, pan, InteractionSettings(speed_kmh=250, dt=0.01))
    lo, _ = body.extent
    with pytest.raises(InputError, match="outside the body's contact wires"):
        run_pantograph_exudyn(body, pan, InteractionSettings(speed_kmh=250, start=lo - 50))
    with pytest.raises(InputError, match="too short for pantographs"):
        run_pantograph_exudyn(body, [*pan, Pan(pan[0].pantograph, 500.0)], s)
    with pytest.raises(InputError, match="Exudyn integrates every mode"):
        run_pantograph_exudyn(replace(body, K=sp.identity(DENSE_LIMIT + 1, format="csr")),
                              pan, s)
    monkeypatch.setitem(sys.modules, "exudyn", None)
    with pytest.raises(InputError, match="pip install exudyn"):
        run_pantograph_exudyn(body, pan, s)


def test_a_step_exudyn_cannot_solve_stops_the_run_with_the_step_named(short, monkeypatch):
    """Newton allowed one iteration: Exudyn's failure comes back as our SolverError with
    the step, its time and the pantograph's place."""
    import converters.exudyn_pantograph as module

    _, body, _ = short
    settings = module._settings

    def one_iteration(exu, s, n_steps):
        sim = settings(exu, s, n_steps)
        sim.timeIntegration.newton.maxIterations = 1
        sim.timeIntegration.newton.maxModifiedNewtonIterations = 1
        return sim

    monkeypatch.setattr(module, "_settings", one_iteration)
    with pytest.raises(SolverError, match=r"stopped at step 1 of \d+ \(t = 0.0005 s, leading "
                                          r"pantograph at x = [\d.]+ m\)"):
        run_pantograph_exudyn(body, [Pan(read_pantograph("en50318"))],
                              InteractionSettings(speed_kmh=250, run_in=1, run_out=1))

