"""MBDyn itself reads and runs our modal-element bodies (``.fem``).

Runs the ``mbdyn`` executable (``$MBDYN``, else ``mbdyn`` on PATH; skipped without one)
on the EN 50318 line's Craig-Bampton body, with the main-input cards of
``catenary_io.mbdyn.main_input``, and holds MBDyn's numbers to ones computed here from
the body's own arrays with numpy/scipy and to the full model:

* (a) the clamped body under a vertical load at two exported contact-wire nodes (its
  static end state, every mode critically damped): MBDyn's displacements (``.mov``) are
  the body's ``K^-1 f``; at the interface node the full model's (Craig-Bampton is exact
  there), at the other within the reduction's static error;
* (b) the body on a free ``modal`` node with every nodal mass (record groups 11 and 12):
  MBDyn's rigid-body mass, centre of mass and inertia (``.log``) and its eigenanalysis
  (``.out``) against the floating body's mass matrix assembled here from the nodal
  masses, the basis and M: six rigid modes and the elastic frequencies, which the
  coupling moves (66.1 Hz clamped, 77.8 Hz floating);
* (c) MBDyn's eigenanalysis (LAPACK) of the clamped body with its damping from the
  file (record group 13): the body's frequencies and, mode by mode, the Rayleigh ratio
  the file's damping was made for, in the free-interface-mode coordinates and in the
  Craig-Bampton ones (the writer's default).

MBDyn must print nothing about the files; only the Craig-Bampton file draws its notes
that M, K and D are not diagonal. Checked with MBDyn 1.7.3 (github alex-marinov/mbdyn
1727489) and the development branch (github Shimul-Baidya/MBDyn 59e50fa, 2024-03-09),
both built from source (the README says how).
"""

import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from catenary_io.errors import CatenaryError
from catenary_io.mbdyn import input_file, main_input, read_mbdyn_fem, write_mbdyn_fem
from solvers.assembly import prepare
from solvers.modes import tangent_system
from tests.fuzz import CASES, FUZZ, text_mutation
from tests.lines import en50318_body
from tests.test_mbdyn import small_body_file

MBDYN = os.environ.get("MBDYN") or shutil.which("mbdyn")
pytestmark = pytest.mark.skipif(
    not MBDYN, reason="no MBDyn: set $MBDYN or put mbdyn on PATH (Debian has no package; "
    "build it from source as the README says)")

FMAX = 20.0
LOAD = -1000.0  # [N] vertical
NOT_DIAGONAL = re.compile(r"^Modal\(\d+\): (mass|stiffness|damping) matrix is not diagonal")
EIGEN_ROW = re.compile(r"^\s*\d+:\s+(\S+)\s+([+-])\s+(\S+)\s+j\s+(\S+)\s+(\S+)\s*$", re.M)


@dataclass
class Run:
    stdout: str
    stderr: str
    out: str  # the .out file (eigenvalues)
    log: str
    mov: np.ndarray | None  # rows: label, x, y, z, rotation vector, v, w

    def messages(self) -> list[str]:
        """What MBDyn said about the model: every stderr line and stdout's warnings."""
        said = self.stderr.splitlines()
        said += [s for s in self.stdout.splitlines() if re.search(r"warn|modal\(", s, re.I)]
        return [s for s in said if s.strip()]

    def node(self, label: int) -> np.ndarray:
        """``(steps, 3)`` positions [m] of structural node ``label``."""
        return self.mov[self.mov[:, 0] == label, 1:4]

    def eigenvalues(self) -> np.ndarray:
        """The eigenanalysis' eigenvalues [1/s] with a positive imaginary part, by it."""
        lam = np.array([complex(float(m[1]), float(m[3])) for m in EIGEN_ROW.finditer(self.out)
                        if m[2] == "+"])
        assert len(lam), "no eigenvalues in MBDyn's .out file"
        lam = lam[lam.imag > 0]
        return lam[np.argsort(lam.imag)]


def mbdyn(folder: Path, name: str) -> subprocess.CompletedProcess:
    """MBDyn on ``folder/name.mbd``, its output files ``folder/name.*``."""
    # MBDyn reads every MBDYN* variable of its environment as a symbol definition (and
    # warns about $MBDYN itself): none of them into these runs
    env = {k: v for k, v in os.environ.items() if not k.startswith("MBDYN")}
    return subprocess.run([MBDYN, "-f", f"{name}.mbd", "-o", name], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=300)


def run_mbdyn(folder: Path, name: str, cards, *, final_time: float, time_step: float,
              forces: str = "", eigen: bool = False) -> Run:
    """Write ``name.mbd`` around ``cards`` (a main_input result) and run MBDyn on it."""
    text = input_file(cards, final_time=final_time, time_step=time_step, forces=forces,
                      eigenanalysis=eigen)
    (folder / f"{name}.mbd").write_text(text)
    done = mbdyn(folder, name)
    if eigen and "needs to configure --with-lapack" in done.stderr:
        pytest.skip(f"this MBDyn ({MBDYN}) has no eigenanalysis (built without LAPACK)")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]

    def read(ext):
        p = folder / f"{name}.{ext}"
        return p.read_text() if p.exists() else ""

    mov = folder / f"{name}.mov"
    return Run(done.stdout, done.stderr, read("out"), read("log"),
               np.loadtxt(mov, ndmin=2) if mov.stat().st_size else None)


@pytest.fixture(scope="module")
def line():
    return en50318_body(FMAX)


@pytest.fixture(scope="module")
def nodes(line):
    """The exported nodes: the interface ones, the load node and a contact-wire node
    between droppers (not an interface node) 5 m before it."""
    model, _, body, load_node = line
    cw = model.wire_nodes(model.wire_index("S1.CW"))
    x = model.nodes.xyz[model.nodes.index(cw), 0]
    x_load = x[list(cw).index(load_node)]
    other = int(cw[np.argmin(np.abs(x - (x_load - 5.0)))])
    assert 6 * int(model.nodes.index([other])[0]) + 2 not in body.interface_dofs
    interface = body.node_ids[body.interface_dofs // 6]
    return np.unique(np.concatenate([interface, [load_node, other]])), load_node, other


@pytest.fixture(scope="module")
def folder(line, nodes, tmp_path_factory):
    """The bodies' files: clamped (exported nodes, rigid-body inertia) in both
    coordinate choices, and free (every nodal mass) in the body's modes."""
    _, _, body, _ = line
    ids = nodes[0]
    xyz = body.xyz[np.searchsorted(body.node_ids, ids)]
    D = body.rayleigh_damping(0.02)
    path = tmp_path_factory.mktemp("mbdyn_run")
    write_mbdyn_fem(path / "clamped.fem", body, ids, xyz, damping=D, all_masses=False,
                    coordinates="normal")
    write_mbdyn_fem(path / "clamped_cb.fem", body, ids, xyz, damping=D, all_masses=False)
    write_mbdyn_fem(path / "free.fem", body, ids, xyz, all_masses=True, coordinates="normal")
    return path


def basis_rows(body, node_ids, component: int) -> np.ndarray:
    """``(k, r)``: the rows of the body's basis for ``component`` of ``node_ids``."""
    pos = np.searchsorted(body.node_ids, node_ids)
    return body.basis[np.searchsorted(body.free_dofs, 6 * pos + component)]


def full_static(model, static, node_ids, F) -> np.ndarray:
    """Vertical displacements [m] at ``node_ids`` of the full prestressed line (its
    tangent stiffness at the equilibrium) under vertical forces ``F`` [N] there."""
    asm = prepare(model)
    K, _ = tangent_system(asm, static)
    dofs = 6 * model.nodes.index(node_ids) + 2
    f = np.zeros(asm.n)
    f[dofs] = F
    u = sla.spsolve(K.tocsc(), f[asm.dof.free])
    return u[np.searchsorted(asm.dof.free, dofs)]


def test_static_load_on_the_clamped_body(line, nodes, folder):
    model, static, body, _ = line
    _, load_node, other = nodes
    loaded = [load_node, other]
    cards = main_input(folder / "clamped.fem", interface=loaded, damping=1.0,
                       file_name="clamped.fem")  # every mode critically damped
    forces = "".join(f"force: {k + 1}, absolute, {cards.interface[n]}, position, null, "
                     f"0., 0., 1., ramp, {LOAD}, 0., 1., 0.;\n" for k, n in enumerate(loaded))
    run = run_mbdyn(folder, "static", cards, final_time=6.0, time_step=0.2, forces=forces)
    assert run.messages() == []
    track = [run.node(cards.interface[n]) for n in loaded]
    got = np.array([p[-1] - p[0] for p in track])  # (2, 3) end displacements [m]
    before = np.array([p[-2] - p[0] for p in track])
    np.testing.assert_allclose(before, got, rtol=0, atol=1e-8 * np.abs(got).max())  # at rest
    # the body's own static solution, from its matrices
    Tz = basis_rows(body, loaded, 2)
    Tx = basis_rows(body, loaded, 0)
    q = la.solve(body.K, Tz.T @ np.full(2, LOAD), assume_a="sym")
    np.testing.assert_allclose(got[:, 2], Tz @ q, rtol=1e-7)
    np.testing.assert_allclose(got[:, 0], Tx @ q, rtol=0, atol=1e-7 * np.abs(Tz @ q).max())
    assert not got[:, 1].any()  # a planar line
    # the full model: exact at the interface node, the reduction's error elsewhere
    full = full_static(model, static, loaded, np.full(2, LOAD))
    body_error = abs((Tz @ q)[1] / full[1] - 1)
    assert got[0, 2] == pytest.approx(full[0], rel=1e-7)
    assert abs(got[1, 2] / full[1] - 1) == pytest.approx(body_error, abs=1e-7)
    assert body_error < 0.02


def test_eigenanalysis_of_the_clamped_body(line, nodes, folder):
    _, _, body, _ = line
    f = body.frequencies()
    w, w1, w2 = 2 * np.pi * f, 2 * np.pi * f[0], 2 * np.pi * f[-1]
    a, b = 0.04 * w1 * w2 / (w1 + w2), 0.04 / (w1 + w2)  # 2 % at the first and last mode
    for fem, said in (("clamped.fem", []),
                      ("clamped_cb.fem", ["mass", "stiffness", "damping"])):
        cards = main_input(folder / fem, interface=[nodes[1]], file_name=fem)
        run = run_mbdyn(folder, fem[:-4], cards, final_time=1e-3, time_step=1e-3,
                        eigen=True)
        # the Craig-Bampton coordinates draw MBDyn's notes on non-diagonal M, K and D
        assert [NOT_DIAGONAL.match(s)[1] for s in run.messages()
                if NOT_DIAGONAL.match(s)] == said
        assert [s for s in run.messages() if not NOT_DIAGONAL.match(s)] == []
        lam = run.eigenvalues()
        assert len(lam) == body.size
        np.testing.assert_allclose(np.abs(lam), w, rtol=1e-6)  # undamped frequencies
        # record group 13, the body's Rayleigh damping: a / 2w + b w / 2 on each mode
        np.testing.assert_allclose(-lam.real / np.abs(lam), a / (2 * w) + b * w / 2,
                                   rtol=1e-6)


def floating_mass(body) -> np.ndarray:
    """``(6 + r, 6 + r)``: the mass matrix of the body on a free frame at the FEM origin
    (frame translation, rotation, then the body's coordinates), linearised at rest: each
    nodal mass moves by ``x0 + theta x u + T q``; the coordinates' own block is M."""
    node, comp = np.divmod(body.free_dofs, 6)
    t = comp < 3
    n, r = len(body.node_ids), body.size
    B = np.zeros((n, 3, 6 + r))
    B[:, :, :3] = np.eye(3)
    u = body.xyz
    skew = np.zeros((n, 3, 3))
    skew[:, [2, 0, 1], [1, 2, 0]] = u
    skew[:, [1, 2, 0], [2, 0, 1]] = -u  # skew @ a = u x a
    B[:, :, 3:6] = -skew
    B[node[t], comp[t], 6:] = body.basis[t]
    Mf = np.einsum("n,nai,naj->ij", body.node_mass, B, B)
    Mf[6:, 6:] = body.M
    return 0.5 * (Mf + Mf.T)


def test_free_body_on_a_modal_node(line, folder):
    _, _, body, _ = line
    cards = main_input(folder / "free.fem", modal_node=100, damping=None,
                       file_name="free.fem")
    run = run_mbdyn(folder, "free", cards, final_time=1e-3, time_step=1e-3, eigen=True)
    assert run.messages() == []
    # MBDyn's rigid-body inertia (log: mass, centre of mass, inertia about the origin;
    # printed to 6 digits) is the nodal masses'
    m, x = body.node_mass, body.xyz
    mass, center = m.sum(), m @ x / m.sum()
    J = np.einsum("n,nk,nk->", m, x, x) * np.eye(3) - (m[:, None] * x).T @ x
    log = re.search(r"^modal: 1 100 (.*)$", run.log, re.M)[1].split()
    assert float(log[0]) == pytest.approx(mass, rel=1e-5)
    np.testing.assert_allclose(np.array(log[1:4], float), center, rtol=0,
                               atol=1e-5 * np.abs(center).max())
    np.testing.assert_allclose(np.array(log[4:13], float).reshape(3, 3), J, rtol=0,
                               atol=1e-5 * np.abs(J).max())
    # the floating body's frequencies: rigid modes at zero, the elastic ones moved
    Mf = floating_mass(body)
    Kf = np.zeros_like(Mf)
    Kf[6:, 6:] = body.K
    lam = la.eigh(Kf, Mf, eigvals_only=True)
    assert np.all(np.abs(lam[:6]) < 1e-6 * lam[-1]) and lam[6] > 1.0
    want = np.sqrt(lam[6:]) / (2 * np.pi)
    got = run.eigenvalues()
    assert len(got) == body.size
    assert np.all(np.abs(got.real) < 1e-6 * np.abs(got))  # undamped: round-off only
    np.testing.assert_allclose(got.imag / (2 * np.pi), want, rtol=1e-6)
    assert want[-1] > 1.1 * body.frequencies()[-1]  # the coupling matters


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = small_body_file(tmp_path_factory.mktemp("echo") / "small.fem")
    return path.read_text()


@settings(FUZZ, max_examples=min(CASES, 200))  # each case runs MBDyn
@given(data=st.data())
def test_mbdyn_reads_what_we_read_alike(small, tmp_path, data):
    """Damaged files: whatever read_mbdyn_fem takes, MBDyn takes too and reads the same
    numbers (its own echo of what it read, to 18 digits, against ours). Where ours
    refuses, MBDyn often reads on in silence: a value a line too many or too few shifts
    a group, 'nan' or a word stops its stream and leaves zeros (1000 cases, MBDyn 1.7.3
    and develop alike: 274 read alike, 229 refused only by us, each of these kinds, 497
    by both, none taken by us and refused or warned about by MBDyn)."""
    path = tmp_path / "damaged.fem"
    path.write_text(data.draw(text_mutation(small)), encoding="utf-8")
    try:
        ours = read_mbdyn_fem(path)
    except CatenaryError:
        return
    (tmp_path / "echo.fem").unlink(missing_ok=True)
    (tmp_path / "echo.mbd").write_text(f"""begin: data; problem: initial value; end: data;
begin: initial value;
    initial time: 0.; final time: 1.e-3; time step: 1.e-3; abort after: input;
end: initial value;
begin: control data; joints: 1; end: control data;
begin: elements;
joint: 1, modal, clamped, {ours["M"].shape[0]}, from file, damping from file,
    "damaged.fem", echo, "echo.fem", precision, 17, 0;
end: elements;
""")
    done = mbdyn(tmp_path, "echo")
    assert done.returncode == 0, done.stderr[-2000:]
    said = {s for s in done.stderr.splitlines() + [s for s in done.stdout.splitlines()
                                                    if re.search("warn", s, re.I)]
            if s.strip() and not NOT_DIAGONAL.match(s)}
    assert said <= {"warning, no nodes are defined"}  # of this model, not of the file
    echo = read_mbdyn_fem(tmp_path / "echo.fem")
    assert [str(v) for v in echo["nodes"]] == [str(v) for v in ours["nodes"]]
    for key in ("xyz", "shapes", "M", "K", "D", "q0", "qdot0", "lumped_mass"):
        assert np.array_equal(echo[key], ours[key]), key
    assert (echo["inertia"] is None) == (ours["inertia"] is None)
    for key in ("mass", "center", "J") if ours["inertia"] else ():
        assert np.array_equal(echo["inertia"][key], ours["inertia"][key]), key
