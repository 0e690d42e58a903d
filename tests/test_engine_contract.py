"""The interaction's engine contract (solvers/engine.py): every line and engine implements
its protocol with the protocol's signatures and return shapes, means the same by it, and
runs the same case to the same statistics.

The three engines differ in the basis only, when the modal ones keep every mode: the full
engine integrates the free DOF, the modal engine the line's normal modes, the body engine
the modes of a body. With every mode the modal bases span the same space, HHT-alpha is
linear and the Rayleigh damping is diagonal in the modes, so all three step the same
discrete system: what is left between them is the round-off of the eigenvectors, which
the active sets of contacts and droppers carry. The bound, 1e-6 of the static contact
force on every recorded force and on each statistic, is that of the modal engine against
the full one in tests/test_interaction.py (the overlap case); the truncated engines'
physics (residual flexibility, a Craig-Bampton body to 2 %) are tested there and in
tests/test_body_interaction.py, not again here.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from converters.simulate import prepare_line
from solvers.body_engine import BodyEngine, BodyLine
from solvers.dynamics import FullEngine, Integrator, LinearLine, ModalEngine
from solvers.engine import ContactTables, InteractionEngine, InteractionLine
from solvers.interaction import ContactGeometry, make_engine, simulate
from solvers.statistics import statistics

SETTINGS = InteractionSettings(speed_kmh=250, dt=1e-3, run_in=0, run_out=0)
STATIC_FORCE = 120.0  # [N] the EN 50318 pantograph's
ROUND_OFF = 1e-6  # of the static force: see the module docstring
EVERY_MODE = 1e6  # [Hz] a cut-off above every mode of the line


@pytest.fixture(scope="module")
def line() -> LinearLine:
    """EN 50318 in 3 spans of 2 m elements (684 free DOF, 27 droppers)."""
    return prepare_line(build_model(generate(en50318(3).with_changes(element_length=2.0))))


def as_body(line: LinearLine) -> BodyLine:
    """The line as a body of one piece whose basis is the identity: a Craig-Bampton body
    that keeps every DOF, so the body engine with every mode is exact."""
    return BodyLine("identity body", line.K.toarray(), line.M.toarray(), np.eye(line.n),
                    line.D.toarray(), line.rayleigh, line.N0, line.k_dropper, line.wires,
                    line.support_dofs, line.support_x, line.support_names, f_top=0.0)


@pytest.fixture(scope="module")
def engines(line):
    """Each engine on its line, every mode kept: ``{kind: (line, engine)}``."""
    integ = Integrator(SETTINGS.dt, SETTINGS.alpha)
    body = as_body(line)
    return {"full": (line, FullEngine(line, integ)),
            "modal": (line, ModalEngine(line, integ, EVERY_MODE)),
            "body": (body, BodyEngine(body, integ))}


def _members(protocol) -> list[str]:
    """The protocol's methods, properties and attributes (its own, not object's)."""
    own = [k for k in vars(protocol) if not k.startswith("_")]
    return sorted(set(own) | set(protocol.__annotations__))


def _same_signature(protocol, cls, name):
    want, got = getattr(protocol, name), getattr(cls, name)
    if isinstance(want, property):
        assert isinstance(got, property), (cls.__name__, name, "should be a property")
        return
    shape = [(p.name, p.kind, p.default) for p in inspect.signature(want).parameters.values()]
    have = [(p.name, p.kind, p.default) for p in inspect.signature(got).parameters.values()]
    assert have == shape, (cls.__name__, name, have, shape)


@pytest.mark.parametrize("kind", ["full", "modal", "body"])
def test_each_engine_and_line_implement_the_protocols_with_their_signatures(engines, kind):
    line, engine = engines[kind]
    assert isinstance(engine, InteractionEngine) and isinstance(line, InteractionLine)
    for protocol, obj in ((InteractionEngine, engine), (InteractionLine, line)):
        for name in _members(protocol):
            if callable(vars(protocol).get(name)) or isinstance(vars(protocol).get(name),
                                                                  property):
                _same_signature(protocol, type(obj), name)
            else:  # an attribute: present on the instance
                assert hasattr(obj, name), (type(obj).__name__, name)
    # a thing that has only part of the contract is not taken for an engine
    assert not isinstance(object(), InteractionEngine)
    assert not isinstance(line.wires[0], InteractionLine)


@pytest.mark.parametrize("kind", ["full", "modal", "body"])
def test_each_engine_means_the_same_by_the_contract(engines, kind):
    """The static compliance at a contact point and the support deflection under it, by
    every engine's contact_op / inject / static_solve / observe / values, are those of a
    sparse solve with the line's own stiffness; contact_tables has one shape for all."""
    line, engine = engines[kind]
    K = engines["full"][0].K.tocsc()
    pans = [Pan(read_pantograph("en50318"))]
    geo = ContactGeometry(line, engine, pans, SETTINGS)
    x = 0.5 * (line.wires[0].x[0] + line.wires[0].x[-1]) + 0.37  # between nodes
    ops, *_ = geo.at(np.array([x]))
    one = geo.slots(np.array([[x]]))
    valid = one.valid[0]
    dof, w = one.dof[0][valid][0], one.w[0][valid][0]
    f = np.zeros(K.shape[0])
    np.add.at(f, dof, w)  # a unit force at the contact point, on the free DOF
    u = sla.spsolve(K, f)
    z = engine.static_solve(engine.inject(ops[:1], [1.0], np.zeros(0)))
    assert engine.observe(z, ops[0]) == pytest.approx(w @ u[dof], rel=1e-8)
    spos = engine.to_z(line.support_dofs)
    np.testing.assert_allclose(engine.values(z, spos), u[line.support_dofs], rtol=0,
                               atol=1e-8 * np.abs(u).max())
    pos = np.unique(engine.to_z(one.dof[valid]))
    tables = engine.contact_tables(pos, np.stack([np.arange(len(pos))] * 2, axis=1))
    assert isinstance(tables, ContactTables)
    assert tables.R.shape == (len(pos), len(pos))
    assert tables.G.shape == (len(pos), len(line.N0))
    assert tables.CT is None or tables.CT.shape == (len(pos), engine.n)
    assert (tables.CT is None) == (engine.modes is not None)  # CT: the DOF engine's only
    assert engine.modes in (None, engine.n)


def test_the_same_case_gives_the_same_statistics_on_every_engine(engines, line):
    """One pantograph over the 3 spans at 250 km/h on each engine, every mode kept, made
    the way a user makes them (make_engine from the settings): statistics and forces
    within ROUND_OFF of the static force (module docstring)."""
    pans = [Pan(read_pantograph("en50318"))]
    settings = {"full": SETTINGS,
                "modal": dataclasses.replace(SETTINGS, engine="modal", f_cut=EVERY_MODE),
                "body": SETTINGS}
    runs = {}
    for kind, s in settings.items():
        on = engines[kind][0]
        engine = make_engine(on, s)
        assert engine.kind == kind and type(engine) is type(engines[kind][1])
        runs[kind] = simulate(on, pans, s, engine=engine)
    ref = runs["full"]
    st_ref = statistics(ref)
    # a real interaction: the force varies by tens of newtons, the strip lifts off
    # in the first span (run-in kept in the analysis)
    assert st_ref.std > 5 and st_ref.loss_percent > 0
    for kind in ("modal", "body"):
        r = runs[kind]
        assert r.info["modes"] == ref.info["dof"] == line.n
        assert np.abs(r.pans[0].force - ref.pans[0].force).max() < ROUND_OFF * STATIC_FORCE
        st = statistics(r)
        for q in ("mean", "std", "stat_max", "stat_min", "max", "min"):
            assert abs(getattr(st, q) - getattr(st_ref, q)) < ROUND_OFF * STATIC_FORCE, (
                kind, q)
        assert st.uplift_mm == pytest.approx(st_ref.uplift_mm, rel=1e-6)
        assert st.loss_percent == st_ref.loss_percent
        np.testing.assert_array_equal(r.pans[0].contacts, ref.pans[0].contacts)
