"""Craig-Bampton reduction with geometric stiffness per tension."""

import numpy as np
import pytest

from catenary_io.errors import InputError
from catenary_io.flexbody import read_body, write_body
from catenary_io.formats import read_model
from solvers.assembly import prepare
from solvers.formfinding import form_find
from solvers.modes import EigenRequest, solve_modes, tangent_system
from solvers.reduction import craig_bampton, interface_dofs, static_deflection_check
from tests.lines import conductor, straight_wire


@pytest.fixture(scope="module")
def en50318_body():
    ff = form_find(read_model("en50318"))
    model, static = ff.model, ff.static
    pts = model.points
    nodes = pts.node[np.isin(pts.role, ["support", "steady_arm"])]
    body = craig_bampton(model, static, interface_dofs(model, nodes, (0, 2)), 50.0)
    return model, static, body


@pytest.fixture(scope="module")
def en50318_vertical():
    """The form-found EN 50318 line and its vertical interface at supports and steady
    arms."""
    ff = form_find(read_model("en50318"))
    pts = ff.model.points
    nodes = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    return ff.model, ff.static, interface_dofs(ff.model, nodes, (2,))


def test_reduced_frequencies_within_one_percent(en50318_body):
    model, static, body = en50318_body
    full = solve_modes(model, static, EigenRequest(0, 20)).frequencies
    reduced = body.frequencies()
    reduced = reduced[reduced > 0][: len(full)]
    assert np.max(np.abs(reduced / full - 1)) < 0.01
    assert body.checks["modal_mass_max_offdiagonal"] < 1e-5  # the check FEMBS makes
    assert body.size < 0.2 * body.checks["full_free_dof"]


def test_static_deflection_exact_at_interface_points():
    from solvers.statics import solve_static

    m = straight_wire(60.0, 20e3, h=0.5, points=[(15.0, "point"), (37.5, "point")])

    st = solve_static(m)
    nodes = m.points.node[m.points.role == "point"]
    dofs = interface_dofs(m, nodes, (2,))
    body = craig_bampton(m, st, dofs, 20.0)
    asm = prepare(m)
    K, _ = tangent_system(asm, st)
    where = np.full(asm.n, -1)
    where[asm.dof.free] = np.arange(len(asm.dof.free))
    assert static_deflection_check(body, K, where[dofs]) < 1e-8


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_tension_rescaling_against_full_runs(scale):
    """Reduce at T, evaluate at 0.5 T and 2 T against full models at those tensions."""
    T = 20e3
    cond = conductor(EI=195.0)
    m = straight_wire(60.0, T, h=0.5, cond=cond, points=[(20.0, "point"), (40.0, "point")])
    from solvers.statics import solve_static

    body = craig_bampton(m, solve_static(m), interface_dofs(
        m, m.points.node[m.points.role == "point"], (0, 2)), 60.0)
    other = straight_wire(60.0, T * scale, h=0.5, cond=cond,
                          points=[(20.0, "point"), (40.0, "point")])
    full = solve_modes(other, solve_static(other), EigenRequest(0, 15)).frequencies
    reduced = body.frequencies(body.tensions * scale)
    reduced = reduced[reduced > 0][: len(full)]
    assert np.max(np.abs(reduced / full - 1)) < 0.01


def test_tension_range_keeps_a_rescaled_sagging_line_right(en50318_vertical):
    """Reduce the (sagging, dropper-held) EN 50318 line at T, rescale the body's tensions
    to 0.5 T and 2 T, and compare with the full model under the same rescaling
    ``K + sum_g (s - 1) T_g K_G,g`` solved by the full eigen-solver: what the reduction
    is answerable for. (Against full nonlinear runs at those tensions the rescaling
    formula itself is off on this line: the sag and the droppers' state change.)"""
    from solvers.assembly import geometric_stiffness, internal_force
    from solvers.modes import eigen_by_parts

    model, static, inter = en50318_vertical
    plain = craig_bampton(model, static, inter, 25.0)
    ranged = craig_bampton(model, static, inter, 25.0, tension_scales=(0.5, 2.0),
                           scale_band=10.0)
    asm = prepare(model)
    u = static.final.reshape(-1)
    N, _, K = internal_force(asm, u, asm.unstressed)
    roles = model.element_roles
    KG = sum(geometric_stiffness(asm, u, np.where(roles == g)[0], N) for g in plain.groups)
    free = asm.dof.free
    M = asm.M[free][:, free].tocsc()
    errors = {}
    for scale in (0.5, 2.0):
        Ks = (K + (scale - 1) * KG)[free][:, free].tocsc()
        lam = np.sort(np.concatenate([v for _, v, _ in eigen_by_parts(Ks, M, -1.0,
                                                                      (2 * np.pi * 10) ** 2)]))
        full = np.sqrt(lam) / (2 * np.pi)
        for name, body in (("plain", plain), ("ranged", ranged)):
            red = body.frequencies(body.tensions * scale)
            red = red[red > 0][: len(full)]
            errors[name, scale] = np.max(np.abs(red / full - 1))
    assert errors["ranged", 0.5] < 2e-3 and errors["ranged", 2.0] < 2e-3
    assert errors["plain", 0.5] > 0.01  # the modes at T alone do not carry 0.5 T
    assert ranged.checks["modal_mass_max_offdiagonal"] < 1e-10


@pytest.mark.parametrize("scale", [0.9, 1.1])
def test_rescaled_sagging_body_against_nonlinear_runs_within_ten_percent(en50318_vertical,
                                                                       scale):
    """Against full nonlinear runs (same unstressed lengths, anchor tensions scaled) the
    rescaling formula holds on a sagging, dropper-held line only near T: within 1 % for
    +-10 % (measured: 0.6 / 0.5 %); at 0.5 T / 2 T its fixed geometry is 9 % / 35 % off,
    as the sag and the droppers' state change (slack at 2 T)."""
    import dataclasses

    from solvers.statics import solve_static

    model, static, inter = en50318_vertical
    body = craig_bampton(model, static, inter, 25.0, tension_scales=(0.5, 2.0),
                         scale_band=10.0)
    wires = tuple(dataclasses.replace(w, tension=w.tension * scale) for w in model.wires)
    other = model.replace(wires=wires, forces=dataclasses.replace(
        model.forces, vector=model.forces.vector * scale))
    full = solve_modes(other, solve_static(other), EigenRequest(0, 10.0)).frequencies
    red = body.frequencies(body.tensions * scale)
    red = red[red > 0][: len(full)]
    assert len(red) == len(full)
    assert np.max(np.abs(red / full - 1)) < 0.01


def test_body_file_round_trip(tmp_path, en50318_body):
    model, _, body = en50318_body
    back = read_body(write_body(tmp_path / "body.h5", body, model.name))
    for name in ("M", "K", "K_E", "K_G", "basis", "tensions", "interface_dofs"):
        np.testing.assert_array_equal(getattr(back, name), getattr(body, name))
    assert back.groups == body.groups and back.checks["modes"] == body.checks["modes"]
    np.testing.assert_allclose(back.stiffness(), body.K, rtol=1e-10, atol=1e-6)


def test_reduce_command(tmp_path):
    from click.testing import CliRunner

    from converters.cli import cli

    out = tmp_path / "body.h5"
    res = CliRunner().invoke(cli, ["reduce", "en50318", "-o", str(out), "--fmax", "10"])
    assert res.exit_code == 0, res.output
    body = read_body(out)
    c = body.checks
    assert c["max_frequency_error"] < 0.01
    assert c["full_modes_below_fmax"] > 100
    # the stored checks: every full mode below fmax lies in the body's modal span (pair
    # MACs alone can be low inside clusters of near-equal modes), the interface-fixed
    # body has the CB modes, the node masses add up to the model's (wires + clamps +
    # steady arms, summed another way), the centre of mass lies on the line
    assert c["subspace_min"] > 0.99 and c["mac_modes"] == c["full_modes_below_fmax"]
    assert c["fixed_interface_frequency_error"] < 1e-6
    model = read_model("en50318")
    assert c["mass"] == pytest.approx(model.total_mass(), rel=1e-9)
    x = model.nodes.xyz[:, 0]
    assert x.min() < c["centre_of_mass"][0] < x.max()
    assert np.all(np.linalg.eigvalsh(c["inertia"]) > 0)
    # contact-wire point loads through modes alone: a few % off (attachment vectors fix it)
    assert c["static_load_points"] > 50 and 1e-3 < c["static_deflection_error"] < 0.2


def test_residual_attachment_vectors_make_contact_wire_loads_exact():
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318

    ff = form_find(build_model(generate(en50318(3))))
    model, static = ff.model, ff.static
    pts = model.points
    roles = np.array([model.wires[w].role for w in pts.wire], dtype=object)
    sup = pts.node[np.isin(pts.role, ["support", "steady_arm"])]
    cw = pts.node[(pts.role == "dropper") & (roles == "contact_wire")]
    interface = interface_dofs(model, sup, (2,))
    loads = interface_dofs(model, cw, (2,))
    plain = craig_bampton(model, static, interface, 25.0)
    att = craig_bampton(model, static, interface, 25.0, attachment=loads)
    assert att.checks["attachment"] == len(cw)
    assert att.checks["modal_mass_max_offdiagonal"] < 1e-8
    asm = prepare(model)
    K, _ = tangent_system(asm, static)
    where = np.full(asm.n, -1)
    where[asm.dof.free] = np.arange(len(asm.dof.free))
    # without them a point load at a dropper clamp is seen through the modes only
    assert static_deflection_check(plain, K, where[loads]) > 1e-3
    assert static_deflection_check(att, K, where[loads]) < 1e-8
    # and the body's spectrum below the band stays right
    full = solve_modes(model, static, EigenRequest(0, 10.0)).frequencies
    red = att.frequencies()
    red = red[red > 0][: len(full)]
    assert np.max(np.abs(red / full - 1)) < 0.01


def test_reduction_from_nastran_gset_matrices(tmp_path):
    """KGG/MGG in Nastran's g-set order (grid id, six components) with the deck's grids
    and SPCs: the body reproduces the full prestressed model's modes."""
    from catenary_io.bdf import DeckSettings, write_deck
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.op4 import write_op4
    from catenary_io.presets import en50318
    from converters.reduce import reduce_nastran
    from solvers.assembly import internal_force

    ff = form_find(build_model(generate(en50318(3))))
    model, static = ff.model, ff.static
    asm = prepare(model)
    _, _, K = internal_force(asm, static.final.reshape(-1), asm.unstressed)
    order = np.argsort(model.nodes.ids, kind="stable")
    g = (6 * order[:, None] + np.arange(6)[None, :]).reshape(-1)  # g-set row -> our DOF
    write_op4(tmp_path / "kgg.op4", {"KGG": K[g][:, g], "MGG": asm.M[g][:, g]})
    deck = write_deck(model, tmp_path / "line.bdf", "sol103preload", DeckSettings())
    sup = np.unique(model.points.node[np.isin(model.points.role, ["support", "steady_arm"])])
    body = reduce_nastran(tmp_path / "kgg.op4", deck, tmp_path / "body.h5",
                          interface_grids=sup, components=(3,), fmax=10.0)
    full = solve_modes(model, static, EigenRequest(0, 10.0)).frequencies
    red = body.frequencies()
    red = red[red > 0][: len(full)]
    assert len(red) == len(full)
    assert np.max(np.abs(red / full - 1)) < 0.01
    assert read_body(tmp_path / "body.h5").size == body.size


def test_nastran_kgg_turned_to_the_equilibrium_is_the_reference_tangent(tmp_path):
    """KGG at the GRID geometry plus the differential stiffness of the SOL 106 forces is
    the tangent of no state: the chords it holds the messenger's axial stiffness along are
    up to 2e-3 rad off the equilibrium ones, and EA / L is about 800 N / l. With the axial
    stiffness turned to the equilibrium chords the sum is the reference solver's tangent
    (independently: its own internal-force derivative at its own equilibrium); the static
    compliance under vertical loads at every node then agrees to 1e-5 where it was 1e-3
    off (measured 1.5e-6 against 1.1e-3)."""
    import scipy.sparse.linalg as sla

    from catenary_io.bdf_read import read_deck
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318
    from converters.reduce import gset_matrices, nastran_preload
    from solvers.assembly import elastic_geometry_update, geometric_stiffness
    from tests.lines import nastran_files

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    kgg, op2, bdf = nastran_files(ff.model, ff.static, tmp_path)
    model = read_deck(bdf).model
    K, _ = gset_matrices(kgg, model)
    asm = prepare(model)
    u, N = nastran_preload(op2, model)
    K_diff = geometric_stiffness(asm, u, np.arange(len(N)), N)
    K_ref, _ = tangent_system(prepare(ff.model), ff.static)
    free = asm.dof.free
    loads = np.zeros(asm.n)
    loads[2::6] = np.random.default_rng(0).standard_normal(asm.n // 6)
    reference = sla.spsolve(K_ref.tocsc(), loads[free])

    def compliance_error(K_tangent):
        ours = sla.spsolve(K_tangent[free][:, free].tocsc(), loads[free])
        return np.linalg.norm(ours - reference) / np.linalg.norm(reference)

    assert compliance_error(K + K_diff) > 3e-4
    assert compliance_error(K + elastic_geometry_update(asm, u) + K_diff) < 1e-5


def test_reduction_from_nastran_elastic_kgg_and_its_sol106_preload(tmp_path):
    """What a Nastran user has: KGG assembled before the load (the linear elastic stiffness
    at the GRID geometry, built here as the textbook truss/beam matrix), MGG, and the
    SOL 106 OP2 with displacements and element forces. The differential stiffness from the
    OP2 makes the body the prestressed line's; without it the line is nearly a mechanism."""
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.op2 import write_op2
    from catenary_io.presets import en50318
    from converters.reduce import reduce_nastran
    from tests.lines import nastran_files

    ff = form_find(build_model(generate(en50318(3))))
    model, static = ff.model, ff.static
    _, _, deck = nastran_files(model, static, tmp_path)
    sup = np.unique(model.points.node[np.isin(model.points.role, ["support", "steady_arm"])])
    full = solve_modes(model, static, EigenRequest(0, 10.0)).frequencies

    body = reduce_nastran(tmp_path / "kgg.op4", deck, tmp_path / "body.h5",
                          interface_grids=sup, fmax=10.0, preload=tmp_path / "sol106.op2")
    red = body.frequencies()
    red = red[red > 0][: len(full)]
    assert len(red) == len(full)
    assert np.max(np.abs(red / full - 1)) < 0.01
    assert body.groups == ("contact_wire", "messenger_wire")
    cw, mw = (np.mean([w.tension for w in model.wires if w.role == r]) for r in body.groups)
    np.testing.assert_allclose(body.tensions, [cw, mw], rtol=1e-6)
    np.testing.assert_allclose(body.stiffness(), body.K, rtol=1e-9, atol=1e-6 * np.abs(
        body.K).max())

    bare = reduce_nastran(tmp_path / "kgg.op4", deck, tmp_path / "bare.h5",
                          interface_grids=sup, fmax=10.0).frequencies()
    bare = bare[bare > 1e-3]
    assert bare[0] < 0.5 * full[0]  # the tension's stiffness is what holds a wire
    with pytest.raises(InputError, match="--preload"):
        reduce_nastran(tmp_path / "kgg.op4", deck, tmp_path / "r.h5", interface_grids=sup,
                       fmax=10.0, tension_range=(0.5, 2.0))
    ranged = reduce_nastran(tmp_path / "kgg.op4", deck, tmp_path / "r.h5", interface_grids=sup,
                            fmax=10.0, preload=tmp_path / "sol106.op2", tension_range=(0.5,))
    assert ranged.size > body.size
    red = ranged.frequencies()
    assert np.max(np.abs(red[red > 0][: len(full)] / full - 1)) < 0.01

    # the command line, and a preload that is not the full load: one line, exit non-zero
    from click.testing import CliRunner

    from converters.cli import cli

    args = ["reduce", str(tmp_path / "kgg.op4"), "--deck", str(deck), "--interface-grids",
            ",".join(str(s) for s in sup), "--fmax", "10", "-o", str(tmp_path / "c.h5")]
    res = CliRunner().invoke(cli, args + ["--preload", str(tmp_path / "sol106.op2")])
    assert res.exit_code == 0, res.output
    assert "tension groups contact_wire, messenger_wire" in res.output
    import dataclasses

    half = dataclasses.replace(static, load_factors=static.load_factors * 0.5)
    write_op2(tmp_path / "half.op2", half)
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "converters.cli", *args, "--preload",
                           str(tmp_path / "half.op2")], text=True, capture_output=True)
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1
    assert "half.op2" in proc.stderr and "did not reach the full load" in proc.stderr


def test_checks_are_read_only_and_new_checks_make_a_new_body(tmp_path, en50318_body):
    import dataclasses

    import h5py

    model, _, body = en50318_body
    with pytest.raises(TypeError):
        body.checks["modes"] = 0
    with pytest.raises(AttributeError):
        body.checks.update(modes=0)
    new = body.with_checks({"centre_of_mass": np.array([1.0, 2.0, 3.0]), "modes": -1})
    assert body.checks["modes"] > 0 and "centre_of_mass" not in body.checks
    assert new.checks["modes"] == -1 and list(new.checks)[: len(body.checks)] == list(
        body.checks)
    with pytest.raises(ValueError):
        new.checks["centre_of_mass"][0] = 0.0  # its arrays are read-only views
    assert dataclasses.replace(new, checks={"a": 1}).checks == {"a": 1}
    import pickle  # a copy (what a worker process gets) is read-only too

    copied = pickle.loads(pickle.dumps(new.checks))
    assert list(copied) == list(new.checks)
    with pytest.raises(ValueError):
        copied["centre_of_mass"][0] = 0.0
    # the body file holds the checks as attributes of /checks, as h5py reads them
    path = write_body(tmp_path / "body.h5", new, model.name)
    with h5py.File(path, "r") as f:
        attrs = dict(f["checks"].attrs)
    assert set(attrs) == set(new.checks) and attrs["modes"] == -1
    np.testing.assert_array_equal(attrs["centre_of_mass"], [1.0, 2.0, 3.0])
    back = read_body(path).checks
    assert set(back) == set(new.checks)
    with pytest.raises(TypeError):
        back["modes"] = 0


def test_mass_checks_and_index_error_against_closed_forms():
    from types import SimpleNamespace

    from solvers.body_checks import index_error, mass_checks

    # unit masses at x = 0 and 2 m: centre at 1 m, inertia about it diag(0, 2, 2) kg m^2
    body = SimpleNamespace(node_mass=np.array([1.0, 1.0]),
                           xyz=np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    c = mass_checks(body, SimpleNamespace(total_mass=lambda: 2.5))
    assert c["mass"] == 2.0 and c["mass_error"] == pytest.approx(0.2)
    np.testing.assert_allclose(c["centre_of_mass"], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(c["inertia"], np.diag([0.0, 2.0, 2.0]), atol=1e-15)
    assert index_error(np.array([1.0, 2.2]), np.array([1.0, 2.0])) == pytest.approx(0.1)
    assert index_error(np.array([1.0]), np.array([1.0, 2.0])) == np.inf  # a mode missing
    assert index_error(np.zeros(0), np.zeros(0)) == 0.0
