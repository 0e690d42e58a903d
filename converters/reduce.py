"""The ``reduce`` pipeline: form-found line -> Craig-Bampton body file with its checks
(computed by :mod:`solvers.body_checks`), or Nastran's KGG/MGG -> body; a chain of bodies
under a size cap is :mod:`converters.chain`'s."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catenary_io.errors import InputError
from catenary_io.flexbody import write_body
from catenary_io.model import Model
from converters.consumers import DEFAULT_ROLES, line_track, write_consumers
from solvers.body_checks import line_checks


@dataclass(frozen=True)
class ReduceRequest:
    """What ``catenary reduce`` asks for: a body of a line (``source`` a survey, design,
    deck or preset), a chain of bodies of at most ``max_coordinates`` coordinates each,
    or a body of Nastran's KGG/MGG (``source`` an ``.op2``/``.op4`` with ``deck`` and
    ``interface_grids``). The fields are :func:`reduce_line`'s,
    :func:`converters.chain.reduce_line_chain`'s and :func:`reduce_nastran`'s."""

    source: str
    output: Path
    fmax: float = 30.0
    mode_factor: float = 2.5
    roles: tuple[str, ...] = DEFAULT_ROLES
    attachment_roles: tuple[str, ...] = ()
    tension_range: tuple[float, ...] = ()
    regulated: bool = False
    mbdyn: Path | None = None
    mbdyn_nodes: str = "points"
    sid: Path | None = None
    damping: float = 0.02
    damping_band: tuple[float, float] | None = None
    max_coordinates: int | None = None
    cuts_at: str = "mid-span"
    deck: Path | None = None
    interface_grids: tuple[int, ...] = ()
    interface_components: tuple[int, ...] = (3,)
    preload: Path | None = None
    exact_contact_wire: bool = False

    @property
    def kind(self) -> str:
        """``chain``, ``nastran`` (matrices in the source) or ``line``."""
        if self.max_coordinates is not None:
            return "chain"
        return "nastran" if is_matrix_file(self.source) else "line"


def is_matrix_file(source: str | Path) -> bool:
    """Whether ``source`` names Nastran matrices (OP2 or OP4) rather than a line."""
    return Path(source).suffix.lower() in (".op2", ".op4")


def reduce_source(request: ReduceRequest) -> list[str]:
    """Reduce what ``request`` names, write the body (or the chain) and its consumer
    files, and return what was made in a few lines of text."""
    from catenary_io.formats import read_model

    r = request
    if r.kind == "nastran":
        body = reduce_nastran(Path(r.source), r.deck, r.output,
                              interface_grids=list(r.interface_grids),
                              components=list(r.interface_components), fmax=r.fmax,
                              mode_factor=r.mode_factor, preload=r.preload,
                              tension_range=r.tension_range,
                              attachment_roles=r.attachment_roles,
                              exact_contact_wire=r.exact_contact_wire)
        return [f"body: {nastran_summary(body)}", f"wrote {r.output}"]
    if r.kind == "chain":
        from converters.chain import CHAIN_ATTACHMENT_ROLES, chain_summary, reduce_line_chain

        chain = reduce_line_chain(read_model(r.source), r.output, r.max_coordinates,
                                  fmax=r.fmax, mode_factor=r.mode_factor, roles=r.roles,
                                  attachment_roles=r.attachment_roles or CHAIN_ATTACHMENT_ROLES,
                                  sid=True, mbdyn=True, mbdyn_nodes=r.mbdyn_nodes,
                                  damping=r.damping, damping_band=r.damping_band,
                                  cuts_at=r.cuts_at, exact_contact_wire=r.exact_contact_wire)
        return [f"chain: {chain_summary(chain)}", damping_text(chain.checks),
                f"wrote {r.output / 'chain.json'} and {len(chain.bodies)} bodies beside it"]
    body = reduce_line(read_model(r.source), r.output, fmax=r.fmax, mode_factor=r.mode_factor,
                       roles=r.roles, mbdyn=r.mbdyn, mbdyn_nodes=r.mbdyn_nodes,
                       damping=r.damping, sid=r.sid, attachment_roles=r.attachment_roles,
                       tension_range=r.tension_range, regulated=r.regulated,
                       damping_band=r.damping_band, exact_contact_wire=r.exact_contact_wire)
    return [f"body: {summary(body)}", damping_text(body.checks),
            "wrote " + ", ".join(str(p) for p in (r.output, r.mbdyn, r.sid) if p)]


def reduce_line(model: Model, output: Path, *, fmax: float = 30.0, mode_factor: float = 2.5,
                roles=DEFAULT_ROLES, static=None, full_modes=None, mbdyn: Path | None = None,
                mbdyn_nodes: str = "points", damping: float = 0.02, sid: Path | None = None,
                attachment_roles=(), tension_range=(), regulated: bool = False,
                damping_band: tuple[float, float] | None = None,
                exact_contact_wire: bool = False):
    """Reduce ``model`` (form-found first when it has survey points) and write the body.

    The interface is the vertical DOF at the survey points with the given roles; the
    fixed-interface modes go to ``mode_factor * fmax``. The body's frequencies are checked
    against the full model's below ``fmax`` (``full_modes`` when already solved) and stored
    with it. ``tension_range`` (scale factors, e.g. ``(0.5, 2.0)``): the fixed-interface
    modes below ``fmax`` of the line with its tensions scaled so join the basis, keeping
    the body right when a consumer rescales its tensions (see ``craig_bampton``).
    ``regulated``: the body follows the line regulated at the rescaled tensions (droppers
    cut again; ``craig_bampton``'s ``regulated``), checked against the full regulated
    line at the range's scales and by leave-one-out on its samples. ``damping``: the
    Rayleigh damping ratio of the exported damping matrices (MBDyn, SID_FEM), exact at the
    two frequencies of ``damping_band`` [Hz] (default: the band of interest, the line's
    first mode to ``fmax``) and lower between; what it is across the band is stored in the
    checks (``damping_*``) and printed by the CLI. ``attachment_roles``: attachment
    vectors at the contact wire's survey points with those roles (``dropper``: at both
    ends of every dropper, :func:`solvers.body_engine.interaction_attachment`).
    ``exact_contact_wire``: see :func:`solvers.reduction.craig_bampton`; the checks are
    then against the full line with the same exact bending (``full_modes``, if given,
    must be that line's). The body file carries the line's track
    (:mod:`catenary_io.track`), so ``catenary simulate`` runs a pantograph on it. Returns
    the body.
    """
    from solvers.assembly import prepare
    from solvers.dynamics import bending_change_at
    from solvers.formfinding import equilibrium
    from solvers.modes import EigenRequest, solve_modes
    from solvers.reduction import check_attachment_budget, craig_bampton, interface_dofs

    model, static = equilibrium(model, static)
    nodes = model.points.node[np.isin(model.points.role, list(roles))]
    if not len(nodes):
        raise InputError(f"no survey points with roles {', '.join(roles)} to use as interface")
    attach = _attachment(model, attachment_roles)
    asm = prepare(model)
    interface = interface_dofs(model, np.unique(nodes), (2,))
    check_attachment_budget(asm.dof.free, interface, attach)
    samples = None
    if regulated and len(tension_range):
        from solvers.regulated import regulated_samples, regulated_scales

        samples = regulated_samples(model, regulated_scales(tension_range), asm.dof.free)
    body = craig_bampton(model, static, interface, mode_factor * fmax, attachment=attach,
                         assembly=asm,
                         tension_scales=tension_range, scale_band=fmax, samples=samples,
                         exact_contact_wire=exact_contact_wire)
    change = bending_change_at(model, asm, static) if exact_contact_wire else None
    full = (full_modes if full_modes is not None
            else solve_modes(model, static, EigenRequest(0.0, fmax), assembly=asm,
                             stiffness_change=change))
    body = body.with_checks(line_checks(body, model, asm, static, full, fmax,
                                        tension_range=tension_range, samples=samples,
                                        damping=damping, band=damping_band,
                                        stiffness_change=change))
    D = body.rayleigh_damping(damping, *body.checks["damping_band_hz"])
    write_body(output, body, model.name, track=line_track(model, static))
    write_consumers(model, body, D, mbdyn=mbdyn, sid=sid, nodes=mbdyn_nodes, title=model.name)
    return body


def _attachment(model: Model, roles) -> np.ndarray | None:
    """Vertical DOF with attachment vectors for survey-point ``roles`` (see
    :func:`reduce_line`), or None without roles."""
    from solvers.body_engine import interaction_attachment
    from solvers.reduction import interface_dofs

    if not roles:
        return None
    at = interaction_attachment(model, tuple(roles))
    if not len(at):
        raise InputError(f"no contact-wire survey points with roles {', '.join(roles)} for "
                         "attachment vectors")
    return interface_dofs(model, at, (2,))


def damping_text(checks: dict) -> str:
    """The damping a body's exported matrices carry, in words."""
    if "damping_ratio" not in checks:
        return ""
    f1, f2 = checks["damping_band_hz"]
    return (f"damping: Rayleigh {100 * checks['damping_ratio']:.3g} % of critical at {f1:.3g} "
            f"and {f2:.3g} Hz, down to {100 * checks['damping_min_ratio']:.3g} % at "
            f"{checks['damping_min_hz']:.3g} Hz between (name the band with --damping-band)")


def summary(body) -> str:
    c = body.checks
    extra = f" + {c['attachment']} attachment vectors" if c.get("attachment") else ""
    return (f"{c['interface_dof']} interface DOF + {c['modes']} modes{extra} = {body.size} "
            "coordinates "
            f"(full model {c['full_free_dof']} DOF); {c['full_modes_below_fmax']} modes below "
            f"{c['fmax_hz']:g} Hz reproduced within {c['max_frequency_error'] * 100:.2f} % "
            f"(interface fixed {c['fixed_interface_frequency_error'] * 100:.2g} %"
            + (f"; each full mode {c['subspace_min'] * 100:.2f} % in the body's span, "
               f"pair MAC >= {c['mac_min']:.2f}" if "mac_min" in c else "") + "); "
            f"modal mass off-diagonals {c['modal_mass_max_offdiagonal']:.1e}; mass "
            f"{c['mass']:.1f} kg ({c['mass_error']:.1e} from the model's)"
            + (f"; static deflection at {c['static_load_points']} contact-wire points within "
               f"{c['static_deflection_error'] * 100:.2g} %" if "static_load_points" in c
               else "")
            + ("; regulated at " + ", ".join(
                f"{s:g} T within {e * 100:.2f} %" for s, e in
                zip(c["regulated_check_scales"], c["regulated_frequency_errors"],
                    strict=True))
               + f" ({len(c['regulated_scales'])} samples, interpolation <= "
               f"{c['tension_interpolation_error'] * 100:.2g} % leaving one out)"
               if "regulated_scales" in c else ""))


def nastran_summary(body) -> str:
    """A body of Nastran's matrices in one line: its size and tension groups."""
    c = body.checks
    return (f"{c['interface_dof']} interface DOF + {c['modes']} modes = {body.size} "
            f"coordinates (of {c['full_free_dof']} DOF)"
            + (f"; tension groups {', '.join(body.groups)}" if body.groups else
               "; KGG taken as the whole tangent (no --preload)"))


def reduce_nastran(matrices: Path, deck: Path, output: Path, *, interface_grids,
                   components=(3,), fmax: float = 30.0, mode_factor: float = 2.5,
                   attachment_grids=(), preload: Path | None = None, tension_range=(),
                   attachment_roles=(), exact_contact_wire: bool = False):
    """Craig-Bampton body from Nastran's own g-set matrices ``KGG`` and ``MGG`` (an OP2 or
    OP4 file, e.g. from a deck written with ``catenary deck --matrices``), with the grids
    and constraints of ``deck``. The g-set is ordered by grid id, six components each;
    the deck's SPCs (and the out-of-plane DOF of a planar model) are removed. Interface:
    components (1-6, Nastran numbering) at ``interface_grids``.

    The KGG that ``catenary deck --matrices`` makes Nastran write is assembled before any
    load (elastic stiffness at the GRID geometry). ``preload``: an OP2 of the line's static
    solution (SOL 106 with FORCE=ALL; it may be the matrices' own file). Its final
    displacements turn KGG's axial stiffness to the equilibrium chords
    (:func:`solvers.assembly.elastic_geometry_update`: KGG at the GRID geometry plus the
    differential stiffness at the equilibrium is the tangent of no state; a pantograph's
    minimum contact force on EN 50318 was 5.3 % off for it), and its element axial forces
    give the differential stiffness ``sum_e N_e / l_e (I - e e^T)`` (rods, bars, beams; the
    string part, as the reference solver's), added to KGG and kept per unit tension of each
    tension group, so the body rescales tensions like one reduced from the reference
    solver. KGG + both is Nastran's own LGDISP tangent at the SOL 106 equilibrium, and the
    reference solver's. Without ``preload`` the
    file's KGG is taken as the whole tangent (e.g. KGG + KDGG from a DMAP of the user's)
    and the body has no tension groups. ``tension_range``: as in :func:`reduce_line` (needs
    ``preload``)."""
    from catenary_io.bdf_read import read_deck
    from solvers.assembly import elastic_geometry_update, geometric_stiffness, prepare
    from solvers.reduction import interface_dofs, reduce_matrices, tension_groups

    if exact_contact_wire and preload is None:
        raise InputError("--exact-contact-wire with Nastran matrices needs --preload (the "
                         "element forces the exact bending depends on)")
    model = read_deck(deck).model
    K, M = gset_matrices(Path(matrices), model)
    asm = prepare(model)
    free = asm.dof.free
    xyz = model.nodes.xyz.copy()
    groups, tensions, KG = [], [], []
    if preload is not None:
        u, N = nastran_preload(Path(preload), model)
        K = (K + elastic_geometry_update(asm, u)
             + geometric_stiffness(asm, u, np.arange(len(N)), N)).tocsr()
        if exact_contact_wire:  # Nastran's CBEAMs are cubic: the interaction's line is not
            from solvers.dynamics import contact_wire_bending

            K = (K + contact_wire_bending(model, asm, u, N)).tocsr()
        groups, tensions, KG = tension_groups(model, asm, u, N, free)
        xyz = xyz + u.reshape(-1, 6)[:, :3]
    comps = tuple(int(c) - 1 for c in components)
    if any(not 0 <= c < 6 for c in comps):
        raise InputError("interface components are Nastran's 1-6")
    attach = interface_dofs(model, attachment_grids, (2,)) if len(attachment_grids) else \
        _attachment(model, attachment_roles)
    body = reduce_matrices(K[free][:, free], M[free][:, free], free,
                           interface_dofs(model, np.asarray(interface_grids), comps),
                           mode_factor * fmax, node_ids=model.nodes.ids.copy(), xyz=xyz,
                           node_mass=np.asarray(M[0::6].sum(axis=1)).ravel(),
                           groups=groups, tensions=tensions, K_G_parts=KG,
                           attachment=attach, tension_scales=tension_range, scale_band=fmax)
    source = f"Nastran {matrices.name} + {Path(deck).name}"
    if preload is not None:
        source += f" + preload {Path(preload).name}"
    body = body.with_checks({"source": source, "fmax_hz": fmax})
    track = (nastran_track(model, preload, interface_grids, exact=exact_contact_wire)
             if preload is not None else None)
    write_body(output, body, model.name, track=track)
    return body


def gset_matrices(matrices: Path, model: Model):
    """``(K, M)``: KGG and MGG of an OP2 or OP4 file, from Nastran's g-set order (grids by
    id, six components each) into ours (``6 * node position + component``), checked
    against the deck's grids."""
    from catenary_io.errors import Problem

    if matrices.suffix.lower() == ".op4":
        from catenary_io.op4 import read_op4

        mats = read_op4(matrices)
    else:
        from catenary_io.op2 import read_op2

        mats = read_op2(matrices).matrices
    missing = [n for n in ("KGG", "MGG") if n not in mats]
    if missing:
        raise InputError(Problem(f"no {' or '.join(missing)} matrix (found: "
                                 f"{', '.join(sorted(mats)) or 'none'})", str(matrices)))
    K, M = mats["KGG"].tocsr(), mats["MGG"].tocsr()
    n = 6 * len(model.nodes)
    if K.shape != (n, n) or M.shape != (n, n):
        raise InputError(Problem(f"KGG {K.shape} / MGG {M.shape} do not match the deck's "
                                 f"{len(model.nodes)} grids x 6 = {n} g-set DOF", str(matrices)))
    order = np.argsort(model.nodes.ids, kind="stable")
    ours = (6 * order[:, None] + np.arange(6)[None, :]).reshape(-1)
    perm = np.empty(n, int)
    perm[ours] = np.arange(n)
    return K[perm][:, perm], M[perm][:, perm]


def nastran_track(model: Model, preload: Path, interface_grids=(), exact: bool = False):
    """The track of a line that lives in Nastran: the deck's grids, elements and wires
    (``model``, :func:`catenary_io.bdf_read.read_deck`) at the SOL 106 equilibrium of
    ``preload`` (its final displacements), linearised with the deck's own cubic beams, so
    the body of the same run's KGG/MGG carries a pantograph on exactly that model. A deck
    names no steady arms: the ``interface_grids`` on a contact wire stand for them (the
    spans and the uplift the statistics report). ``exact``: the contact wire's elements
    are the exact tensioned beams (a body reduced with ``exact_contact_wire``)."""
    import dataclasses

    from catenary_io.results import StaticResult
    from solvers.body_engine import track_of
    from solvers.dynamics import linearise

    u, _ = nastran_preload(Path(preload), model)
    static = StaticResult(model.nodes.ids, u.reshape(1, -1, 6), np.ones(1))
    track = track_of(linearise(model, static, exact_contact_wire=exact))
    if len(track.support_keys) or not len(interface_grids):
        return track
    keys, xs, names = [], [], []
    x = model.nodes.xyz[:, 0] + u.reshape(-1, 6)[:, 0]
    for w in track.wires:
        on = np.isin(w.keys[:, 0] // 6, np.asarray(interface_grids)) & (w.keys[:, 0] >= 0)
        for k in w.keys[on, 0]:
            keys.append(int(k))
            xs.append(float(x[model.nodes.index([k // 6])[0]]))
            names.append(f"{w.name}@x={xs[-1]:.6g}")
    return dataclasses.replace(track, support_keys=np.array(keys, np.int64),
                               support_x=np.array(xs), support_names=tuple(names))


def nastran_preload(path: Path, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Final displacements ``(6 n,)`` (our node order) and element axial forces ``(m,)``
    (our element order) of the first static subcase with element forces in OP2 ``path``.
    Every grid and every line element of ``model`` must be there, and a nonlinear
    static's last stored step must be at the full load."""
    from catenary_io.errors import Problem
    from catenary_io.model import id_positions
    from catenary_io.op2 import read_op2

    statics = read_op2(path).statics
    with_forces = [s for _, s in sorted(statics.items()) if s.axial_force.size]
    if not with_forces:
        raise InputError(Problem("no static subcase with element forces (the deck needs "
                                 "FORCE = ALL, as catenary's decks ask)", str(path)))
    st = with_forces[0]
    if not np.isclose(st.load_factors[-1], 1.0, rtol=0, atol=1e-6):
        raise InputError(Problem(f"the last stored load step is at load factor "
                                 f"{st.load_factors[-1]:g}: the nonlinear static did not reach "
                                 "the full load", str(path)))
    pos = model.nodes.index(st.node_ids)
    missing = np.setdiff1d(model.nodes.ids, st.node_ids[pos >= 0])
    if len(missing):
        raise InputError(Problem(f"{len(missing)} grids of the deck have no displacement, "
                                 f"e.g. {missing[:5].tolist()}", str(path)))
    u = np.zeros((len(model.nodes), 6))
    u[pos[pos >= 0]] = st.final[pos >= 0]
    pick = id_positions(st.element_ids, model.elements.ids)
    if np.any(pick < 0):
        raise InputError(Problem(f"{int(np.sum(pick < 0))} elements of the deck have no axial "
                                 f"force, e.g. {model.elements.ids[pick < 0][:5].tolist()}",
                                 str(path)))
    return u.reshape(-1), np.asarray(st.axial_force[-1], float)[pick]
