"""A line as a chain of reduced bodies within a size cap (#19): the joined chain against
the full model (its modes paired by MAC, static deflection, mass), the smallest cap, the
chain folder read by plain JSON and HDF5 readers, and the chain joined in Exudyn."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from catenary_io.errors import InputError

FMAX = 10.0
CAP = 250


@functools.cache
def line():
    """The form-found EN 50318 line (10 spans, one tension section) and its full modes
    below FMAX, its contact-wire points and interface nodes."""
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318
    from solvers.assembly import prepare
    from solvers.formfinding import form_find
    from solvers.modes import EigenRequest, solve_modes

    ff = form_find(build_model(generate(en50318())))
    model, static = ff.model, ff.static
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire])
    interface = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    asm = prepare(model)
    full = solve_modes(model, static, EigenRequest(0.0, FMAX), assembly=asm)
    return model, static, asm, full, interface, np.unique(pts.node[cw])


@functools.cache
def chain(cap: int = CAP):
    from solvers.chain import reduce_chain

    model, static, asm, _, interface, attach = line()
    return reduce_chain(model, static, 2.5 * FMAX, cap, interface_nodes=interface,
                        attachment_nodes=attach, assembly=asm)


def test_joined_chain_reproduces_the_full_line():
    from solvers.chain import chain_checks

    model, static, asm, full, _, attach = line()
    ch = chain()
    assert len(ch.bodies) >= 3 and max(b.size for b in ch.bodies) <= CAP
    # neighbours share their cut nodes: the contact wire and the messenger, every DOF
    joints = ch.joints()
    assert len(joints) == len(ch.bodies) - 1
    assert all(len(j["nodes"]) == 2 for j in joints)
    c = chain_checks(ch, model, asm, static, full, FMAX, load_nodes=attach)
    n_full = int(np.sum((full.frequencies > 0) & (full.frequencies < FMAX)))
    assert c["full_modes_below_fmax"] == n_full == c["chain_modes_below_fmax"]
    assert c["max_frequency_error"] < 5e-3  # every full mode, paired by MAC
    assert c["subspace_min"] > 0.999
    # attachment vectors at every contact-wire point make the static response exact
    assert c["static_deflection_error"] < 1e-6 and c["static_load_points"] == len(attach)
    # each point mass and each element belongs to exactly one body: the mass is exact
    assert c["mass_error"] < 1e-12


def test_cuts_cost_no_accuracy():
    """A cut alone is a static condensation (measured without its residual vectors:
    5 bodies 0.70 % at 10 Hz, 3 bodies 0.14 %, the single body 0.11 %); with them every
    chain is as accurate as the single body of the same modes (measured 0.113 % for 2, 3
    and 6 bodies)."""
    from solvers.chain import chain_checks
    from solvers.reduction import craig_bampton, interface_dofs

    model, static, asm, full, interface, attach = line()
    single = craig_bampton(model, static, interface_dofs(model, interface, (2,)), 2.5 * FMAX,
                           attachment=interface_dofs(model, attach, (2,)), assembly=asm)
    f_full = full.frequencies[(full.frequencies > 0) & (full.frequencies < FMAX)]
    f = single.frequencies()
    err_single = np.max(np.abs(f[f > 0][:len(f_full)] / f_full - 1))
    for cap in (150, 400):
        ch = chain(cap)
        assert ch.checks["cut_nodes"] >= 2
        err = chain_checks(ch, model, asm, static, full, FMAX)["max_frequency_error"]
        assert err < 1.2 * err_single + 1e-4, (cap, err, err_single)


def test_a_cap_below_one_span_names_the_smallest_cap():
    from solvers.chain import reduce_chain

    model, static, asm, _, interface, attach = line()
    with pytest.raises(InputError, match=r"at least (\d+)") as exc:
        reduce_chain(model, static, 2.5 * FMAX, 40, interface_nodes=interface,
                     attachment_nodes=attach, assembly=asm)
    smallest = int(__import__("re").search(r"at least (\d+)", str(exc.value)).group(1))
    ch = reduce_chain(model, static, 2.5 * FMAX, smallest, interface_nodes=interface,
                      attachment_nodes=attach, assembly=asm)
    assert max(b.size for b in ch.bodies) <= smallest


def test_chain_folder_reads_in_plain_json_and_hdf5(tmp_path):
    import h5py

    from catenary_io.chain_file import read_chain
    from converters.chain import reduce_line_chain

    model, static, _, full, _, _ = line()
    folder = tmp_path / "chain"
    ch = reduce_line_chain(model, folder, CAP, fmax=FMAX, static=static, full_modes=full,
                           sid=True, mbdyn=True)
    data = json.loads((folder / "chain.json").read_text())
    assert data["format"] == "catenary-chain" and data["units"]["length"] == "m"
    # the chain's checks and its bodies' are read-only; every body has the chain's
    with pytest.raises(TypeError):
        ch.checks["cut_nodes"] = 0
    assert data["checks"]["cut_nodes"] == ch.checks["cut_nodes"]
    assert all(b.checks["chain_max_frequency_error"] == ch.checks["chain_max_frequency_error"]
               and b.checks["chain_body"] == k + 1 for k, b in enumerate(ch.bodies))
    assert len(data["bodies"]) == len(ch.bodies)
    for entry, body in zip(data["bodies"], ch.bodies, strict=True):
        with h5py.File(folder / entry["file"], "r") as f:
            assert f["M"].shape == (entry["coordinates"],) * 2
            assert f["checks"].attrs["chain_max_frequency_error"] < 5e-3
        assert (folder / entry["files"]["sid"]).exists()
        assert (folder / entry["files"]["mbdyn"]).exists()
        x0, x1 = entry["extent_m"]
        assert x0 <= body.xyz[:, 0].min() + 1e-9 and body.xyz[:, 0].max() <= x1 + 1e-9
    # a joint's nodes are the same place in both bodies it joins
    for j in data["joints"]:
        a, b = j["bodies"]
        for n in j["nodes"]:
            for k in (a, b):
                keys = [(i["node"], i["component"]) for i in data["bodies"][k]["interface"]]
                assert all((n["node"], comp) in keys for comp in n["components"])
    # the checks in the words of `catenary info BODY.h5`
    from converters.results_info import format_results_info, results_info

    text = format_results_info(results_info(folder / "body_02.h5"))
    assert f"body 2 of a chain of {len(ch.bodies)}" in text and "the joined chain" in text
    back = read_chain(folder)
    K0, M0 = ch.assemble()
    K1, M1 = back.assemble()
    assert abs(K1 - K0).max() == 0 and abs(M1 - M0).max() == 0


def test_chain_joined_in_exudyn():
    exu = pytest.importorskip("exudyn", reason="Exudyn is not installed (pip install exudyn)")
    import scipy.sparse.linalg as sla

    from converters.exudyn_body import add_chain, chain_coordinates, chain_force
    from solvers.chain import chain_modes, node_row

    model, _, _, _, _, attach = line()
    ch = chain()
    f, _ = chain_modes(ch, FMAX)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    item = add_chain(mbs, ch)
    mbs.Assemble()
    lam, _ = mbs.ComputeODE2Eigenvalues(convert2Frequencies=False)
    f_exu = np.sqrt(np.abs(lam[:50])) / (2 * np.pi)
    assert np.max(np.abs(f_exu / f[:50] - 1)) < 1e-3
    node = int(attach[len(attach) // 2])
    obj, fv = chain_force(ch, model, item, node, -1000.0)
    mbs.SetObjectParameter(obj, "forceVector", fv.tolist())
    settings = exu.SimulationSettings()
    settings.solutionSettings.writeSolutionToFile = False  # no solution/ folder in the cwd
    settings.staticSolver.verboseMode = 0
    mbs.SolveStatic(settings)
    q = chain_coordinates(mbs, ch, item)
    row = node_row(ch, model, node)
    K, _ = ch.assemble()
    ours = row @ sla.spsolve(K.tocsc(), -1000.0 * row)
    assert abs(row @ q / ours - 1) < 1e-4


def test_main_job_writes_the_chain_and_its_consumer_files(tmp_path):
    from catenary_io.chain_file import read_chain
    from converters.run import read_project, run_project

    project = tmp_path / "p.toml"
    project.write_text('line = "en50318"\nfmax = 5\nmax_coordinates = 120\noutputs = ["body"]\n')
    run_project(project, tmp_path / "out")
    folder = tmp_path / "out" / "body" / "chain"
    chain_back = read_chain(folder)
    assert len(chain_back.bodies) > 1 and max(b.size for b in chain_back.bodies) <= 120
    for k in range(len(chain_back.bodies)):
        for ext in ("h5", "sid", "fem"):
            assert (folder / f"body_{k + 1:02d}.{ext}").stat().st_size > 0
    assert chain_back.checks["chain_max_frequency_error"] < 5e-3
    project.write_text('line = "en50318"\nmax_coordinates = 2.5\n')
    with pytest.raises(InputError, match=r"p.toml:2: field 'max_coordinates'"):
        read_project(project)


def test_cli_chain_cap_too_small_is_one_line(tmp_path):
    from tests.conftest import run_cli

    proc = run_cli(["reduce", "en50318", "--fmax", "5", "--max-coordinates", "20", "-o",
                    str(tmp_path / "chain")])
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "give a cap of at least" in lines[0]
    assert not (tmp_path / "chain" / "chain.json").exists()
