"""A long line as a chain of Craig-Bampton bodies, each within a coordinate cap.

A multibody code takes reduced bodies up to a size (SIMPACK's FEMBS: 2 000 coordinates);
a long line to 30 Hz needs thousands. The line is cut into substructures, each reduced on
its own with the DOF at its cuts as interface, and the bodies are joined again by
interface compatibility: a cut node's DOF are one coordinate shared by the two bodies.

Where the cuts go. Tension sections that share no node are apart already (each its own
chain of bodies). Inside a section the line is cut at mid-span, at the middle of the span
between two supports: there only the contact wire and the messenger cross, so a cut costs
the free DOF of two nodes (6 on a planar line, 12 in 3D). A cut at a support crosses the
stitch wire as well (on the La-Ka line three wires, 9 DOF planar) and puts the steady arm,
the registration and the support's point masses on a shared node; a cut inside an overlap
crosses two sections. Mid-span cuts with the fewest wires crossing are the candidates.

How big each body is. Every candidate cut held fixed splits a section into one-span
segments; Sylvester's law of inertia counts each segment's fixed-interface modes below the
cut-off exactly (one LDL^T factorisation each). Releasing a cut of r DOF adds at most r
modes below any frequency (Cauchy interlacing), so the modes of a piece of several segments
are bounded by the segments' counts plus the DOF of the cuts released inside it; with the
piece's own cut DOF, its local interface DOF and attachment vectors that bounds its size.
Segments are packed left to right into pieces within the cap, and the cuts between pieces
are kept (the pieces of a section are then balanced: the same number of pieces, split
where their bounds are most even).

A cut is a static condensation: the constraint modes of its DOF are the interior's static
response to their motion. Alone that costs accuracy near the band's top when pieces are
short (EN 50318, 5 bodies of one or two spans: 2.1 % at 5 Hz with modes to 12.5 Hz), so
each cut DOF also gets a residual vector, the interior's static response to the inertia
of its constraint mode, ``K_ii^-1 (M_ii Psi + M_ib)`` less what the kept modes carry: the
first term of the constraint mode's change with frequency (the same 5 bodies: see
tests/test_chain.py). A cut DOF thus costs two coordinates in each body it bounds.

Each piece is its own model (its elements, its nodes; the point masses, springs and
constraints of a cut node belong to the piece on its left), tangent at the whole line's
equilibrium, so the pieces' matrices add up to the line's exactly and the chain's mass is
the line's. Each is reduced by :func:`solvers.reduction.reduce_matrices` with the geometric
stiffness per unit tension of each tension group, as a single body is.
"""

from __future__ import annotations

import dataclasses
import logging
import time

import numpy as np
import scipy.sparse as sp

# the chain's data types live with the other bodies; imported here as well, their old home
from catenary_io.body import Chain, Piece  # noqa: F401
from catenary_io.errors import InputError
from catenary_io.model import Constraints, Model, PointMasses, Springs
from catenary_io.results import StaticResult
from solvers.assembly import Assembly, internal_force, prepare
from solvers.modes import Shifts
from solvers.reduction import reduce_matrices, tension_groups

log = logging.getLogger(__name__)


def _element_graph_parts(model: Model, elements: np.ndarray) -> np.ndarray:
    """Connected-part label of each element (parts share no node)."""
    from scipy.sparse.csgraph import connected_components

    ends = model.nodes.index(model.elements.nodes[elements])
    n = len(model.nodes)
    g = sp.coo_matrix((np.ones(len(ends)), (ends[:, 0], ends[:, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    return label[ends[:, 0]]


CUTS = ("mid-span", "support")


def _candidate_cuts(model: Model, elements: np.ndarray, where: str = "mid-span") -> np.ndarray:
    """Candidate cut x positions of one part, at mid-span (or at the supports), where the
    fewest wire elements cross."""
    xyz = model.element_xyz()[elements]
    x0, x1 = np.minimum(xyz[:, 0, 0], xyz[:, 1, 0]), np.maximum(xyz[:, 0, 0], xyz[:, 1, 0])
    roles = model.element_roles[elements]
    wire = roles != "dropper"
    nodes = np.unique(model.elements.nodes[elements])
    pts = model.points
    sup = np.isin(pts.node, nodes) & np.isin(pts.role, ["support"])
    xs = np.unique(np.round(pts.xyz[sup, 0], 6))
    if len(xs) < 2:
        return np.zeros(0)
    mids = 0.5 * (xs[1:] + xs[:-1]) if where == "mid-span" else xs[1:-1]
    # half-open, so a wire with a node right at x counts once
    cross = np.array([np.sum(wire & (x0 <= x) & (x < x1)) for x in mids])
    lo = cross[cross > 0].min() if np.any(cross > 0) else 0
    return mids[cross == lo]


def _segments(model: Model, elements: np.ndarray, cuts: np.ndarray) -> list[np.ndarray]:
    """The part's elements between consecutive cuts, by element mid-point x."""
    mid = model.element_xyz()[elements].mean(axis=1)[:, 0]
    label = np.searchsorted(cuts, mid)
    return [elements[label == k] for k in range(len(cuts) + 1)]


def _nodes_of(model: Model, elements: np.ndarray) -> np.ndarray:
    return np.unique(model.nodes.index(model.elements.nodes[elements]).reshape(-1))


def _free_dofs(asm: Assembly, nodes: np.ndarray) -> np.ndarray:
    d = (6 * nodes[:, None] + np.arange(6)[None, :]).reshape(-1)
    return d[~asm.dof.fixed[d]]


def plan_pieces(model: Model, asm: Assembly, K: sp.spmatrix, M: sp.spmatrix, lam: float,
                max_coordinates: int, local_dofs: np.ndarray,
                attach_dofs: np.ndarray, cuts_at: str = "mid-span") -> list[Piece]:
    """Cut ``model`` into pieces within ``max_coordinates`` (see the module docstring).
    ``K``, ``M``: the whole line's tangent and mass on all 6n DOF (rows of fixed DOF are
    ignored); ``lam``: the fixed-interface cut-off (rad/s)^2; ``local_dofs``,
    ``attach_dofs``: global DOF of the user's interface and of the attachment loads."""
    everything = np.arange(len(model.elements))
    label = _element_graph_parts(model, everything)
    pieces: list[Piece] = []
    smallest = 0
    for part in np.unique(label):
        els = everything[label == part]
        cuts = _candidate_cuts(model, els, cuts_at)
        segs = _segments(model, els, cuts)
        segs = [s for s in segs if len(s)]
        seg_nodes = [_nodes_of(model, s) for s in segs]
        shared = [np.intersect1d(seg_nodes[i], seg_nodes[i + 1]) for i in range(len(segs) - 1)]
        cut_dof = [_free_dofs(asm, s) for s in shared]
        sizes, inner = [], []
        for i, nodes in enumerate(seg_nodes):
            ends = np.concatenate([shared[j] for j in (i - 1, i) if 0 <= j < len(shared)])
            interior = _free_dofs(asm, np.setdiff1d(nodes, ends))
            free_local = np.setdiff1d(interior, local_dofs)  # attachment DOF stay interior
            count = Shifts(K[free_local][:, free_local].tocsc(),
                           M[free_local][:, free_local].tocsc()).count(lam)
            extra = np.isin(interior, local_dofs).sum() + np.isin(interior, attach_dofs).sum()
            inner.append(count + int(extra))
            # its cut DOF, each an interface coordinate and a residual vector
            sizes.append(count + int(extra) + 2 * sum(len(cut_dof[j]) for j in (i - 1, i)
                                                      if 0 <= j < len(cut_dof)))
        smallest = max(smallest, max(sizes))
        if max(sizes) > max_coordinates:
            continue  # reported below with the smallest cap possible
        groups = _pack(inner, [len(c) for c in cut_dof], max_coordinates)
        section = model.wires[int(model.elements.wire[els[0]])].section
        for a, b, bound in groups:
            sel = np.concatenate(segs[a:b + 1])
            nodes = _nodes_of(model, sel)
            ends = [shared[j] for j in (a - 1, b) if 0 <= j < len(shared)]
            x = model.nodes.xyz[nodes, 0]
            pieces.append(Piece(sel, nodes, np.concatenate(ends) if ends else
                                np.zeros(0, int), bound, (float(x.min()), float(x.max())),
                                section))
    if smallest > max_coordinates:
        raise InputError(f"a body of at most {max_coordinates} coordinates is not possible: "
                         f"the smallest piece between two cuts (one span) needs {smallest} "
                         f"(its cut DOF, interface DOF, attachment vectors and fixed-interface "
                         f"modes below the cut-off); give a cap of at least {smallest}, or a "
                         "lower frequency")
    return pieces


def _pack(inner: list[int], cut: list[int], cap: int) -> list[tuple[int, int, int]]:
    """Segments ``0..n-1`` (``inner[i]``: size bound of segment i's interior; ``cut[j]``:
    DOF of the cut between segment j and j+1) into consecutive groups within ``cap``:
    ``[(first, last, size bound)]``; the fewest groups, then the most even."""
    n = len(inner)

    def bound(a, b):
        released = sum(cut[a:b])  # cuts inside the group become interior
        ends = (cut[a - 1] if a > 0 else 0) + (cut[b] if b < n - 1 else 0)
        return sum(inner[a:b + 1]) + 2 * released + 2 * ends

    # fewest groups: greedy from the left; then balance with the same count by a
    # minimax dynamic programme over split points
    count, a = 0, 0
    while a < n:
        b = a
        while b + 1 < n and bound(a, b + 1) <= cap:
            b += 1
        count, a = count + 1, b + 1
    best: dict = {}

    def solve(a, k):  # split segments a..n-1 into k groups minimising the largest bound
        if (a, k) in best:
            return best[(a, k)]
        if k == 1:
            out = (bound(a, n - 1), [(a, n - 1)])
        else:
            out = (np.inf, [])
            for b in range(a, n - k + 1):
                first = bound(a, b)
                if first > cap:
                    break
                rest, groups = solve(b + 1, k - 1)
                worst = max(first, rest)
                if worst < out[0]:
                    out = (worst, [(a, b)] + groups)
        best[(a, k)] = out
        return out

    _, groups = solve(0, count)
    return [(a, b, int(bound(a, b))) for a, b in groups]


def piece_model(model: Model, asm: Assembly, piece: Piece, owner: np.ndarray,
                index: int) -> Model:
    """The piece as a model of its own: its elements, nodes and wires (renumbered), the
    unstressed lengths of the whole line's assembly, the point masses, springs and
    constraints of the nodes it owns (``owner[node position] == index``); cut nodes are
    held for the model's connectivity check only (the piece's free DOF are the line's)."""
    els = piece.elements
    wires_used = np.unique(model.elements.wire[els])
    renumber = np.full(len(model.wires), -1)
    renumber[wires_used] = np.arange(len(wires_used))
    ids = model.nodes.ids[piece.nodes]
    mine = owner[piece.nodes] == index
    own_ids = set(ids[mine].tolist())

    def take(node_ids):
        return np.array([int(n) in own_ids for n in node_ids], bool)

    ms, sp_, cs = model.masses, model.springs, model.constraints
    pm, ps, pc = take(ms.node), take(sp_.node), take(cs.node)
    cut_ids = model.nodes.ids[piece.cut_nodes]
    from catenary_io.model import Elements, Forces, Nodes

    return Model(
        name=f"{model.name} piece {index + 1}",
        nodes=Nodes(ids, model.nodes.xyz[piece.nodes]),
        elements=Elements(model.elements.ids[els], model.elements.nodes[els],
                          renumber[model.elements.wire[els]]),
        wires=tuple(model.wires[w] for w in wires_used), conductors=model.conductors,
        constraints=Constraints(np.concatenate([cs.node[pc], cut_ids]),
                                np.vstack([cs.dofs[pc], np.ones((len(cut_ids), 6), bool)])),
        forces=Forces(np.zeros(0, int), np.zeros((0, 3)), np.zeros(0, int)),
        masses=PointMasses(ms.node[pm], ms.mass[pm], ms.kind[pm], ms.label[pm]),
        springs=Springs(sp_.node[ps], sp_.stiffness[ps], sp_.role[ps], sp_.label[ps],
                        sp_.offset[ps] if sp_.offset is not None else None),
        components=model.components, gravity=model.gravity, meta=dict(model.meta),
        unstressed_length=asm.unstressed[els])


def reduce_chain(model: Model, static: StaticResult, f_max: float, max_coordinates: int, *,
                 interface_nodes=(), attachment_nodes=(), mass: str = "mixed",
                 assembly: Assembly | None = None, cuts_at: str = "mid-span",
                 progress=None, exact_contact_wire: bool = False) -> Chain:
    """The line as a chain of Craig-Bampton bodies of at most ``max_coordinates`` each:
    fixed-interface modes below ``f_max`` [Hz]; interface: every free DOF at the cuts and
    the vertical DOF at ``interface_nodes`` (ids); attachment vectors for vertical loads
    at ``attachment_nodes`` (ids). ``progress(k, n, body)`` after each body.
    ``exact_contact_wire``: the contact wires' bending by the exact tensioned-beam
    element, as the interaction's line has it (see :func:`solvers.reduction.craig_bampton`)."""
    from solvers.dynamics import contact_wire_bending

    t0 = time.perf_counter()
    asm = assembly or prepare(model, mass=mass)
    u = static.final.reshape(-1)
    N, _, K = internal_force(asm, u, asm.unstressed)
    if exact_contact_wire:
        K = K + contact_wire_bending(model, asm, u, N)
    K = K.tocsr()
    M = asm.M.tocsr()
    lam = (2 * np.pi * f_max) ** 2

    def vertical(ids):
        pos = model.nodes.index(np.asarray(ids, np.int64))
        if np.any(pos < 0):
            raise InputError(f"nodes not in the model: {np.asarray(ids)[pos < 0][:5].tolist()}")
        d = 6 * np.unique(pos) + 2
        return d[~asm.dof.fixed[d]]

    local, attach = vertical(interface_nodes), vertical(attachment_nodes)
    attach = np.setdiff1d(attach, local)
    if cuts_at not in CUTS:
        raise InputError(f"cuts at {cuts_at!r}: expected one of {', '.join(CUTS)}")
    pieces = plan_pieces(model, asm, K, M, lam, max_coordinates, local, attach, cuts_at)
    owner = np.full(len(model.nodes), len(pieces))
    for k, p in enumerate(pieces):  # a shared node goes to the first piece holding it
        owner[p.nodes] = np.minimum(owner[p.nodes], k)
    bodies = []
    for k, p in enumerate(pieces):
        bodies.append(_reduce_piece(model, asm, u, p, owner, k, lam, local, attach, mass,
                                    exact_contact_wire))
        if bodies[-1].size > max_coordinates:  # the bound is rigorous: a bug if it is not
            raise RuntimeError(f"piece {k + 1}: {bodies[-1].size} coordinates over its "
                               f"bound {p.size_bound}")
        log.info("chain body %d/%d: %d coordinates (bound %d), x %.0f-%.0f m", k + 1,
                 len(pieces), bodies[-1].size, p.size_bound, *p.extent)
        if progress is not None:
            progress(k, len(pieces), bodies[-1])
    # extents at the equilibrium (the bodies' node positions)
    chain = Chain(tuple(bodies), np.array([[b.xyz[:, 0].min(), b.xyz[:, 0].max()]
                                           for b in bodies]),
                  tuple(p.section for p in pieces))
    return chain.with_checks(dict(
        bodies=len(bodies), max_coordinates=int(max_coordinates),
        largest_body=int(max(b.size for b in bodies)), size=chain.size,
        fixed_interface_cutoff_hz=f_max,
        cut_nodes=int(sum(len(j["nodes"]) for j in chain.joints())),
        seconds=time.perf_counter() - t0))


def _reduce_piece(model, asm, u, piece: Piece, owner, index, lam, local, attach, mass,
                  exact=False):
    from solvers.dynamics import contact_wire_bending

    sub = piece_model(model, asm, piece, owner, index)
    sasm = prepare(sub, mass=mass, planar=asm.dof.planar)
    u_s = u.reshape(-1, 6)[piece.nodes].reshape(-1)
    N, _, Ks = internal_force(sasm, u_s, sasm.unstressed)
    if exact:
        Ks = (Ks + contact_wire_bending(sub, sasm, u_s, N)).tocsr()
    # the piece's free DOF are the line's (cut nodes are held in ``sub`` for its check)
    gdof = (6 * piece.nodes[:, None] + np.arange(6)[None, :]).reshape(-1)
    free = np.where(~asm.dof.fixed[gdof])[0]
    where = np.full(asm.n, -1)
    where[gdof] = np.arange(len(gdof))
    cut = where[_free_dofs(asm, piece.cut_nodes)] if len(piece.cut_nodes) else np.zeros(0, int)
    mine_local = where[local[np.isin(local, gdof)]]
    mine_attach = where[attach[np.isin(attach, gdof)]]
    mine_attach = np.setdiff1d(mine_attach, cut)
    groups, tensions, KG = tension_groups(sub, sasm, u_s, N, free)
    xyz = sasm.X + u_s.reshape(-1, 6)[:, :3]
    node_mass = np.asarray(sasm.M[0::6].sum(axis=1)).ravel()
    return reduce_matrices(Ks[free][:, free], sasm.M[free][:, free], free,
                           np.union1d(cut, mine_local), np.sqrt(lam) / (2 * np.pi),
                           node_ids=sub.nodes.ids.copy(), xyz=xyz, node_mass=node_mass,
                           groups=groups, tensions=tensions, K_G_parts=KG,
                           attachment=mine_attach if len(mine_attach) else None,
                           interface_residual=cut if len(cut) else None)


def chain_modes(chain: Chain, f_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [Hz] below ``f_max`` of the joined chain and its mode shapes in
    the assembled coordinates ``(n, modes)``, mass-normalised."""
    from solvers.modes import modes_below

    K, M = chain.assemble()
    lam, q = modes_below(K, M, (2 * np.pi * f_max) ** 2)
    keep = lam > 0
    return np.sqrt(lam[keep]) / (2 * np.pi), q[:, keep]


def line_dofs(chain: Chain, model: Model) -> list[np.ndarray]:
    """Each body's free DOF in the whole model's numbering (6 * node position + k)."""
    out = []
    for b in chain.bodies:
        pos = model.nodes.index(b.node_ids[b.free_dofs // 6])
        out.append(6 * pos + b.free_dofs % 6)
    return out


def _owners(chain: Chain, model: Model, rows: np.ndarray, maps):
    """``(rows mask, body row of each, body, its coordinate map)`` per body: each of the
    global DOF ``rows`` is taken from the first body holding it (a cut DOF is in two,
    with the same value)."""
    done = np.zeros(len(rows), bool)
    for b, idx, dofs in zip(chain.bodies, maps, line_dofs(chain, model), strict=True):
        where = np.full(6 * len(model.nodes), -1)
        where[dofs] = np.arange(len(dofs))
        r = where[rows]
        take = (r >= 0) & ~done
        done |= take
        yield take, r, b, idx


def chain_checks(chain: Chain, model: Model, asm: Assembly, static: StaticResult, full,
                 f_max: float, load_nodes=(), stiffness_change=None) -> dict:
    """The chain against the full model: its frequencies below ``f_max`` paired with the
    full modes ``full`` (a ModesResult) by MAC (Hungarian pairing of every mode), how much
    of each full mode lies in the chain's modes (mass-weighted), the static deflection
    under vertical unit loads at ``load_nodes`` (ids), and the mass. ``stiffness_change``:
    see :func:`solvers.body_checks.body_checks`."""
    from solvers.mac import pair_modes
    from solvers.modes import tangent_system

    t0 = time.perf_counter()
    f_full = full.frequencies[(full.frequencies > 0) & (full.frequencies < f_max)]
    sel = np.where((full.frequencies > 0) & (full.frequencies < f_max))[0]
    f_chain, q = chain_modes(chain, f_max)
    free = asm.dof.free
    Kf, Mf = tangent_system(asm, static, stiffness_change)
    phi = full.shapes[sel].reshape(len(sel), -1)[:, free].T  # (n_free, modes)
    Mphi = Mf @ phi
    norm_full = np.einsum("ik,ik->k", phi, Mphi)
    del phi
    # phi^T M psi body by body (each free DOF from one body): the chain's modes are never
    # expanded over the whole line at once; they are mass-normalised on the assembled
    # mass, which is the line's mass seen through the bodies' bases, so psi^T M psi = 1
    maps, _, _ = chain.coordinate_map()
    C = np.zeros((len(sel), q.shape[1]))
    for take, r, b, idx in _owners(chain, model, free, maps):
        C += Mphi[take].T @ (b.basis[r[take]] @ q[idx])
    del Mphi
    mac = C ** 2 / norm_full[:, None]  # mass-weighted (both sets mass-normalised)
    pairs = pair_modes(mac)
    i = np.array([a for a, _, _ in pairs], int)
    j = np.array([b for _, b, _ in pairs], int)
    err = np.abs(f_chain[j] / f_full[i] - 1)
    captured = (C ** 2).sum(axis=1) / norm_full
    out = {"full_modes_below_fmax": int(len(f_full)), "chain_modes_below_fmax":
           int(len(f_chain)), "fmax_hz": f_max,
           "max_frequency_error": float(err.max()) if len(err) else 0.0,
           "max_frequency_error_by_index": float(np.max(np.abs(
               f_chain[:len(f_full)] / f_full[:len(f_chain)] - 1))) if len(f_full) else 0.0,
           "worst_pair": (int(i[np.argmax(err)]), int(j[np.argmax(err)]),
                          float(mac[i, j][np.argmax(err)])) if len(err) else None,
           "mac_min": float(mac[i, j].min()) if len(i) else 1.0,
           "mac_below_0_9": int(np.sum(mac[i, j] < 0.9)),
           "subspace_min": float(captured.min()) if len(captured) else 1.0}
    total = float(sum(np.sum(b.node_mass) for b in chain.bodies))
    out.update(mass=total, mass_error=abs(total / model.total_mass() - 1))
    if len(load_nodes):
        out.update(static_deflection_error=static_check(chain, model, Kf, free, load_nodes),
                   static_load_points=int(len(load_nodes)))
    out["check_seconds"] = time.perf_counter() - t0
    return out


def checked_chain(chain: Chain, model: Model, asm: Assembly, static: StaticResult,
                  f_max: float, *, full=None, mode_factor: float, load_nodes=(),
                  stiffness_change=None,
                  damping: float = 0.02, band=None) -> Chain:
    """The chain with its checks: ``fmax_hz`` [Hz] and the ``mode_factor`` it was reduced
    with, :func:`chain_checks` against the full modes ``full`` below ``f_max`` (each
    ``chain_``-prefixed; none without ``full``) and the Rayleigh damping ``damping`` in
    ``band`` (:func:`solvers.body_checks.damping_checks`; default from the line's first
    mode, the full model's or else the chain's, to ``f_max``). Each body gets its place
    (``chain_body`` of ``chain_bodies``, ``extent_m``), its ``mass`` [kg] and the chain's
    checks against the full model and of the damping."""
    from solvers.body_checks import damping_band, damping_checks

    checks = {"fmax_hz": f_max, "mode_factor": mode_factor}
    if full is not None:
        checks.update({f"chain_{k}": v for k, v in chain_checks(
            chain, model, asm, static, full, f_max, load_nodes=load_nodes,
            stiffness_change=stiffness_change).items()})
        first = full.frequencies
    else:
        first, _ = chain_modes(chain, f_max)
    checks.update(damping_checks(damping, damping_band(first, f_max, band)))
    chain = chain.with_checks(checks)
    shared = {k: v for k, v in chain.checks.items()
              if k.startswith(("chain_", "damping_", "fmax_hz"))}
    bodies = tuple(b.with_checks(dict(chain_body=k + 1, chain_bodies=len(chain.bodies),
                                      extent_m=chain.extents[k],
                                      mass=float(np.sum(b.node_mass)), **shared))
                   for k, b in enumerate(chain.bodies))
    return dataclasses.replace(chain, bodies=bodies)


def static_check(chain: Chain, model: Model, Kf: sp.spmatrix, free: np.ndarray,
                 load_nodes) -> float:
    """Largest relative error of the chain's vertical deflection under unit vertical
    loads at ``load_nodes`` (ids), one at a time, against the full tangent solution."""
    import scipy.sparse.linalg as sla

    where = np.full(6 * len(model.nodes), -1)
    where[free] = np.arange(len(free))
    g = 6 * model.nodes.index(np.asarray(load_nodes, np.int64)) + 2
    g = g[where[g] >= 0]
    F = np.zeros((len(free), len(g)))
    F[where[g], np.arange(len(g))] = 1.0
    u_full = sla.splu(Kf.tocsc()).solve(F)[where[g], np.arange(len(g))]
    K, _ = chain.assemble()
    # the reduced load of a unit force at DOF d: the basis row at d (owner body only)
    rows = expand_rows(chain, model, g)
    y = sla.splu(K.tocsc()).solve(rows.T)
    u_chain = np.einsum("kn,nk->k", rows, y)
    return float(np.max(np.abs(u_chain / u_full - 1)))


def node_row(chain: Chain, model: Model, node_id: int, component: int = 2) -> np.ndarray:
    """``(n,)``: how one DOF of one of the line's nodes (default its vertical
    displacement) follows from the assembled chain coordinates; also the reduced load of a
    unit force there."""
    pos = int(model.nodes.index([node_id])[0])
    return expand_rows(chain, model, np.array([6 * pos + component]))[0]


def expand_rows(chain: Chain, model: Model, rows: np.ndarray) -> np.ndarray:
    """``(len(rows), n)``: the assembled chain's map from coordinates to the global DOF
    ``rows`` (each row's owner body: its basis row at that DOF)."""
    maps, n, _ = chain.coordinate_map()
    out = np.zeros((len(rows), n))
    for take, r, b, idx in _owners(chain, model, rows, maps):
        out[np.ix_(np.where(take)[0], idx)] = b.basis[r[take]]
    return out
