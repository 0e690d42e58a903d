"""Our Craig-Bampton body as an Exudyn reduced-order flexible body (ObjectFFRFreducedOrder).

Exudyn's FFRF reduced-order object describes a body by nodal *translations* only (three
per node: its mode basis, reference positions and the inertia invariants are built on
them). Our bodies come from beam elements with rotations at the nodes. The choice made
here: the body keeps its own reduced coordinates, mass and stiffness (the Craig-Bampton
matrices, with the tensions' geometric stiffness), and Exudyn sees only the translational
rows of the basis at every node, so the rotations live inside the reduced coordinates
and are not exposed as nodal DOF. The rigid-body inertia invariants are computed from the
lumped translational mass of each node (the wires' rotary inertia is negligible). Loads
and markers therefore act on node translations, which is what a pantograph contact or a
support needs.

:func:`add_body` adds it with the damping the body was reduced with (Rayleigh, in its
band; Exudyn's own default is none) and the tensions a user asks for, its nodes drawn in
the renderer. Install Exudyn with ``pip install exudyn``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from catenary_io.errors import InputError
from catenary_io.mbdyn import nodal_shapes


class _BodyAsFEM:
    """The small part of Exudyn's FEMinterface that ObjectFFRFreducedOrderInterface reads."""

    def __init__(self, body):
        if body.xyz is None or body.node_mass is None:
            raise InputError("the body file has no node coordinates and masses (written by an "
                             "older version): reduce the line again")
        shapes = nodal_shapes(body, body.node_ids)[:, :, :3]  # (r, n, 3)
        self.modeBasis = {"matrix": shapes.reshape(body.size, -1).T.copy()}
        self.postProcessingModes = {}
        self._xyz = np.asarray(body.xyz, float)
        self._mass = sp.diags(np.repeat(np.asarray(body.node_mass, float), 3)).tocsr()

    def GetNodePositionsAsArray(self):  # noqa: N802 (Exudyn's interface)
        return self._xyz

    def GetSurfaceTriangles6(self):  # noqa: N802
        return []

    def GetSurfaceTriangles(self):  # noqa: N802
        return []

    def GetMassMatrix(self, sparse=True):  # noqa: N802
        return self._mass

    def GetStiffnessMatrix(self, sparse=True):  # noqa: N802
        return sp.csr_matrix(self._mass.shape)


def exudyn_interface(body, tensions=None):
    """An ``exudyn.FEM.ObjectFFRFreducedOrderInterface`` carrying the body's own reduced
    mass and stiffness (at ``tensions`` [N] per group, default the reduction's); add it
    with ``AddObjectFFRFreducedOrder(mbs, ...)`` or :func:`add_body`."""
    try:
        from exudyn.FEM import ObjectFFRFreducedOrderInterface
    except ImportError:
        raise InputError("Exudyn is not installed (pip install exudyn)") from None
    cms = ObjectFFRFreducedOrderInterface(_BodyAsFEM(body), roundMassMatrix=0,
                                          roundStiffnessMatrix=0)
    cms.massMatrixReduced = np.array(body.mass(tensions), float)
    cms.stiffnessMatrixReduced = np.array(body.stiffness(tensions), float)
    r = cms.nODE2rigid
    cms.massMatrixFFRFreduced[r:, r:] = cms.massMatrixReduced
    return cms


def add_body(mbs, body, *, tensions=None, damping: float | None = None,
             damping_band: tuple[float, float] | None = None, position=(0.0, 0.0, 0.0),
             show_nodes: bool = True):
    """Add the body to an Exudyn system ``mbs``: ``(interface, objects dict)``.

    ``tensions`` [N] per tension group (``body.groups``), default the reduction's;
    ``damping``: Rayleigh ratio, exact at the two frequencies of ``damping_band`` [Hz]
    (default: the ratio and band stored with the body by ``catenary reduce``, else 2 %
    at the body's first frequency and the highest it was checked to); Exudyn applies it
    on the modal coordinates. ``show_nodes``: draw the body's nodes in Exudyn's renderer
    (a line has no surface to draw)."""
    cms = exudyn_interface(body, tensions)
    a, b = _rayleigh(body, damping, damping_band)
    objects = cms.AddObjectFFRFreducedOrder(mbs, positionRef=list(position),
                                            massProportionalDamping=a,
                                            stiffnessProportionalDamping=b)
    if show_nodes:
        mbs.SetObjectParameter(objects["oFFRFreducedOrder"], "VshowNodes", True)
    return cms, objects


def node_index(body, node_id: int) -> int:
    """Exudyn's mesh-node number of one of our node ids."""
    where = np.where(body.node_ids == node_id)[0]
    if not len(where):
        raise InputError(f"node {node_id} is not in the body")
    return int(where[0])


def _rayleigh(body, damping, damping_band) -> tuple[float, float]:
    """Rayleigh coefficients ``(a, b)``: the given ratio and band, else the body's own
    (stored by ``catenary reduce``), else 2 % at its first frequency and its top one."""
    from solvers.body_checks import damping_checks

    checks = body.checks
    ratio = damping if damping is not None else float(checks.get("damping_ratio", 0.02))
    band = damping_band or tuple(checks.get("damping_band_hz", ())) or None
    if band is None:
        f = body.frequencies()
        f = f[f > 0]
        band = (float(f[0]), float(checks.get("fmax_hz", f[-1])))
    d = damping_checks(ratio, band)
    return d["damping_alpha"], d["damping_beta"]


def _generic_items():
    """Exudyn's generic ODE2 node and object, and a dense matrix container maker."""
    try:
        import exudyn as exu
        from exudyn.itemInterface import NodeGenericODE2, ObjectGenericODE2
    except ImportError:
        raise InputError("Exudyn is not installed (pip install exudyn)") from None

    def container(A):
        c = exu.MatrixContainer()
        c.SetWithDenseMatrix(np.asarray(A, float), useDenseMatrix=True)
        return c

    return NodeGenericODE2, ObjectGenericODE2, container


def add_clamped_body(mbs, body, *, tensions=None, damping: float | None = None,
                     damping_band: tuple[float, float] | None = None) -> dict:
    """The fast path for a line held by the ground (a catenary's anchors and supports):
    the body's reduced coordinates as one ``NodeGenericODE2`` of an ``ObjectGenericODE2``,
    ``M q'' + D q' + K q = f`` with the body's M, K (at ``tensions``) and Rayleigh D, no
    floating frame (whose terms a clamped line does not need: about 50x faster a step).
    Returns ``{'node', 'object', 'size'}``; loads go in through the object's
    ``forceVector`` (:func:`generalized_force`), displacements come out through
    :func:`node_displacement`."""
    NodeGenericODE2, ObjectGenericODE2, container = _generic_items()

    r = body.size
    a, b = _rayleigh(body, damping, damping_band)
    M, K = body.mass(tensions), body.stiffness(tensions)
    zero = [0.0] * r
    node = mbs.AddNode(NodeGenericODE2(referenceCoordinates=zero, initialCoordinates=zero,
                                       initialCoordinates_t=zero, numberOfODE2Coordinates=r))
    obj = mbs.AddObject(ObjectGenericODE2(nodeNumbers=[node], massMatrix=container(M),
                                          stiffnessMatrix=container(K),
                                          dampingMatrix=container(a * M + b * K),
                                          forceVector=zero))
    return {"node": node, "object": obj, "size": r}


def generalized_force(body, node_id: int, force) -> np.ndarray:
    """The reduced force ``(r,)`` of a force ``(3,)`` [N] on the translations of one of our
    nodes: the transposed nodal shapes times the force."""
    shapes = nodal_shapes(body, [node_id])[:, 0, :3]  # (r, 3)
    return shapes @ np.asarray(force, float)


def node_displacement(body, q, node_id: int) -> np.ndarray:
    """Translations ``(3,)`` [m] of one of our nodes for reduced coordinates ``q``."""
    return nodal_shapes(body, [node_id])[:, 0, :3].T @ np.asarray(q, float)


def add_chain(mbs, chain, *, scale: float | None = None, damping: float | None = None,
              damping_band: tuple[float, float] | None = None) -> dict:
    """A chain of clamped bodies (:mod:`solvers.chain`) joined in Exudyn: each body an
    ``ObjectGenericODE2`` as in :func:`add_clamped_body`, over its nodes: one
    ``NodeGenericODE2`` per joint, holding the DOF the joined bodies share (their cut
    nodes' coordinates), and one for the body's own coordinates. Exudyn assembles the
    joined bodies' matrices at the shared nodes, so the chain is joined by interface
    compatibility, no constraint equations. ``scale``: every tension scaled by it.
    Returns ``{'coordinates': each body's coordinates in Exudyn's ODE2 vector order of
    the chain's assembled vector, 'nodes', 'objects'}``."""
    NodeGenericODE2, ObjectGenericODE2, container = _generic_items()

    def node(n):
        zero = [0.0] * n
        return mbs.AddNode(NodeGenericODE2(referenceCoordinates=zero, initialCoordinates=zero,
                                           initialCoordinates_t=zero,
                                           numberOfODE2Coordinates=n))

    maps, _, _ = chain.coordinate_map()
    # assembled coordinates shared by two or more bodies, grouped by the pair of bodies
    owners: dict = {}
    for k, idx in enumerate(maps):
        for c in idx:
            owners.setdefault(int(c), []).append(k)
    shared: dict = {}
    for c, ks in owners.items():
        if len(ks) > 1:
            shared.setdefault(tuple(ks), []).append(c)
    joint_nodes = {ks: (node(len(cs)), cs) for ks, cs in sorted(shared.items())}
    objects, nodes, order, perms = [], [], [], []
    for k, (body, idx) in enumerate(zip(chain.bodies, maps, strict=True)):
        mine = [(n, cs) for ks, (n, cs) in joint_nodes.items() if k in ks]
        joint_cols = [c for _, cs in mine for c in cs]
        own = [c for c in idx if len(owners[int(c)]) == 1]
        local = node(len(own))
        where = {int(c): i for i, c in enumerate(idx)}
        perm = np.array([where[int(c)] for c in joint_cols + own])
        K = body.K if scale is None else body.stiffness(scale * body.tensions)
        K, M = K[np.ix_(perm, perm)], body.M[np.ix_(perm, perm)]
        a, b = _rayleigh(body, damping, damping_band)
        objects.append(mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=[n for n, _ in mine] + [local], massMatrix=container(M),
            stiffnessMatrix=container(K), dampingMatrix=container(a * M + b * K),
            forceVector=[0.0] * len(perm))))
        nodes.append(local)
        order.append(own)
        perms.append(perm)
    # Exudyn numbers ODE2 coordinates node by node in the order the nodes were added
    coordinates = [c for _, cs in joint_nodes.values() for c in cs] + [
        c for own in order for c in own]
    return {"coordinates": np.array(coordinates, int), "nodes": nodes, "objects": objects,
            "joint_nodes": [n for n, _ in joint_nodes.values()], "permutations": perms}


def chain_force(chain, model, item: dict, node_id: int, fz: float) -> tuple[int, np.ndarray]:
    """``(object, forceVector)``: a vertical force ``fz`` [N] at one of the line's nodes
    as the generalized force of the body that holds it (in that Exudyn object's
    coordinate order; set it with ``mbs.SetObjectParameter(object, 'forceVector', f)``)."""
    from solvers.chain import _owners

    maps, _, _ = chain.coordinate_map()
    row = np.array([6 * int(model.nodes.index([node_id])[0]) + 2])
    for k, (take, r, body, _) in enumerate(_owners(chain, model, row, maps)):
        if take[0]:
            return item["objects"][k], fz * body.basis[r[0]][item["permutations"][k]]
    raise InputError(f"node {node_id} is in none of the chain's bodies (or its vertical "
                     "DOF is fixed)")


def chain_coordinates(mbs, chain, item: dict) -> np.ndarray:
    """The assembled chain coordinates ``(n,)`` (:meth:`solvers.chain.Chain.assemble`'s
    order) of the Exudyn system built by :func:`add_chain`, from its nodes."""
    import exudyn as exu

    q = np.zeros(chain.size)
    q[item["coordinates"]] = np.concatenate([
        mbs.GetNodeOutput(n, exu.OutputVariableType.Coordinates)
        for n in item["joint_nodes"] + item["nodes"]])
    return q
