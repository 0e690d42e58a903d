"""The pantograph on a reduced body: the interaction through the body's matrices and the
line's track against the full engine on the whole line, and what a body cannot do."""


import h5py
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.errors import FormatError, InputError
from catenary_io.flexbody import write_body
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.track import read_track
from converters.simulate import load_body, load_line
from solvers.body_engine import body_line, interaction_attachment, track_of
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import simulate
from solvers.reduction import craig_bampton, interface_dofs
from solvers.statistics import statistics
from tests.conftest import run_cli

QUANTITIES = ("mean", "std", "max", "min", "uplift_mm")


def _supports(model):
    pts = model.points
    return np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])


def _line_and_body(design, f_max, exact=False):
    ff = form_find(build_model(generate(design)))
    model, static = ff.model, ff.static
    body = craig_bampton(model, static, interface_dofs(model, _supports(model), (2,)), f_max,
                         attachment=interface_dofs(model, interaction_attachment(model), (2,)),
                         exact_contact_wire=exact)
    return model, static, linearise(model, static), body


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """EN 50318 in 5 spans of 1 m elements, its body for a pantograph run (modes to
    100 Hz, the exact contact-wire bending), and the body's file."""
    model, _, line, body = _line_and_body(en50318(5).with_changes(element_length=1.0), 100.0,
                                          exact=True)
    path = tmp_path_factory.mktemp("body") / "body.h5"
    write_body(path, body, model.name, track=track_of(line))
    return model, line, body, path


def test_two_pantographs_on_a_body_follow_the_full_engine_on_a_short_line(short):
    """Two pantographs 60 m apart on a 5-span line: every EN 50318 quantity of each within
    2 % of the full engine (measured: 0.9 %; the same body to 50 Hz with cubic bending had
    the trailing pantograph's sigma 8 % and minimum 52 % low), and the body file read back
    runs the same numbers as the body in memory."""
    model, line, body, path = short
    pan = read_pantograph("en50318")
    pans = [Pan(pan, 0.0, "leading"), Pan(pan, 60.0, "trailing")]
    s = InteractionSettings(speed_kmh=250, run_in=1, run_out=1)
    full = simulate(line, pans, s)
    mem = simulate(body_line(body, track_of(line)), pans, s)
    on_file = simulate(load_line(str(path)), pans, s)
    for i in range(2):
        np.testing.assert_allclose(on_file.pans[i].force, mem.pans[i].force, rtol=0,
                                   atol=1e-9)
        _within([statistics(mem, i)], [statistics(full, i)], 0.02)
    assert mem.info["engine"] == "body" and mem.info["dof"] == body.size


def test_a_chain_of_recipe_bodies_follows_the_full_engine(monkeypatch):
    """EN 50318 in 6 spans of 1 m elements cut into a chain of recipe bodies (modes to
    100 Hz, attachment vectors at both dropper ends, the exact contact-wire bending), run
    in the chain's modes below 100 Hz plus the others' residual flexibility: every
    quantity within 2 % of the full engine on the line (measured: 0.8 %; the same chain to
    50 Hz with cubic bending had its maximum 6.9 % low). The chain's observation rows are
    sparse, multiplied by the modes a block at a time (``_rows_times``), which must equal
    the sparse product."""
    import solvers.body_engine
    from solvers.body_engine import _rows_times
    from solvers.chain import reduce_chain

    ff = form_find(build_model(generate(en50318(6).with_changes(element_length=1.0))))
    model, static = ff.model, ff.static
    line = linearise(model, static)
    chain = reduce_chain(model, static, 100.0, 700, interface_nodes=_supports(model),
                         attachment_nodes=interaction_attachment(model),
                         exact_contact_wire=True)
    assert len(chain.bodies) >= 2
    bl = body_line(chain, track_of(line))
    X = np.asfortranarray(np.random.default_rng(0).standard_normal((bl.n, 7)))
    for rows in (solvers.body_engine.OBSERVATION_ROWS, 37):  # one block, then many
        monkeypatch.setattr(solvers.body_engine, "OBSERVATION_ROWS", rows)
        np.testing.assert_allclose(_rows_times(bl.O, X), bl.O @ X, rtol=1e-12, atol=1e-12)
    monkeypatch.undo()
    pan = [Pan(read_pantograph("en50318"))]
    s = InteractionSettings(speed_kmh=250, run_in=1, run_out=1)
    full = statistics(simulate(line, pan, s), 0)
    on_chain = simulate(bl, pan, InteractionSettings(speed_kmh=250, run_in=1, run_out=1,
                                                     engine="modal", f_cut=100.0))
    assert on_chain.info["engine"] == "body" and on_chain.info["dof"] < bl.n
    _within([statistics(on_chain, 0)], [full], 0.02)


def test_what_a_body_cannot_represent_is_refused(short, tmp_path):
    model, line, body, path = short
    bl = load_line(str(path))
    pan = [Pan(read_pantograph("en50318"))]
    with pytest.raises(InputError, match="too coarse for the body's highest"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, dt=0.01, filter_hz=20))
    lo, hi = bl.extent
    with pytest.raises(InputError, match="outside the body's contact wires"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, start=lo - 50.0))
    with pytest.raises(InputError, match="outside the body's contact wires"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, analysis=(lo + 60, hi + 100)))
    # a track naming nodes the body does not hold (another line's)
    _, _, other_line, _ = _line_and_body(en50318(6).with_changes(element_length=1.0),
                                                10.0)
    with pytest.raises(InputError, match="holds no row for node"):
        body_line(body, track_of(other_line))
    # a body file without its track: no pantograph can run on it
    bare = tmp_path / "bare.h5"
    write_body(bare, body, model.name)
    with pytest.raises(FormatError, match="/track"):
        read_track(bare)
    res = run_cli(["simulate", str(bare), "en50318", "--speed", "250"])
    assert res.returncode != 0 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "/track" in res.stderr
    res = run_cli(["simulate", str(path), "en50318", "--speed", "250", "--dt", "0.01"])
    assert res.returncode != 0 and "too coarse" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_damaged_track_is_refused_naming_the_dataset(short, tmp_path):
    *_, path = short
    bad = tmp_path / "bad.h5"
    bad.write_bytes(path.read_bytes())
    with h5py.File(bad, "a") as f:
        del f["track/droppers/k"]
        f["track/droppers/k"] = -np.ones(len(f["track/droppers/N0"]))
    with pytest.raises(FormatError, match="droppers/k"):
        read_track(bad)


def _stats(line, speeds, **settings):
    pan = [Pan(read_pantograph("en50318"))]
    return [statistics(simulate(line, pan, InteractionSettings(
        speed_kmh=v, run_in=4, run_out=4, **settings)), 0) for v in speeds]


def _within(stats, refs, rel):
    for st, ref in zip(stats, refs, strict=True):
        for q in QUANTITIES:
            assert getattr(st, q) == pytest.approx(getattr(ref, q), rel=rel), (
                st.speed_kmh, q, getattr(st, q), getattr(ref, q))


def test_en50318_on_its_reduced_body(tmp_path):
    """The reference case at 250 and 300 km/h (0.25 m elements) on its Craig-Bampton body:
    interface at supports and steady arms, fixed-interface modes to 2.5 x 20 Hz (the
    statistics' band), attachment vectors at the contact wire's points, both ends of every
    dropper and every contact-wire node, the exact tensioned-beam bending of the contact
    wire (the full engine's). Every EN 50318 quantity within 2 % of the full engine and of
    the modal engine (modes to 150 Hz + residual flexibility; with modes to 80 Hz its own
    minimum at 250 km/h is 2.2 % below the full engine's). Then the smaller recipe body:
    modes to 5 x 20 Hz and the attachment vectors at the points and droppers only.

    The same for the body of the same line reduced from what a Nastran user has (KGG at
    the GRID geometry and MGG as OP4, the SOL 106 OP2, the deck; ``reduce_nastran`` with
    the same interface, attachment and modes to 2.5 x 20 Hz, its track from the deck at
    the OP2's equilibrium) and read back from its file (measured: minimum -0.10 / +0.48 %,
    everything else within 0.1 %; session 10, with modes to 100 Hz and the droppers alone:
    minimum +0.50 / -0.38 %, and +5.3 / -2.9 % before KGG was turned to the equilibrium
    chords). Measured on our body: within 0.33 % (the minimum at 300 km/h); the same
    modes with the droppers' attachment vectors alone: sigma 2.2 % low at 250 km/h, the
    maximum 3.0 % low at 300 km/h."""
    from converters.en50318 import SPEEDS, reference_model
    from converters.reduce import reduce_nastran
    from solvers.body_engine import CONTACT_POINT_ROLES
    from tests.lines import nastran_files

    ff = form_find(reference_model())
    model, static = ff.model, ff.static
    line = linearise(model, static)
    full = _stats(line, SPEEDS)
    modal = _stats(line, SPEEDS, engine="modal", f_cut=150.0)
    interface = interface_dofs(model, _supports(model), (2,))
    every_node = interaction_attachment(model, CONTACT_POINT_ROLES + ("contact_wire",))
    body = craig_bampton(model, static, interface, 2.5 * 20.0,
                         attachment=interface_dofs(model, every_node, (2,)),
                         exact_contact_wire=True)
    on_body = _stats(body_line(body, track_of(line)), SPEEDS)
    _within(on_body, full, 0.02)
    _within(on_body, modal, 0.02)
    attach = interaction_attachment(model)
    recipe = craig_bampton(model, static, interface, 100.0,
                           attachment=interface_dofs(model, attach, (2,)),
                           exact_contact_wire=True)
    assert recipe.size < body.size
    on_recipe = _stats(body_line(recipe, track_of(line)), SPEEDS)
    _within(on_recipe, full, 0.02)
    _within(on_recipe, modal, 0.02)
    # modes to 50 Hz alone are not enough, the line's own included: the line in its modes
    # to 50 Hz, with the residual flexibility of the rest, misses the minimum at 300 km/h
    # by about 20 % (measured -19.8 %; to 75 Hz -1.2 %, and -2.9 % at 250 km/h; to 100 Hz
    # -0.2 %): the contact wire between droppers answers well above 50 Hz there
    coarse = _stats(line, SPEEDS[1:], engine="modal", f_cut=50.0)[0]
    assert coarse.min < 0.9 * full[1].min, (coarse.min, full[1].min)
    kgg, op2, deck = nastran_files(model, static, tmp_path)
    reduce_nastran(kgg, deck, tmp_path / "nastran.h5", interface_grids=_supports(model),
                   fmax=20.0, attachment_grids=every_node, preload=op2,
                   exact_contact_wire=True)
    _within(_stats(load_body(tmp_path / "nastran.h5"), SPEEDS), full, 0.02)


def test_reduce_then_simulate_on_the_command_line(tmp_path):
    """What a user types: a designed line, its body (attachment vectors at the droppers'
    ends, the steady arms and every contact-wire node, the exact contact-wire bending), the
    pantograph on the body against the pantograph on the line; the body file read by h5py
    has its track, and read back as a user's body, the line's static flexibility at every
    contact-wire node."""
    import json

    line = tmp_path / "line.csv"
    run_cli(["design", "en50318", "--spans", "60x5", "--element-length", "1", "-o",
             str(line)]).check_returncode()
    body = tmp_path / "body.h5"
    res = run_cli(["reduce", str(line), "-o", str(body), "--fmax", "20",
                   "--attachment", "dropper,steady_arm,contact_wire", "--exact-contact-wire"])
    assert res.returncode == 0, res.stderr
    with h5py.File(body) as f:
        assert f["track/wires/0/x"].shape[0] > 100 and len(f["track/droppers/N0"]) == 45
    assert _flexibility_error(load_line(str(line)), load_body(body)) < 1e-6
    runs = {}
    for name, source in (("line", line), ("body", body)):
        res = run_cli(["-q", "simulate", str(source), "en50318", "--speed", "250",
                       "--run-in", "1", "--run-out", "1", "--json"])
        assert res.returncode == 0, res.stderr
        runs[name] = json.loads(res.stdout)["statistics"][0]
    assert runs["body"]["mean"] == pytest.approx(runs["line"]["mean"], rel=0.005)
    assert runs["body"]["std"] == pytest.approx(runs["line"]["std"], rel=0.05)


def _flexibility_error(line, on) -> float:
    """Largest relative difference, over the contact-wire nodes, between the static vertical
    flexibility the pantograph sees on the body ``on`` (a :class:`BodyLine`: its
    observation rows through ``K_r^-1``) and on the full ``line`` (``K^-1``)."""
    dofs, rows = line.wires[0].dofs[:, 0], on.wires[0].dofs[:, 0]
    assert np.array_equal(dofs >= 0, rows >= 0)
    dofs, rows = dofs[dofs >= 0], rows[rows >= 0]
    E = sp.csc_matrix((np.ones(len(dofs)), (dofs, np.arange(len(dofs)))),
                      shape=(line.n, len(dofs)))
    full = (E.T @ sla.splu(line.K.tocsc()).solve(E.toarray())).diagonal()
    O = np.asarray(on.O)[rows]
    return float(np.abs(np.einsum("ij,ji->i", O, np.linalg.solve(on.K, O.T)) / full - 1).max())


def test_attachment_at_every_contact_wire_node_makes_its_static_flexibility_exact():
    """What ``--attachment ...,contact_wire`` is for: a vertical load anywhere on the
    contact wire gets the line's own static deflection from the body, not only at the
    droppers and steady arms. The flexibility the pantograph sees at each contact-wire node,
    against the full line's at the same DOF: exact with every node (measured 2e-14); with
    the points and droppers alone and modes to 20 Hz, 46 % off at the worst node between
    them. With modes to 50 Hz the attachment vectors stay mass-orthogonal to the modes
    (one projection left 1.2e-5 of coupling there, the second 4e-12; FEMBS checks 1e-5)."""
    from solvers.body_engine import CONTACT_POINT_ROLES

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    model, static = ff.model, ff.static
    line = linearise(model, static)
    track = track_of(line)
    interface = interface_dofs(model, _supports(model), (2,))
    errors = {}
    for roles in (CONTACT_POINT_ROLES, CONTACT_POINT_ROLES + ("contact_wire",)):
        att = interface_dofs(model, interaction_attachment(model, roles), (2,))
        body = craig_bampton(model, static, interface, 20.0, attachment=att,
                             exact_contact_wire=True)
        errors[roles[-1]] = _flexibility_error(line, body_line(body, track))
    assert errors["contact_wire"] < 1e-6, errors
    assert errors[CONTACT_POINT_ROLES[-1]] > 1e-2, errors
    body = craig_bampton(model, static, interface, 50.0, attachment=att,
                         exact_contact_wire=True)
    assert body.checks["modal_mass_max_offdiagonal"] < 1e-8
    assert _flexibility_error(line, body_line(body, track)) < 1e-6


def test_an_unknown_attachment_role_is_refused_before_any_work(tmp_path):
    """A typo in ``--attachment`` would build a body without those attachment vectors:
    refused in one line, naming the option and the roles it takes, and nothing written."""
    out = tmp_path / "body.h5"
    res = run_cli(["reduce", "en50318", "-o", str(out), "--attachment",
                   "dropper,contact_wires"])
    assert res.returncode != 0
    assert "--attachment" in res.stderr and "contact_wires" in res.stderr
    assert "contact_wire: every contact-wire node" in res.stderr
    assert "Traceback" not in res.stderr and "form-finding" not in res.stderr
    assert not out.exists()


def test_attachment_vectors_over_the_memory_budget_are_refused_up_front(monkeypatch):
    """Every contact-wire node of a long line makes dense arrays of interior DOF x
    attachment vectors: over ``CATENARY_MAX_ATTACHMENT_GB`` the reduction is refused with
    the size, the budget and the ways out, before the eigensolve; a budget that is not a
    positive number is refused naming the variable."""
    from solvers.body_engine import CONTACT_POINT_ROLES

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    model, static = ff.model, ff.static
    att = interface_dofs(model, interaction_attachment(
        model, CONTACT_POINT_ROLES + ("contact_wire",)), (2,))
    interface = interface_dofs(model, _supports(model), (2,))
    free = linearise(model, static).free
    n_att = len(np.setdiff1d(np.intersect1d(att, free), interface))
    n_interior = len(free) - len(np.intersect1d(interface, free))
    gb = 6 * 8 * n_interior * n_att / 1e9  # six dense arrays of that size
    monkeypatch.setenv("CATENARY_MAX_ATTACHMENT_GB", "0.001")
    with pytest.raises(InputError, match=rf"{n_att} attachment vectors over {n_interior} "
                       rf"interior DOF need about {gb:.3g} GB, above the budget of 0.001 GB.*"
                       "--max-coordinates.*CATENARY_MAX_ATTACHMENT_GB"):
        craig_bampton(model, static, interface, 20.0, attachment=att)
    monkeypatch.setenv("CATENARY_MAX_ATTACHMENT_GB", "lots")
    with pytest.raises(InputError, match="CATENARY_MAX_ATTACHMENT_GB='lots' is not a positive"):
        craig_bampton(model, static, interface, 20.0, attachment=att)
    monkeypatch.setenv("CATENARY_MAX_ATTACHMENT_GB", "1")
    assert craig_bampton(model, static, interface, 20.0, attachment=att).checks["attachment"]


def test_a_body_with_the_exact_bending_is_checked_against_the_line_it_is_a_body_of(tmp_path):
    """``reduce --exact-contact-wire`` stores its checks against the full line with the
    same (exact tensioned-beam) bending, so they measure the reduction alone: that line's
    modes are the interaction's line's (``linearise``, eigenvalues by scipy), and the
    body's frequencies and static deflections hold to them at reduction accuracy. Against
    the cubic line, as before, the same recipe on 5 spans read 1.36 % and 0.9 %."""
    from scipy.sparse.linalg import eigsh

    from converters.reduce import reduce_line
    from solvers.assembly import prepare
    from solvers.dynamics import bending_change_at
    from solvers.modes import EigenRequest, solve_modes

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    model, static = ff.model, ff.static
    line = linearise(model, static)
    asm = prepare(model)
    ours = solve_modes(model, static, EigenRequest(nd=12), assembly=asm,
                       stiffness_change=bending_change_at(model, asm, static)).frequencies
    lam = eigsh(line.K.tocsc(), 12, line.M.tocsc(), sigma=0.0, which="LM")[0]
    np.testing.assert_allclose(ours, np.sqrt(np.sort(lam)) / (2 * np.pi), rtol=1e-7)
    body = reduce_line(model, tmp_path / "body.h5", fmax=20.0, static=static,
                       attachment_roles=("dropper", "steady_arm", "contact_wire"),
                       exact_contact_wire=True)
    assert body.checks["max_frequency_error"] < 1e-4
    assert body.checks["static_deflection_error"] < 1e-8
    assert body.checks["mac_min"] > 0.99


def test_residual_vectors_that_are_rounding_noise_are_dropped():
    """Modes to 10 kHz on 5 m elements keep every interior mode, so what an attachment
    vector adds is rounding noise: the second projection finds it and drops it (the one
    pass before kept all 52 with 0.67 of mass coupling to the modes)."""
    from solvers.body_engine import CONTACT_POINT_ROLES

    ff = form_find(build_model(generate(en50318(2).with_changes(element_length=5.0))))
    model, static = ff.model, ff.static
    att = interaction_attachment(model, CONTACT_POINT_ROLES + ("contact_wire",))
    body = craig_bampton(model, static, interface_dofs(model, _supports(model), (2,)), 1e4,
                         attachment=interface_dofs(model, att, (2,)))
    assert body.checks["attachment"] == 0
    assert body.checks["modes"] == body.checks["full_free_dof"] - body.checks["interface_dof"]
    assert body.checks["modal_mass_max_offdiagonal"] < 1e-12


def test_a_chain_with_the_exact_bending_is_checked_against_that_line(tmp_path):
    """The chain path of the same: ``reduce --max-coordinates --exact-contact-wire`` checks
    the joined chain against the line with the exact bending (its static deflections at
    the contact wire's points to reduction accuracy; against the cubic line about 1 %)."""
    from converters.chain import reduce_line_chain

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    chain = reduce_line_chain(ff.model, tmp_path / "chain", 250, fmax=20.0, static=ff.static,
                              exact_contact_wire=True)
    assert len(chain.bodies) > 1
    assert chain.checks["chain_static_deflection_error"] < 1e-8
    assert chain.checks["chain_max_frequency_error"] < 1e-3


def test_a_regulated_body_with_the_exact_bending_is_refused(tmp_path):
    """Its regulated samples would have the cubic bending: refused before any work."""
    res = run_cli(["reduce", "en50318", "-o", str(tmp_path / "b.h5"), "--tension-range",
                   "0.9,1.1", "--regulated", "--exact-contact-wire"])
    assert res.returncode != 0 and "Traceback" not in res.stderr
    assert "--regulated with --exact-contact-wire" in res.stderr
    assert "form-finding" not in res.stderr
