"""Pantograph-catenary interaction: physics checks against closed forms and identities."""

import dataclasses

import numpy as np
import pytest

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.errors import ConvergenceError, InputError
from catenary_io.mesh import build_model
from catenary_io.pantograph import Pantograph, read_pantograph
from catenary_io.presets import en50318
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import simulate
from solvers.statics import solve_static
from solvers.statistics import statistics
from tests.lines import straight_wire

L, T = 60.0, 10e3


@pytest.fixture(scope="module")
def wire_line():
    model = straight_wire(L, T, h=0.5)
    return linearise(model, solve_static(model), damping_ratio=0.05)


def probe(force=100.0):
    """A light one-mass 'pantograph' pressing a constant force (a moving load)."""
    return Pantograph("probe", (1.0,), (0.0,), (5.0,), static_force=force)


def test_slow_moving_load_gives_the_quasi_static_deflection(wire_line):
    # 1 m/s: 1 % of the wave speed, so the dynamic amplification is 1e-4
    s = InteractionSettings(speed_kmh=3.6, dt=5e-3, analysis=(10.0, 50.0))
    tr = simulate(wire_line, [Pan(probe())], s).pans[0]
    sel = (tr.x > 15) & (tr.x < 55)
    a = tr.x[sel]
    # pinned-pinned tensioned beam, load F at a: F/T (a (L - a)/L - sinh(ka) sinh(k(L-a))
    # / (k sinh(kL))), k = sqrt(T / EI): the string's F a (L - a) / (T L) less the bending
    # length's rounding (1 % here)
    k = np.sqrt(T / 195.0)
    rounding = (1 - np.exp(-2 * k * a)) * (1 - np.exp(-2 * k * (L - a))) / (
        2 * k * (1 - np.exp(-2 * k * L)))
    expected = tr.force[sel] / T * (a * (L - a) / L - rounding)
    assert np.abs(tr.wire_uplift[sel] - expected).max() < 3e-3 * expected.max()
    assert np.abs(tr.force[sel] - 100.0).max() < 0.3  # a constant load


def test_little_noise_where_the_contact_point_crosses_nodes():
    # at speed, a contact that stiffens between nodes shows up at v / h; the exact
    # tensioned-beam contact wire keeps it far below the 0-20 Hz content
    h, v = 0.5, 200 / 3.6
    model = straight_wire(120.0, 20e3, h=h)
    line = linearise(model, solve_static(model))
    dt = 2.5e-4
    tr = simulate(line, [Pan(read_pantograph("en50318"))],
                  InteractionSettings(speed_kmh=200, dt=dt, analysis=(20, 100))).pans[0]
    sel = (tr.x > 20) & (tr.x < 100)
    f = tr.force[sel] - tr.force[sel].mean()
    power = np.abs(np.fft.rfft(f * np.hanning(len(f)))) ** 2
    freq = np.fft.rfftfreq(len(f), dt)
    node = (freq > 0.9 * v / h) & (freq < 1.1 * v / h)
    assert np.sqrt(power[node].sum() / power[freq < 20].sum()) < 0.1


@pytest.fixture(scope="module")
def overlap_case():
    """Six EN 50318 spans in two sections overlapping by two spans (1 m elements), and
    two pantographs 40 m apart: the leading one (2 masses) with two strips 0.6 m apart, the
    rear one a DSA380 (3 masses)."""
    from catenary_io.design import layout_sections

    d = en50318(6).with_changes(element_length=1.0, sections=layout_sections(6, 2, 2))
    ff = form_find(build_model(generate(d)))
    line = linearise(ff.model, ff.static)
    assert len(line.wires) == 2
    p = read_pantograph("en50318")
    pans = [Pan(dataclasses.replace(p, strips={"spacing_m": 0.6, "share": 0.5})),
            Pan(read_pantograph("dsa380"), behind=40.0, label="rear")]
    return line, pans


def test_modal_engine_with_every_mode_is_the_full_engine(overlap_case):
    """The compiled modal loop against the generic full-DOF loop, on everything at once:
    two contact wires under the strips, two pantographs, one with two strips, droppers
    going slack (up to 8 at a time here)."""
    line, pans = overlap_case
    base = InteractionSettings(speed_kmh=300, dt=1e-3, run_in=0, run_out=0)
    full = simulate(line, pans, base)
    modal = simulate(line, pans, dataclasses.replace(base, engine="modal", f_cut=1e6))
    assert modal.info["modes"] == full.info["dof"]
    for a, b in zip(full.pans, modal.pans, strict=True):
        assert np.abs(a.force - b.force).max() < 1e-6 * 120
        np.testing.assert_array_equal(a.contacts, b.contacts)
        # and it is a real interaction: the force varies by tens of newtons
        assert a.force.std() > 5
    assert full.pans[0].contacts.max() == 4  # two strips on two wires
    np.testing.assert_allclose(modal.support_uplift, full.support_uplift, atol=1e-9)


@pytest.fixture(scope="module")
def reference_line():
    model = build_model(generate(en50318(10).with_changes(element_length=0.5)))
    ff = form_find(model)
    return linearise(ff.model, ff.static)


def test_mean_contact_force_is_the_static_uplift(reference_line):
    # momentum balance of the pantograph: the time-mean contact force equals the static
    # force less the roof spring's mean force (k2 = 50 N/m: a few newtons at most)
    pan = read_pantograph("en50318")
    r = simulate(reference_line, [Pan(pan)], InteractionSettings(speed_kmh=200, dt=1e-3))
    st = statistics(r)
    assert abs(st.mean - 120.0) < 3.0
    assert st.loss_percent == 0.0
    assert 5 < st.std < 60 and 10 < st.uplift_mm < 120


def test_two_pantographs_both_run_and_report(reference_line):
    pan = read_pantograph("en50318")
    # 200 m apart: the trailing one runs spans 1-7 while the leading one runs 4-10
    s = InteractionSettings(speed_kmh=250, dt=1e-3, analysis=(240.0, 360.0))
    r = simulate(reference_line, [Pan(pan, 0.0, "lead"), Pan(pan, 200.0, "trail")], s)
    lead, trail = statistics(r, 0), statistics(r, 1)
    assert lead.pantograph == "lead" and trail.pantograph == "trail"
    assert abs(lead.mean - 120) < 4 and abs(trail.mean - 120) < 4
    # they run 200 m apart all the time
    assert np.allclose(r.pans[0].x - r.pans[1].x, 200.0)
    # the trailing pantograph meets the wave field of the leading one: a different force
    assert abs(lead.std - trail.std) > 0.5


def test_bad_settings_are_named():
    with pytest.raises(InputError, match="speed"):
        InteractionSettings(speed_kmh=0)
    with pytest.raises(InputError, match="engine"):
        InteractionSettings(speed_kmh=100, engine="fast")


def test_run_across_an_overlap_of_the_example_line():
    from catenary_io.presets import EXAMPLES

    ff = form_find(build_model(generate(EXAMPLES["laka"]())))
    line = linearise(ff.model, ff.static)
    first, second = line.wires[0], line.wires[1]
    a, b = max(first.x[0], second.x[0]), min(first.x[-1], second.x[-1])  # the overlap
    assert b - a > 100
    s = InteractionSettings(speed_kmh=160, dt=1e-3, start=a - 40, end=b + 40,
                            analysis=(a - 30, b + 30))
    r = simulate(line, [Pan(read_pantograph("dsa380"))], s)
    tr = r.pans[0]
    # the pantograph hands over: on the first wire, then on both at once, then the second
    assert tr.contacts.max() == 2
    both = np.where(tr.contacts == 2)[0]
    assert tr.x[both].min() > a and tr.x[both].max() < b
    st = statistics(r)
    assert st.loss_percent == 0.0
    # mean force: static 70 N plus the aerodynamic uplift at 160 km/h (0.00095 v^2 + ...)
    f_static = 70 + 0.00095 * 160**2 + 0.0017 * 160 - 0.2
    assert abs(st.mean - f_static) < 0.05 * f_static


def test_truncated_modal_engine_needs_the_residual_flexibility():
    from solvers.dynamics import Integrator, ModalEngine

    model = build_model(generate(en50318(4).with_changes(element_length=0.5)))
    ff = form_find(model)
    line = linearise(ff.model, ff.static)
    pan = [Pan(read_pantograph("en50318"))]
    s = InteractionSettings(speed_kmh=300, dt=1e-3, run_in=1, run_out=1)
    full = statistics(simulate(line, pan, s))
    integ = Integrator(s.dt, s.alpha)
    corrected = statistics(simulate(line, pan, s, engine=ModalEngine(line, integ, 80.0)))
    plain = statistics(simulate(line, pan, s, engine=ModalEngine(line, integ, 80.0,
                                                                 residual=False)))
    # modes to 80 Hz plus the truncated modes' static flexibility at contact and droppers
    for key in ("mean", "std", "max", "uplift_mm"):
        assert abs(getattr(corrected, key) / getattr(full, key) - 1) < 0.02, key
    # without it the contact and the droppers meet a line that is far too stiff locally
    assert plain.std / full.std - 1 > 0.2


@pytest.mark.parametrize("engine", ["full", "modal"])
def test_contacts_that_do_not_settle_say_where_and_keep_the_steps_done(overlap_case,
                                                                       engine):
    line, pans = overlap_case
    # one active-set iteration is too few once a strip lifts off or a dropper slackens
    s = InteractionSettings(speed_kmh=300, dt=1e-3, run_in=0, run_out=0, engine=engine,
                            f_cut=1e6, max_active_set_iterations=1)
    with pytest.raises(ConvergenceError, match=r"contact at step (\d+) \(t = .* s, leading "
                       r"pantograph at x = .* m\).*did not settle in 1 iteration") as info:
        simulate(line, pans, s)
    step = int(info.value.args[0].split("step ")[1].split()[0])
    partial = info.value.partial
    assert not partial.complete and step > 1
    assert len(partial.t) == step and partial.info["steps"] == step - 1
    assert np.all(np.isfinite(partial.pans[0].force))
