"""MBDyn's main input of a chain of reduced bodies (#19): ``chain.mbd`` as the chain
pipeline writes it, read card by card against ``chain.json`` and the bodies' ``.fem``
files, and run by MBDyn (``$MBDYN_BUILDS``, paths separated by ``os.pathsep``, else
``$MBDYN``, else ``mbdyn`` on PATH; those tests skip without one) on the EN 50318 line
(6 spans) as a chain of small bodies:

* MBDyn's eigenanalysis of the joined chain (LAPACK, every eigenvalue to 16 digits)
  against the chain joined here by interface compatibility (``solvers.chain``): every
  frequency below 10 Hz, in order. The two are the same linear system written two ways
  (shared coordinates here, interface nodes and Lagrange multipliers there), so they
  agree to the eigensolvers' round-off: measured 2e-8 on a chain of 3 bodies of ~200
  coordinates, both builds; held to 1e-6, as the single body's test holds them.
  MBDyn's constraints add eigenvalues at zero (measured below 1e-5 Hz; the chain's
  first is 0.8 Hz): those under 0.01 Hz are left out.
* a static vertical load at a contact-wire node inside a body and at the contact-wire
  cut node (ramped, every mode critically damped, the end state at rest): MBDyn's
  displacements against the joined chain's ``K^-1 f`` at those nodes, to 1e-6
  (Newton's tolerance 1e-6 on the residual; measured on the single body 1e-7).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from catenary_io.errors import InputError
from catenary_io.mbdyn import chain_cards, chain_main_input, read_mbdyn_fem

FMAX = 10.0
CAP = 160
LOAD = -1000.0  # [N] vertical


def _builds() -> list[str]:
    listed = os.environ.get("MBDYN_BUILDS")
    if listed:
        return [p for p in listed.split(os.pathsep) if p]
    one = os.environ.get("MBDYN") or shutil.which("mbdyn")
    return [one] if one else []


BUILDS = _builds()
needs_mbdyn = pytest.mark.skipif(
    not BUILDS, reason="no MBDyn: set $MBDYN_BUILDS or $MBDYN, or put mbdyn on PATH")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The 6-span EN 50318 line reduced to a chain by the pipeline, with every body's
    ``.fem``: ``(model, chain, folder, description)``."""
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import en50318
    from converters.chain import reduce_line_chain
    from solvers.formfinding import form_find

    ff = form_find(build_model(generate(en50318(6))))
    folder = tmp_path_factory.mktemp("chain")
    chain = reduce_line_chain(ff.model, folder, CAP, fmax=FMAX, static=ff.static,
                              check=False, mbdyn=True)
    assert 3 <= len(chain.bodies) <= 5
    return ff.model, chain, folder, json.loads((folder / "chain.json").read_text())


def statements(text: str) -> list[list[str]]:
    """MBDyn's input as statements (``;``-terminated, ``#`` comments dropped), each a
    list of its comma-separated fields, blanks trimmed."""
    text = re.sub(r"#[^\n]*", "", text)
    return [[f.strip() for f in s.replace(":", ",", 1).split(",")]
            for s in text.split(";") if s.strip()]


def test_chain_input_cards_are_what_mbdyn_reads(written):
    _, chain, folder, description = written
    assert description["files"] == {"mbdyn": "chain.mbd"}
    cards = statements((folder / "chain.mbd").read_text())
    control = {s[0]: s[1] for s in cards if s[0] in ("structural nodes", "joints")}
    nodes = {int(s[1]): np.array(s[3:6], float) for s in cards if s[0] == "structural"}
    assert all(s[2] == "static" for s in cards if s[0] == "structural")
    assert len(nodes) == int(control["structural nodes"]) == sum(
        s[0] == "structural" for s in cards)  # every label once
    joints = [s for s in cards if s[0] == "joint"]
    assert len(joints) == int(control["joints"])
    modal = [s for s in joints if s[2] == "modal"]
    assert len(modal) == len(chain.bodies)
    listed = {}  # structural node label -> the bodies listing it
    for k, (card, entry) in enumerate(zip(modal, description["bodies"], strict=True)):
        assert card[3] == "clamped"  # the bodies' supports: zero rows of their modes
        fem = read_mbdyn_fem(folder / card[13].strip('"'))
        assert card[13] == f'"{entry["files"]["mbdyn"]}"'
        assert int(card[10]) == fem["M"].shape[0] == chain.bodies[k].size
        n = int(card[14])
        pairs = card[15:]
        assert len(pairs) == 3 * n and all(v == "null" for v in pairs[2::3])
        fem_nodes = [str(v) for v in fem["nodes"]]
        for label_fem, label in zip(pairs[0::3], pairs[1::3], strict=True):
            i = fem_nodes.index(label_fem.strip('"'))
            np.testing.assert_array_equal(nodes[int(label)], fem["xyz"][i])  # at the node
            listed.setdefault(int(label), []).append((k, int(label_fem.strip('"'))))
    # a planar line: each node is one body's interface node (a node two bodies listed
    # would have its out-of-plane components held twice)
    assert sorted(listed) == sorted(nodes) and all(len(v) == 1 for v in listed.values())
    where = {body_node: label for label, v in listed.items() for body_node in v}
    ties = {(int(s[3]), int(s[8])): (s[14:17], s[19:22]) for s in joints
            if s[2] == "total joint"}
    assert len(ties) == len(joints) - len(modal)
    n_cut = 0
    for j in description["joints"]:
        a, b = j["bodies"]
        for entry in j["nodes"]:
            node, comps = entry["node"], entry["components"]
            assert comps == ["ux", "uz", "ry"]
            active = ties.pop((where[(a, node)], where[(b, node)]))
            assert [c for c, s in zip(("ux", "uy", "uz", "rx", "ry", "rz"),
                                      active[0] + active[1], strict=True)
                    if s == "active"] == comps
            n_cut += 1
    assert not ties and n_cut == chain.checks["cut_nodes"]


def test_chain_input_refuses_a_body_without_its_fem(written, tmp_path):
    _, _, folder, description = written
    broken = json.loads(json.dumps(description))
    del broken["bodies"][1]["files"]["mbdyn"]
    with pytest.raises(InputError, match=r"field 'bodies'.*body 1|body 1.*files.mbdyn"):
        chain_cards(broken, folder)
    with pytest.raises(InputError, match="is in no body's .fem node list"):
        chain_cards(description, folder, nodes=[10 ** 9])
    with pytest.raises(InputError, match="load at node"):
        chain_main_input(description, folder, loads={434: (0.0, 0.0, np.nan)})


def run(exe: str, folder: Path, name: str, text: str) -> tuple[str, list[str]]:
    """MBDyn ``exe`` on ``text`` as ``folder/name.mbd``: (the ``.out`` file, what it said)."""
    (folder / f"{name}.mbd").write_text(text)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MBDYN")}
    done = subprocess.run([exe, "-f", f"{name}.mbd", "-o", name], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=600)
    if "needs to configure --with-lapack" in done.stderr:
        pytest.skip(f"{exe} has no eigenanalysis (built without LAPACK)")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    said = [s for s in done.stderr.splitlines() if s.strip()]
    said += [s for s in done.stdout.splitlines() if re.search(r"warn|modal\(", s, re.I)]
    out = folder / f"{name}.out"
    return (out.read_text() if out.exists() else ""), said


@needs_mbdyn
@pytest.mark.parametrize("exe", BUILDS)
def test_mbdyn_eigenanalysis_of_the_joined_chain(written, exe):
    from solvers.chain import chain_modes

    _, chain, folder, description = written
    text = chain_main_input(description, folder, eigenanalysis=True, damping=None)
    out, said = run(exe, folder, "eigen", text)
    assert said == []
    rows = re.findall(r"^\s*\d+:\s+(\S+)\s+\+\s+(\S+)\s+j", out, re.M)
    lam = np.array([complex(float(a), float(b)) for a, b in rows])
    lam = lam[lam.imag > 2 * np.pi * 0.01]
    lam = lam[np.argsort(lam.imag)]
    ours, _ = chain_modes(chain, FMAX)
    assert len(ours) > 20 and ours[0] > 0.5
    np.testing.assert_allclose(lam.imag[:len(ours)] / (2 * np.pi), ours, rtol=1e-6)
    # undamped: real parts are the unsymmetric eigensolver's round-off (measured a few
    # 1e-7 of the frequency; the pencil's constraint eigenvalues reach 1e12)
    assert np.all(np.abs(lam.real[:len(ours)]) < 1e-5 * lam.imag[:len(ours)])


@needs_mbdyn
@pytest.mark.parametrize("exe", BUILDS)
def test_mbdyn_static_load_on_the_joined_chain(written, exe):
    from solvers.chain import expand_rows

    model, chain, folder, description = written
    cw = model.wire_nodes(model.wire_index("S1.CW"))
    cut = [int(n["node"]) for j in description["joints"] for n in j["nodes"]
           if int(n["node"]) in set(cw.tolist())]
    middle = chain.bodies[len(chain.bodies) // 2]
    pts = model.points
    inside = np.setdiff1d(np.intersect1d(pts.node[pts.role == "dropper"], cw),
                          [n for j in chain.joints() for n in j["nodes"]])
    inside = inside[np.isin(inside, middle.node_ids)]
    loaded = [int(inside[len(inside) // 2]), cut[0]]
    text = chain_main_input(description, folder, loads={n: (0, 0, LOAD) for n in loaded},
                            damping=1.0, final_time=6.0, time_step=0.2)
    _, said = run(exe, folder, "static", text)
    assert said == []
    labels = chain_cards(description, folder, nodes=loaded).labels
    mov = np.loadtxt(folder / "static.mov")
    track = [mov[mov[:, 0] == labels[n], 1:4] for n in loaded]
    got = np.array([p[-1] - p[0] for p in track])  # (2, 3) [m]
    before = np.array([p[-2] - p[0] for p in track])
    np.testing.assert_allclose(before, got, rtol=0, atol=1e-8 * np.abs(got).max())  # at rest
    pos = model.nodes.index(np.array(loaded))
    rows_z = expand_rows(chain, model, 6 * pos + 2)
    rows_x = expand_rows(chain, model, 6 * pos)
    K, _ = chain.assemble()
    q = sla.spsolve(K.tocsc(), rows_z.T @ np.full(2, LOAD))
    np.testing.assert_allclose(got[:, 2], rows_z @ q, rtol=1e-6)
    np.testing.assert_allclose(got[:, 0], rows_x @ q, rtol=0,
                               atol=1e-6 * np.abs(rows_z @ q).max())
    assert not got[:, 1].any()  # a planar line
