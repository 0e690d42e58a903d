"""Flexible-body exports: MBDyn .fem against the record-group format and read back, and
the body loaded in Exudyn against the full model."""

import numpy as np
import pytest
import scipy.sparse.linalg as sla

from catenary_io.mbdyn import read_mbdyn_fem, write_mbdyn_fem
from solvers.assembly import prepare
from solvers.modes import EigenRequest, solve_modes, tangent_system
from tests.lines import en50318_body

FMAX = 20.0


def full_deflection(model, static, node: int, F: float) -> float:
    """Vertical deflection [m] of the full prestressed line under a vertical force F [N]
    at ``node`` (its tangent stiffness at the equilibrium)."""
    asm = prepare(model)
    K, _ = tangent_system(asm, static)
    f = np.zeros(asm.n)
    dof = 6 * int(model.nodes.index([node])[0]) + 2
    f[dof] = F
    u = sla.spsolve(K.tocsc(), f[asm.dof.free])
    return float(u[np.searchsorted(asm.dof.free, dof)])


@pytest.fixture(scope="module")
def reduced():
    return en50318_body(FMAX)


def test_mbdyn_fem_follows_the_record_groups_and_reads_back(reduced, tmp_path):
    model, _, body, _ = reduced
    pos = np.union1d(np.arange(0, len(model.nodes), 7), body.interface_dofs // 6)
    nodes, xyz = model.nodes.ids[pos], body.xyz[pos]
    D = body.rayleigh_damping(0.02)
    path = write_mbdyn_fem(tmp_path / "line.fem", body, nodes, xyz, damping=D, title="test")
    text = path.read_text()
    order = [int(line.split("RECORD GROUP")[1].split(",")[0]) for line in text.splitlines()
             if line.startswith("** RECORD GROUP")]
    assert order == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]
    assert text.count("NORMAL MODE SHAPE #") == body.size
    back = read_mbdyn_fem(path)
    assert back["header"] == {"revision": "REV0", "nodes": len(model.nodes),
                              "normal": body.size, "attachment": 0, "constraint": 0,
                              "rejected": 0}  # every node carries mass: all listed
    assert np.array_equal(back["nodes"][: len(nodes)], nodes)  # the asked-for ones first
    assert np.array_equal(back["xyz"][: len(nodes)], xyz)  # %.16e round-trips exactly
    assert np.array_equal(back["M"], (body.M + body.M.T) / 2)  # symmetric parts
    assert np.array_equal(back["K"], (body.K + body.K.T) / 2)
    assert np.array_equal(back["D"], (D + D.T) / 2)
    assert back["inertia"]["mass"] == pytest.approx(body.node_mass.sum(), rel=1e-12)
    # the shapes are the basis at those nodes: uz of a node that is an interface DOF is 1
    # in its own constraint mode and 0 in the others
    k = int(np.where(np.isin(body.interface_dofs // 6, model.nodes.index(nodes)))[0][0])
    node_pos = body.interface_dofs[k] // 6
    col = back["shapes"][:, list(model.nodes.index(nodes)).index(node_pos), 2]
    assert col[k] == 1.0 and np.count_nonzero(col[: len(body.interface_dofs)]) == 1


def test_exudyn_body_matches_the_full_model(reduced):
    exu = pytest.importorskip("exudyn", reason="Exudyn is not installed (pip install exudyn)")
    from exudyn.itemInterface import (
        LoadForceVector,
        MarkerBodyRigid,
        MarkerNodeRigid,
        MarkerSuperElementPosition,
        ObjectGround,
        ObjectJointGeneric,
    )

    from converters.exudyn_body import exudyn_interface, node_index

    model, static, body, load_node = reduced
    full = solve_modes(model, static, EigenRequest(0.0, FMAX)).frequencies[:20]

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    cms = exudyn_interface(body)
    obj = cms.AddObjectFFRFreducedOrder(mbs, positionRef=[0, 0, 0])
    mbs.Assemble()
    n_rigid = cms.nODE2rigid
    lam, _ = mbs.ComputeODE2Eigenvalues(constrainedCoordinates=list(range(n_rigid)),
                                        ignoreAlgebraicEquations=True,
                                        convert2Frequencies=False)
    f_exu = np.sqrt(np.sort(np.abs(lam))) / (2 * np.pi)
    err = np.max(np.abs(f_exu[:20] / full - 1))
    print(f"Exudyn first 20 frequencies: max relative error {err:.2e}")
    assert err < 0.01

    # static deflection under a point load on the contact wire
    F = -500.0
    ground = mbs.AddObject(ObjectGround())
    m_ground = mbs.AddMarker(MarkerBodyRigid(bodyNumber=ground))
    m_rigid = mbs.AddMarker(MarkerNodeRigid(nodeNumber=obj["nRigidBody"]))
    mbs.AddObject(ObjectJointGeneric(markerNumbers=[m_ground, m_rigid],
                                     constrainedAxes=[1] * 6))
    i = node_index(body, load_node)
    m_load = mbs.AddMarker(MarkerSuperElementPosition(bodyNumber=obj["oFFRFreducedOrder"],
                                                      meshNodeNumbers=[i],
                                                      weightingFactors=[1.0]))
    mbs.AddLoad(LoadForceVector(markerNumber=m_load, loadVector=[0, 0, F]))
    mbs.Assemble()
    settings = exu.SimulationSettings()
    settings.solutionSettings.writeSolutionToFile = False  # no solution/ folder in the cwd
    settings.solution.file.write = False  # no solution/ folder in the working directory
    mbs.SolveStatic(settings)
    w_exu = mbs.GetObjectOutputSuperElement(obj["oFFRFreducedOrder"],
                                            exu.OutputVariableType.Displacement, i)[2]
    w_full = full_deflection(model, static, load_node, F)
    print(f"Exudyn static deflection {w_exu:.6e} m, full model {w_full:.6e} m")
    assert w_exu == pytest.approx(w_full, rel=0.01)


def test_sid_fem_structure_invariants_and_read_back(reduced, tmp_path):
    from catenary_io.sid import BODY_BLOCKS, inertia_tensor, read_sid, write_sid
    from converters.consumers import export_nodes, tension_anchors

    model, _, body, _ = reduced
    pos = export_nodes(model, body, "interface")
    anchors = tension_anchors(model, body)
    pos = np.union1d(pos, [p for items in anchors.values() for p, _ in items])
    D = body.rayleigh_damping(0.02)
    path = write_sid(tmp_path / "line.SID_FEM", body, pos, anchors, D, title="test")
    sid = read_sid(path)
    nq = body.size
    assert sid["refmod"]["nelastq"] == nq and len(sid["refmod"]["names"]) == nq
    assert len(sid["nodes"]) == len(pos)
    for block in BODY_BLOCKS:
        assert sid[block]["nq"] in (0, nq)
    def sym(A):
        return 0.5 * (A + A.T)

    assert np.array_equal(sid["Me"]["m0"], sym(body.M))
    assert np.array_equal(sid["Ke"]["m0"], sym(body.K))
    assert np.array_equal(sid["De"]["m0"], sym(D))
    # invariants: the model's mass, centre of mass and inertia (lumped translational mass)
    m = model.total_mass()
    assert sid["refmod"]["mass"] == pytest.approx(m, rel=1e-9)
    x = body.xyz
    mn = body.node_mass
    assert sid["mdCM"]["m0"][:, 0] == pytest.approx((mn[:, None] * x).sum(axis=0), rel=1e-9)
    r = x - 0.0
    J = (mn * (r**2).sum(axis=1)).sum() * np.eye(3) - np.einsum("n,ni,nj->ij", mn, r, r)
    assert np.allclose(inertia_tensor(sid["J"]["m0"][:, 0]), J, rtol=1e-9)
    # the first-order J term is the derivative of J(q): check one coordinate by differences
    k, h = 3, 1e-6
    from catenary_io.mbdyn import nodal_shapes

    shift = nodal_shapes(body, body.node_ids)[k, :, :3]
    rp, rm = x + h * shift, x - h * shift
    Jp = (mn * (rp**2).sum(1)).sum() * np.eye(3) - np.einsum("n,ni,nj->ij", mn, rp, rp)
    Jm = (mn * (rm**2).sum(1)).sum() * np.eye(3) - np.einsum("n,ni,nj->ij", mn, rm, rm)
    assert np.allclose(inertia_tensor(sid["J"]["m1"][:, k, 0]), (Jp - Jm) / (2 * h),
                       rtol=1e-5, atol=1e-6)
    # unit-load geometric stiffening: forces T_g along each anchor's pull give T_g K_G,g
    total = np.zeros((nq, nq))
    for g, items in anchors.items():
        for p, direction in items:
            node = sid["nodes"][list(pos).index(p)]
            total += body.tensions[g] * np.einsum("i,ijk->kj", direction, node["phi"]["m1"])
    assert np.allclose(total, np.tensordot(body.tensions, body.K_G, axes=1), rtol=1e-12,
                       atol=1e-9 * np.abs(body.K).max())


def test_exudyn_body_carries_damping_tensions_and_draws_its_nodes(reduced):
    """add_body passes the body's Rayleigh damping on (what Exudyn holds, read back from
    its object: the stated ratio at the band's ends), takes the tensions a user asks for
    (Exudyn's eigenfrequencies equal the body's at those tensions) and shows the nodes."""
    exu = pytest.importorskip("exudyn", reason="Exudyn is not installed (pip install exudyn)")
    import scipy.linalg as la

    from converters.exudyn_body import add_body

    _, _, body, _ = reduced
    band = (1.0, FMAX)
    tensions = 1.3 * np.asarray(body.tensions)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    cms, obj = add_body(mbs, body, tensions=tensions, damping=0.02, damping_band=band)
    o = obj["oFFRFreducedOrder"]
    assert mbs.GetObjectParameter(o, "VshowNodes")
    D = mbs.GetObjectParameter(o, "dampingMatrixReduced").Convert2DenseMatrix()
    K, M = body.stiffness(tensions), body.mass(tensions)
    lam, phi = la.eigh(K, M)
    w = np.sqrt(lam[lam > 0])
    zeta = np.einsum("ik,ij,jk->k", phi[:, lam > 0], D, phi[:, lam > 0]) / (2 * w)
    for f in band:  # Rayleigh: the stated ratio at the band's two frequencies
        k = np.argmin(np.abs(w / (2 * np.pi) - f))
        wf = 2 * np.pi * f
        a, b = 2 * 0.02 * 2 * np.pi * band[0] * 2 * np.pi * band[1], 2 * 0.02
        a, b = a / (2 * np.pi * (band[0] + band[1])), b / (2 * np.pi * (band[0] + band[1]))
        assert a / (2 * wf) + b * wf / 2 == pytest.approx(0.02, rel=1e-12)
        assert zeta[k] == pytest.approx(a / (2 * w[k]) + b * w[k] / 2, rel=1e-9)
    mbs.Assemble()
    ev, _ = mbs.ComputeODE2Eigenvalues(constrainedCoordinates=list(range(cms.nODE2rigid)),
                                       ignoreAlgebraicEquations=True, convert2Frequencies=False)
    f_exu = np.sqrt(np.sort(np.abs(ev))) / (2 * np.pi)
    f_body = body.frequencies(tensions)
    f_body = f_body[f_body > 0]
    np.testing.assert_allclose(f_exu[:20], f_body[:20], rtol=1e-6)


def test_exudyn_clamped_fast_path_matches_the_full_model(reduced):
    """The clamped line as Exudyn's ObjectGenericODE2 (no floating frame): Exudyn's own
    eigenvalues are the body's, and its static solution under a point load on the contact
    wire gives the full model's deflection."""
    exu = pytest.importorskip("exudyn", reason="Exudyn is not installed (pip install exudyn)")

    from converters.exudyn_body import add_clamped_body, generalized_force, node_displacement

    model, static, body, load_node = reduced
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    item = add_clamped_body(mbs, body)
    F = -500.0
    mbs.SetObjectParameter(item["object"], "forceVector",
                           list(generalized_force(body, load_node, [0.0, 0.0, F])))
    mbs.Assemble()
    lam, _ = mbs.ComputeODE2Eigenvalues(convert2Frequencies=False)
    f_exu = np.sqrt(np.sort(np.abs(lam))) / (2 * np.pi)
    np.testing.assert_allclose(f_exu[:30], body.frequencies()[:30], rtol=1e-8)
    settings = exu.SimulationSettings()
    settings.solutionSettings.writeSolutionToFile = False  # no solution/ folder in the cwd
    settings.solution.file.write = False
    mbs.SolveStatic(settings)
    q = mbs.GetNodeOutput(item["node"], exu.OutputVariableType.Coordinates)
    w_exu = node_displacement(body, q, load_node)[2]
    assert w_exu == pytest.approx(full_deflection(model, static, load_node, F), rel=0.01)
