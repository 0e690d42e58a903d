"""Craig-Bampton reduction of the prestressed line, with geometric stiffness per tension.

With the free DOF split into interface (boundary) ``b`` and interior ``i``::

    u = T q,   T = [[I, 0], [Psi, Phi]],   Psi = -K_ii^-1 K_ib,
    K_ii Phi = M_ii Phi Lambda   (fixed-interface normal modes, mass-normalised),
    K_r = T^T K T,  M_r = T^T M T                      (Craig and Bampton, 1968).

``K`` is the tangent stiffness at the static equilibrium. Its geometric part is kept per
unit load of each tension group (contact wires, messengers, stitch wires): with the
element forces N at equilibrium, ``K_G,g = sum_{e in g} N_e / l_e (I - e e^T) / T_g``, so a
consumer rescales tensions without a new FE run: ``K_r(T) = K_E,r + sum_g T_g K_G,g,r``
(the geometry of the equilibrium is kept; exact for taut wires, approximate when the sag
changes with the tension: on a sagging line within about 1 % for +-10 % of tension). A body
*regulated* over a tension range also carries the reduced matrices of the line form-found
again at sample tensions, on the same basis, and interpolates them (``craig_bampton``'s
``regulated``). Interior modes are found with the sliced eigen-solver, so no DOF cap
applies.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

# the body and its damping formulas live with the data types; imported here as well, their
# old home
from catenary_io.body import (  # noqa: F401
    ReducedBody,
    rayleigh_coefficients,
    rayleigh_ratio,
)
from catenary_io.errors import InputError, Problem
from catenary_io.model import Model
from catenary_io.results import StaticResult
from solvers.assembly import Assembly, geometric_stiffness, internal_force, prepare
from solvers.modes import eigen_by_parts
from solvers.regulated import (
    build_droppers,
    dropper_rows,
    dropper_state,
    regulated_samples,
    regulated_scales,
)

log = logging.getLogger(__name__)
DEFAULT_ATTACHMENT_GB = 8.0  # memory budget of a body's attachment vectors [GB]
ATTACHMENT_GB_VARIABLE = "CATENARY_MAX_ATTACHMENT_GB"  # raises it, the CLI included
GROUPS = ("contact_wire", "messenger_wire", "stitch_wire")
PROJECT_COLUMNS = 512  # basis columns per block of the projections T^T A T


def interface_dofs(model: Model, nodes, components=(0, 2)) -> np.ndarray:
    """Global DOF of ``components`` (0 = ux ... 5 = rz) at node ids ``nodes``."""
    pos = model.nodes.index(np.asarray(nodes))
    if np.any(pos < 0):
        raise InputError(f"interface nodes not in the model: {np.asarray(nodes)[pos < 0][:5]}")
    return (6 * pos[:, None] + np.asarray(components)[None, :]).reshape(-1)


def craig_bampton(model: Model, static: StaticResult, interface: np.ndarray, f_max: float,
                  *, mass: str = "mixed", assembly: Assembly | None = None,
                  attachment: np.ndarray | None = None, tension_scales=(),
                  scale_band: float | None = None, regulated: bool = False,
                  samples=None, exact_contact_wire: bool = False) -> ReducedBody:
    """Reduce ``model`` prestressed at ``static``: interface DOF ``interface`` (global
    numbering), fixed-interface modes below ``f_max`` [Hz].

    ``tension_scales`` (e.g. ``(0.5, 2.0)``): make the body valid when its tensions are
    rescaled by those factors. A fixed-interface mode's shape depends on the tension (the
    droppers' stiffness does not scale with it), so the modes at ``T`` alone represent
    the line at ``0.5 T`` poorly (2.3 % on EN 50318 below 10 Hz with modes to 25 Hz; 1.5 %
    with modes to 35 Hz). The fixed-interface modes of the rescaled line below
    ``scale_band`` [Hz] (default ``f_max``) join the basis, and the enlarged interior set
    is diagonalised again at ``T`` (Rayleigh-Ritz), so the body keeps its Craig-Bampton
    form with ``fixed_interface_hz`` the Ritz frequencies.

    ``attachment`` (global DOF, e.g. the contact wire's vertical DOF at its survey points):
    residual attachment vectors for loads there. For each, the static response of the
    fixed-interface line ``K_ii^-1 e_a`` less its part in the kept modes, mass-orthonormal
    to them and to each other; they make the body's static response to those loads exact
    (what a contact moving along the wire needs between the modes' reach).

    ``exact_contact_wire``: the contact wires' vertical bending by the exact
    tensioned-beam element, as the interaction's line has it (:func:`solvers.dynamics.
    contact_wire_bending`), for a body a pantograph runs on: EN 50318 (0.25 m elements,
    modes to 50 Hz) had its contact force's minimum 4.7 % above the full engine's with the
    cubic elements, 2.5 % with the exact ones. ``catenary reduce`` checks such a body
    against the full line with the same bending (``stiffness_change`` of
    :func:`solvers.body_checks.body_checks`).

    ``regulated``: with ``tension_scales``, the body follows the line *regulated* at other
    tensions (:func:`solvers.formfinding.regulated`: the sag and the dropper lengths
    change with the tension) instead of keeping the geometry at ``T``. On a sagging line
    the kept geometry holds within 1 % for about +-10 % of tension only (EN 50318: 9 % at
    0.5 T against a nonlinear run): the messenger's sag, so the elastic stiffness of its
    slope, changes as 1/T. The line is form-found again at tension scales from the
    smallest to the largest asked (:func:`solvers.regulated.regulated_scales`: 0.125 apart
    in 1/scale); their fixed-interface modes below ``scale_band`` join the basis, and their
    reduced K and M are stored (``sample_scales``, ``K_samples`` less the droppers'
    tangent, ``M_samples``, ``droppers``) and interpolated by :meth:`ReducedBody.stiffness`
    (:mod:`catenary_io.body`). ``K_E`` and ``K_G`` stay those at ``T`` (the affine form
    exporters write). ``samples``: those regulated lines' matrices when already built
    (:func:`solvers.regulated.regulated_samples`)."""
    if exact_contact_wire and (regulated or samples):
        raise InputError(Problem("a regulated body with the exact contact-wire bending is "
                                 "not available yet: the regulated samples have the cubic "
                                 "bending", field="--exact-contact-wire"))
    t0 = time.perf_counter()
    asm = assembly or prepare(model, mass=mass)
    u = static.final.reshape(-1)
    N, _, K = internal_force(asm, u, asm.unstressed)
    if exact_contact_wire:
        from solvers.dynamics import contact_wire_bending

        K = K + contact_wire_bending(model, asm, u, N)
    free = asm.dof.free
    Kf = K[free][:, free].tocsc()
    Mf = asm.M[free][:, free].tocsc()
    groups, tensions, KG = tension_groups(model, asm, u, N, free)
    xyz = asm.X + static.final[:, :3]
    node_mass = np.asarray(asm.M[0::6].sum(axis=1)).ravel()  # row sums of the ux rows
    if samples is None:
        samples = ()
        if regulated and len(tension_scales):
            samples = regulated_samples(model, regulated_scales(tension_scales), free, mass)
    drops = (asm, dropper_rows(asm, free), dropper_state(asm, u)) if samples else None
    options = ReductionOptions(attachment=attachment, tension_scales=tension_scales,
                               scale_band=scale_band, samples=samples, droppers=drops)
    return reduce_matrices(Kf, Mf, free, interface, f_max, node_ids=model.nodes.ids.copy(),
                           xyz=xyz, node_mass=node_mass, groups=groups, tensions=tensions,
                           K_G_parts=KG, t0=t0, options=options)


def tension_groups(model: Model, asm: Assembly, u: np.ndarray, N: np.ndarray,
                   free: np.ndarray) -> tuple[list, list, list]:
    """``(groups, tensions [N], K_G per unit tension on the free DOF)`` of the tension
    groups present, from the axial forces ``N`` at displacements ``u``. A group's tension
    is its wires' mean anchored tension (pretension for stitch wires); where the model
    gives none (a user deck without FORCE cards), the median axial force of its
    elements."""
    roles = model.element_roles
    groups, tensions, KG = [], [], []
    for g in GROUPS:
        sel = np.where(roles == g)[0]
        if not len(sel):
            continue
        t = float(np.mean([w.tension for w in model.wires if w.role == g]))
        if not t > 0:
            t = float(np.median(N[sel]))
        if not t > 0:
            continue  # an unloaded group has no geometric stiffness to rescale
        groups.append(g)
        tensions.append(t)
        KG.append(geometric_stiffness(asm, u, sel, N)[free][:, free] / t)
    return groups, tensions, KG


@dataclass(frozen=True)
class ReductionOptions:
    """What joins a Craig-Bampton basis beside the interface's constraint modes and the
    fixed-interface modes (:func:`reduce_matrices`; its callers may also give these fields
    as keywords).

    ``attachment``: global DOF with a residual attachment vector each (see
    :func:`craig_bampton`). ``interface_residual``: interface DOF (global numbering, among
    the interface) whose inertia on the interior gets a residual vector each.
    ``tension_scales``, ``scale_band`` [Hz]: the fixed-interface modes of the line at those
    tension scales below ``scale_band`` join the basis (see :func:`craig_bampton`). ``samples``:
    ``[(scale, K, M, dropper state)]`` of the line regulated at other tensions
    (:func:`solvers.regulated.regulated_samples`); ``droppers``: the assembly,
    :func:`~solvers.regulated.dropper_rows` and :func:`~solvers.regulated.dropper_state`
    at the reduction tension, which a body with samples needs."""

    attachment: np.ndarray | None = None
    interface_residual: np.ndarray | None = None
    tension_scales: Sequence[float] = ()
    scale_band: float | None = None
    samples: Sequence = ()
    droppers: tuple | None = None


@dataclass(frozen=True)
class _Partition:
    """Free rows split into the interface ``b`` and the ``interior`` (free-row indices),
    with the interior blocks, the factorised ``K_ii`` and the constraint modes ``psi``."""

    where: np.ndarray  # free row of each global DOF up to the largest free one (-1: none)
    b: np.ndarray
    interior: np.ndarray
    Kii: sp.csc_matrix
    Mii: sp.csc_matrix
    lu: object  # scipy SuperLU of Kii
    psi: np.ndarray  # (n_interior, n_b) = -K_ii^-1 K_ib


def reduce_matrices(Kf, Mf, free: np.ndarray, interface, f_max: float, *, node_ids,
                    xyz=None, node_mass=None, groups=(), tensions=(), K_G_parts=(),
                    t0: float | None = None, options: ReductionOptions | None = None,
                    **extras) -> ReducedBody:
    """Craig-Bampton of free-DOF matrices ``Kf``, ``Mf`` (sparse; row k is the global DOF
    ``free[k]`` = 6 * node position + component). ``K_G_parts``: geometric stiffness per
    unit tension of ``groups`` on the same rows (none for matrices from elsewhere).
    ``options`` (:class:`ReductionOptions`, or its fields as keywords in ``extras``):
    attachment and interface-residual vectors, tension scales (need ``K_G_parts``) and the
    regulated samples, whose modes replace the rescaled ones and whose reduced matrices are
    kept, the droppers apart. The interface-residual vectors are ``K_ii^-1 (M_ii Psi +
    M_ib)`` less their part in the kept modes: the first correction of their constraint
    modes with frequency (a chain's cuts: see :mod:`solvers.chain`)."""
    t0 = time.perf_counter() if t0 is None else t0
    opt = dataclasses.replace(options or ReductionOptions(), **extras)
    Kf, Mf = Kf.tocsc(), Mf.tocsc()
    part = _partition(Kf, Mf, free, interface)
    check_attachment_budget(free, interface, opt.attachment)
    lam, parts = _ranked(_interior_modes(part, f_max, opt, tensions, K_G_parts), part.Mii)
    n_modes = len(lam)
    loads, n_inertia = _residual_loads(part, Mf, free, opt)
    R = _residual_vectors(part, parts, loads)
    del loads
    lam = np.concatenate([lam, np.full(R.shape[1], np.nan)])
    T = _basis(len(free), part, parts, n_modes, R)
    del parts
    M_r = _project(T, Mf)
    K_r = _project(T, Kf)
    K_G = np.array([_project(T, k) for k in K_G_parts]) if len(K_G_parts) else \
        np.zeros((0,) + K_r.shape)
    tens = np.array(tensions, float)
    K_E = K_r - np.tensordot(tens, K_G, axes=1) if len(tens) else K_r
    sampled = _sampled(T, K_r, M_r, opt) if opt.samples else {}
    n_b = len(part.b)
    checks = _checks(M_r, n_b, lam, n_inertia, len(free), t0)
    log.info("Craig-Bampton: %d interface DOF + %d modes (of %d DOF) in %.2f s", n_b,
             T.shape[1] - n_b, len(free), checks["seconds"])
    return ReducedBody(np.asarray(node_ids), free, free[part.b], T, M_r, K_r, K_E, K_G, tens,
                       tuple(groups), np.sqrt(np.maximum(lam[~np.isnan(lam)], 0)) / (2 * np.pi),
                       checks, xyz, node_mass, **sampled)


def _partition(Kf: sp.csc_matrix, Mf: sp.csc_matrix, free: np.ndarray,
               interface) -> _Partition:
    """The interface rows (the free ones among ``interface``, global numbering) and the
    interior, ``K_ii`` factorised and the constraint modes."""
    where = np.full(int(free.max()) + 1 if len(free) else 0, -1)
    where[free] = np.arange(len(free))
    want = np.asarray(interface)
    want = want[want < len(where)]
    b = where[want]
    # constrained interface DOF (rigid supports) are fixed anyway: nothing to attach there
    b = np.unique(b[b >= 0])
    if not len(b):
        raise InputError("every interface DOF is constrained (or removed in planar mode)")
    interior = np.setdiff1d(np.arange(len(free)), b)
    Kii = Kf[interior][:, interior].tocsc()
    lu = sla.splu(Kii)
    return _Partition(where, b, interior, Kii, Mf[interior][:, interior].tocsc(), lu,
                      -lu.solve(Kf[interior][:, b].toarray()))


def _interior_modes(part: _Partition, f_max: float, opt: ReductionOptions, tensions,
                    K_G_parts) -> list:
    """The fixed-interface modes below ``f_max`` [Hz] part by part (tension sections:
    ``[(dofs, eigenvalues, shapes)]``), enriched with those of the regulated samples or
    of the rescaled line (``opt``)."""
    Kii, Mii, interior = part.Kii, part.Mii, part.interior
    # each part's shapes are zero elsewhere, so they are kept per part and written once into
    # the basis (a long line's basis is gigabytes: no full-size copies)
    parts = eigen_by_parts(Kii, Mii, -1.0, (2 * np.pi * f_max) ** 2)
    scales = [float(x) for x in opt.tension_scales if float(x) != 1.0]
    band = (2 * np.pi * (opt.scale_band or f_max)) ** 2
    if opt.samples:
        return _enrich(parts, Kii, Mii, [
            eigen_by_parts(Ks[interior][:, interior].tocsc(), Ms[interior][:, interior].tocsc(),
                           -1.0, band) for _, Ks, Ms, _ in opt.samples])
    if scales:
        if not len(K_G_parts):
            raise InputError("tension scales need the geometric stiffness per tension group "
                             "(from Nastran matrices: give the SOL 106 OP2 with --preload)")
        if min(scales) <= 0:
            raise InputError(f"tension scales must be positive, not {min(scales):g}")
        KG_ii = sum(t * k for t, k in zip(tensions, K_G_parts, strict=True))
        KG_ii = KG_ii[interior][:, interior].tocsc()
        return _enrich(parts, Kii, Mii, [eigen_by_parts((Kii + (x - 1) * KG_ii).tocsc(), Mii,
                                                        -1.0, band) for x in scales])
    return parts


def _ranked(parts: list, Mii: sp.csc_matrix) -> tuple[np.ndarray, list]:
    """The modes' eigenvalues in ascending order and the parts as ``[(dofs, basis column
    of each mode (its rank in frequency over all parts), mass-normalised shapes)]``."""
    lam = np.concatenate([vals for _, vals, _ in parts]) if parts else np.zeros(0)
    rank = np.empty(len(lam), dtype=int)
    rank[np.argsort(lam, kind="stable")] = np.arange(len(lam))
    lam = np.sort(lam, kind="stable")
    ends = np.cumsum([0] + [len(vals) for _, vals, _ in parts])
    parts = [(dofs, rank[a:b], vecs / np.sqrt(np.einsum("ik,ik->k", vecs,
                                                         Mii[dofs][:, dofs] @ vecs)))
             for (dofs, _, vecs), a, b in zip(parts, ends[:-1], ends[1:], strict=True)]
    return lam, parts


def _residual_loads(part: _Partition, Mf: sp.csc_matrix, free: np.ndarray,
                    opt: ReductionOptions) -> tuple[list, int]:
    """Interior load vectors whose residual static responses join the basis (unit loads
    at the attachment DOF, then the interface's inertia loads) and the number of the
    latter."""
    b, interior = part.b, part.interior
    loads = []
    a = _attachment_rows(part, free, opt)
    if len(a):
        E = np.zeros((len(interior), len(a)))
        E[a, np.arange(len(a))] = 1.0
        loads.append(E)
    n_inertia = 0
    if opt.interface_residual is not None and len(opt.interface_residual):
        # the interface's inertia loads on the interior, M_ii Psi + M_ib, for the chosen
        # interface DOF: their static responses are the first correction of the constraint
        # modes with frequency (Psi(w) = Psi + w^2 K_ii^-1 (M_ii Psi + M_ib) + ...)
        cols = np.where(np.isin(free[b], np.asarray(opt.interface_residual)))[0]
        if len(cols):
            loads.append(part.Mii @ part.psi[:, cols] + Mf[interior][:, b[cols]].toarray())
            n_inertia = len(cols)
    return loads, n_inertia


def _attachment_rows(part: _Partition, free: np.ndarray, opt: ReductionOptions) -> np.ndarray:
    """Interior rows of the attachment DOF (those free and not on the interface)."""
    if opt.attachment is None or not len(opt.attachment):
        return np.zeros(0, np.int64)
    att = np.asarray(opt.attachment)
    a = part.where[att[att < len(part.where)]]
    pos_in = np.full(len(free), -1)
    pos_in[part.interior] = np.arange(len(part.interior))
    a = pos_in[a[a >= 0]]
    return np.unique(a[a >= 0])


def attachment_budget_gb() -> float:
    """The memory budget [GB] of a body's attachment vectors: ``CATENARY_MAX_ATTACHMENT_GB``
    or :data:`DEFAULT_ATTACHMENT_GB`."""
    text = os.environ.get(ATTACHMENT_GB_VARIABLE)
    if text is None:
        return DEFAULT_ATTACHMENT_GB
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0:
        raise InputError(Problem(f"{ATTACHMENT_GB_VARIABLE}={text!r} is not a positive number "
                                 "of GB", field=ATTACHMENT_GB_VARIABLE))
    return value


def check_attachment_budget(free: np.ndarray, interface, attachment) -> None:
    """Refuse, before the eigensolve, attachment vectors (global DOF ``attachment``; those
    free and not in ``interface`` count) whose dense arrays exceed the budget: the unit
    loads and their copy, the responses, the mass products and the basis' columns, about
    six ``n_interior x n_att`` arrays (EN 50318 at 0.25 m with every contact-wire node:
    1.8 GB measured above the baseline, 1.8 GB estimated)."""
    if attachment is None or not len(attachment):
        return
    interface = np.intersect1d(np.asarray(interface), free)
    n_att = len(np.setdiff1d(np.intersect1d(np.asarray(attachment), free), interface))
    if not n_att:
        return
    n_interior = len(free) - len(interface)
    need = 6 * 8 * n_interior * n_att / 1e9
    budget = attachment_budget_gb()
    if need > budget:
        raise InputError(Problem(
            f"{n_att} attachment vectors over {n_interior} interior DOF need about "
            f"{need:.3g} GB, above the budget of {budget:g} GB: cut the line into a chain "
            f"(--max-coordinates), attach fewer points, or raise the budget "
            f"({ATTACHMENT_GB_VARIABLE}=...)", field="--attachment"))


def _residual_vectors(part: _Partition, parts: list, loads: list) -> np.ndarray:
    """The static responses ``K_ii^-1 loads`` less what the kept modes carry, a
    mass-orthonormal set (dependent vectors dropped) ``(n_interior, k)``.

    Projected twice ("twice is enough"): a static response is mostly its low modes, so
    what is left after one projection has lost digits, and the orthonormalisation of
    nearly dependent ones magnifies that (EN 50318 with every contact-wire node: 1.3e-4
    of mass coupling to the modes after one pass). The second orthonormalisation is the
    symmetric one, ``R G^-1/2``: its Gram matrix is the identity to rounding, whose
    eigenvectors are arbitrary, and ``G^-1/2`` keeps the first pass's coordinates (whose
    eigenvectors get a fixed sign: their largest entry positive), so a body's matrices do
    not turn with rounding."""
    if not loads:
        return np.zeros((len(part.interior), 0))
    R = _without_modes(part, parts, part.lu.solve(np.hstack(loads)))
    w, V = _gram(part, R)
    V = V * np.sign(V[np.abs(V).argmax(axis=0), np.arange(V.shape[1])])
    keep = w > 1e-10 * w.max()
    R = _without_modes(part, parts, R @ (V[:, keep] / np.sqrt(w[keep])))
    w, V = _gram(part, R)
    if not len(w) or w.min() >= 0.5:
        return R @ ((V / np.sqrt(w)) @ V.T)
    # some lost most of their length to the modes in the second projection: noise the
    # first pass kept, dropped as dependent (their coordinates then rotate)
    keep = w >= 0.5
    log.info("residual vectors: %d of %d dropped as dependent in the second projection",
             int((~keep).sum()), len(w))
    return R @ (V[:, keep] / np.sqrt(w[keep]))


def _without_modes(part: _Partition, parts: list, R: np.ndarray) -> np.ndarray:
    """``R`` less its mass projection on the kept modes (in place)."""
    MR = part.Mii @ R
    for dofs, _, vecs in parts:
        R[dofs] -= vecs @ (vecs.T @ MR[dofs])
    return R


def _gram(part: _Partition, R: np.ndarray):
    """Eigenpairs of the mass Gram matrix ``R^T M_ii R``."""
    G = R.T @ (part.Mii @ R)
    return np.linalg.eigh(0.5 * (G + G.T))


def _basis(n_free: int, part: _Partition, parts: list, n_modes: int,
           R: np.ndarray) -> np.ndarray:
    """``T`` ``(n_free, r)``: the interface coordinates (unit rows and the constraint
    modes), the modes in frequency order, then the residual vectors."""
    b, interior = part.b, part.interior
    n_b = len(b)
    T = np.zeros((n_free, n_b + n_modes + R.shape[1]))
    T[b, np.arange(n_b)] = 1.0
    T[np.ix_(interior, np.arange(n_b))] = part.psi
    for dofs, cols, vecs in parts:
        T[np.ix_(interior[dofs], n_b + cols)] = vecs
    T[np.ix_(interior, n_b + n_modes + np.arange(R.shape[1]))] = R
    return T


def _project(T: np.ndarray, A) -> np.ndarray:
    """``T^T A T`` of a symmetric ``A``, a block of columns at a time (no full-size product
    in memory): only the blocks on and above the diagonal are multiplied (half the work of
    the dense product), the rest mirrored."""
    n = T.shape[1]
    out = np.empty((n, n))
    for c in range(0, n, PROJECT_COLUMNS):
        e = min(c + PROJECT_COLUMNS, n)
        out[:e, c:e] = T[:, :e].T @ (A @ T[:, c:e])
    for c in range(0, n, PROJECT_COLUMNS):
        e = min(c + PROJECT_COLUMNS, n)
        out[e:, c:e] = out[c:e, e:].T
    return out


def _sampled(T: np.ndarray, K_r: np.ndarray, M_r: np.ndarray, opt: ReductionOptions) -> dict:
    """The regulated samples' fields of a :class:`ReducedBody`: their reduced K (less the
    droppers' tangent) and M on the basis ``T``, the reduction tension among them."""
    asm, rows, state = opt.droppers
    # the reduction tension itself (its matrices are projected already: None)
    at = sorted([(1.0, None, None, state)] + list(opt.samples), key=lambda x: x[0])
    drops = build_droppers(T, rows, asm, [st for *_, st in at])
    return dict(sample_scales=np.array([x for x, *_ in at]),
                K_samples=np.array([(K_r if A is None else _project(T, A))
                                    - drops.at_sample(i) for i, (_, A, _, _) in enumerate(at)]),
                M_samples=np.array([M_r if B is None else _project(T, B)
                                    for _, _, B, _ in at]), droppers=drops)


def _checks(M_r: np.ndarray, n_b: int, lam: np.ndarray, n_inertia: int, n_free: int,
            t0: float) -> dict:
    """The body's ``checks``: its sizes and how mass-orthonormal its modal part is."""
    n_q = M_r.shape[0] - n_b
    modal = M_r[n_b:, n_b:]
    off = modal - np.diag(np.diag(modal))
    n_att = int(np.isnan(lam).sum())
    return {"interface_dof": int(n_b), "modes": int(n_q - n_att),
            "attachment": n_att - min(n_inertia, n_att),
            "interface_residual": min(n_inertia, n_att), "size": int(n_b + n_q),
            "full_free_dof": int(n_free),
            "modal_mass_max_offdiagonal": float(np.abs(off).max()) if n_q > 1 else 0.0,
            "modal_mass_diagonal_error": float(np.abs(np.diag(modal) - 1).max())
            if n_q else 0.0, "seconds": time.perf_counter() - t0}


def _enrich(parts, Kii, Mii, others):
    """Join each part's modes with the same part's modes of the ``others`` (lists of
    (dofs, values, vectors) from :func:`eigen_by_parts` on other stiffnesses of the same
    pattern): mass-orthonormalise the union (dependent vectors dropped) and diagonalise
    ``Kii`` on it. Returns parts of Ritz pairs, ascending."""
    import scipy.linalg as la

    extra: dict = {}
    for found in others:
        for dofs, _, vecs in found:
            extra.setdefault(int(dofs[0]), []).append((dofs, vecs))
    out = []
    for dofs, vals, vecs in parts:
        more = [v for d, v in extra.pop(int(dofs[0]), []) if np.array_equal(d, dofs)]
        if not more:
            out.append((dofs, vals, vecs))
            continue
        V = np.hstack([vecs] + more)
        Mp = Mii[dofs][:, dofs]
        G = V.T @ (Mp @ V)
        w, Y = np.linalg.eigh(0.5 * (G + G.T))
        keep = w > 1e-10 * w.max()
        Q = V @ (Y[:, keep] / np.sqrt(w[keep]))
        A = Q.T @ (Kii[dofs][:, dofs] @ Q)
        lam, Z = la.eigh(0.5 * (A + A.T))
        X = Q @ Z
        # one more mass-orthonormalisation: the Gram step above loses digits to the
        # nearly dependent vectors (modal-mass off-diagonals 3e-7 -> round-off)
        R = la.cholesky(X.T @ (Mp @ X))
        out.append((dofs, lam, la.solve_triangular(R, X.T, trans="T").T))
    if extra:  # a part that exists only at another tension (not expected: same pattern)
        raise InputError("the rescaled line splits into other parts than the line itself")
    return out


def static_deflection_check(body: ReducedBody, K_full: sp.spmatrix, load_dofs) -> float:
    """Largest relative error of the reduced static deflection under unit loads at
    ``load_dofs`` (rows of the free-DOF system) against the full solution."""
    import scipy.linalg as la

    lu = sla.splu(K_full.tocsc())
    reduced = la.lu_factor(body.K)
    d = np.atleast_1d(np.asarray(load_dofs))
    worst = 0.0
    for a in range(0, len(d), PROJECT_COLUMNS):  # loads in blocks: one solve each
        dd = d[a:a + PROJECT_COLUMNS]
        F = np.zeros((K_full.shape[0], len(dd)))
        F[dd, np.arange(len(dd))] = 1.0
        full = lu.solve(F)[dd, np.arange(len(dd))]
        y = la.lu_solve(reduced, body.basis[dd].T)  # T^T f = the rows of T at the loads
        red = np.einsum("kr,rk->k", body.basis[dd], y)
        worst = max(worst, float(np.max(np.abs(red - full) / np.abs(full))))
    return worst
