"""Initial equilibrium (form-finding): unstressed lengths that reproduce the target.

The surveyed or designed geometry is the *assembled* equilibrium, so the model must be
stress-free at lengths that, once gravity and the tensions act, bring every wire back
onto it. Unknowns ``p``: the unstressed length of every dropper and the vertical offset
of every elastic messenger support (its unloaded position). Targets: the contact-wire
height at every dropper and the messenger height at every elastic support (rigid
supports hold their height by themselves). The wires' own initial strain follows from
their tension (``T / EA``); stitch wires carry their pretension that way.

Newton's method on ``p`` with exact sensitivities: at an equilibrium ``R(u, p) = 0``,
``du/dp = -K_T^-1 dR/dp``, so the Jacobian of the target heights is one factorisation
and one block solve per iteration (a dedicated Newton method on dropper lengths, as in
the literature on catenary initial equilibrium).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as sla

from catenary_io.errors import ConvergenceError, InputError
from catenary_io.model import Model, element_tension
from catenary_io.results import FormFindingReport, StaticResult
from solvers.assembly import Assembly, internal_force, prepare, with_state
from solvers.statics import NonlinearSettings, solve_static

log = logging.getLogger(__name__)
REGULATION_PASSES = 30  # at most this many form-findings per regulated line (regulated)
# m: the messenger comes to rest this close to where it was hung. 1 mm left 0.4 % of noise
# in the lowest frequencies of Re200 at 0.55 T; 0.1 mm agrees with 0.01 mm to 1e-4
REGULATION_TOL = 1e-4


@dataclass(frozen=True)
class FormFindingResult:
    model: Model  # the model with the found unstressed lengths and support offsets
    static: StaticResult  # its equilibrium
    report: FormFindingReport


def _targets(model: Model):
    """Target DOF (z of contact-wire dropper points and elastic supports) and heights."""
    pts = model.points
    roles = np.array([model.wires[w].role for w in pts.wire], dtype=object)
    cw = (roles == "contact_wire") & (pts.role == "dropper")
    spring_nodes = model.springs.node[model.springs.stiffness[:, 2] > 0]
    sup = (roles == "messenger_wire") & (pts.role == "support") & np.isin(pts.node, spring_nodes)
    sel = cw | sup
    return sel, pts.node[sel], pts.xyz[sel, 2]


def has_targets(model: Model) -> bool:
    """Whether ``model`` is to be form-found: it has target heights (contact-wire survey
    points at droppers, messenger points at elastic supports) and no unstressed lengths
    of its own (lengths a deck or model file gives are taken as they are)."""
    return model.unstressed_length is None and bool(np.any(_targets(model)[0]))


def equilibrium(model: Model, static: StaticResult | None = None,
                settings: NonlinearSettings | None = None) -> tuple[Model, StaticResult]:
    """``(model, static)``: the line's static equilibrium, decided in one place for every
    stage that needs it: form-found when :func:`has_targets`, else solved at the lengths it
    has; ``static`` given already is taken as it is."""
    if static is not None:
        return model, static
    if has_targets(model):
        ff = form_find(model, settings=settings)
        return ff.model, ff.static
    return model, solve_static(model, settings)


def form_find(model: Model, *, tol: float = 1e-5, max_iter: int = 20,
              settings: NonlinearSettings | None = None) -> FormFindingResult:
    """Find dropper lengths (and elastic-support offsets) that reproduce the target.

    ``tol`` [m]: the largest allowed height deviation at a target. Raises
    :class:`ConvergenceError` with the deviation history when it is not reached.
    """
    settings = settings or NonlinearSettings()
    droppers = np.where(model.element_roles == "dropper")[0]
    springs = np.where(model.springs.stiffness[:, 2] > 0)[0]
    sel, target_nodes, target_z = _targets(model)
    asm = prepare(model)
    L0 = asm.unstressed.copy()
    offsets = model.springs.offset.copy()
    tdof = 6 * model.nodes.index(target_nodes) + 2
    free = asm.dof.free
    where_free = np.full(asm.n, -1)
    where_free[free] = np.arange(len(free))
    tfree = where_free[tdof]
    if np.any(tfree < 0):
        raise ConvergenceError("a target height is on a constrained DOF")

    def current(L0, offsets, u0):
        a = with_state(asm, L0, offsets)
        return a, solve_static(model, settings, assembly=a, u0=u0)

    a, r = current(L0, offsets, None)
    history = []
    initial = None
    for it in range(max_iter + 1):
        u = r.final.reshape(-1)
        z = model.nodes.xyz[model.nodes.index(target_nodes), 2] + u[tdof]
        err = target_z - z
        dev = float(np.max(np.abs(err))) if len(err) else 0.0
        history.append(dev)
        initial = dev if initial is None else initial
        log.info("form-finding iteration %d: max deviation %.3f mm", it, dev * 1e3)
        if dev < tol:
            break
        if it == max_iter:
            raise ConvergenceError(
                f"form-finding did not reach {tol * 1e3:g} mm in {max_iter} iterations; max "
                f"deviation per iteration (mm): {', '.join(f'{d * 1e3:.3f}' for d in history)}",
                history=history, partial=r)
        J = _sensitivities(model, a, u, L0, droppers, springs, where_free, tfree)
        dp = np.linalg.lstsq(J, err, rcond=None)[0]
        L0 = L0.copy()
        L0[droppers] += dp[: len(droppers)]
        offsets = offsets.copy()
        offsets[springs, 2] += dp[len(droppers):]
        if np.any(L0[droppers] <= 0):
            raise ConvergenceError("form-finding asked for a dropper of non-positive length: "
                                   "the target geometry cannot hang from these wires",
                                   history=history, partial=r)
        a, r = current(L0, offsets, u)
    m = model.replace(unstressed_length=L0,
                      springs=dataclasses.replace(model.springs, offset=offsets))
    report = _report(m, a, r, droppers, sel, history, initial)
    return FormFindingResult(m, r, report)


def _sensitivities(model: Model, a: Assembly, u: np.ndarray, L0: np.ndarray,
                   droppers: np.ndarray, springs: np.ndarray, where_free: np.ndarray,
                   tfree: np.ndarray) -> np.ndarray:
    """``d(target z) / dp`` ``(n_targets, n_p)`` at the equilibrium ``u`` of the assembly
    ``a``: ``-K_T^-1 dR/dp`` at the targets' free rows ``tfree``, one column per unknown
    (the droppers' unstressed lengths ``L0[droppers]``, then the elastic supports'
    vertical offsets); ``where_free``: each DOF's free row (-1: constrained)."""
    N, _, K = internal_force(a, u, L0)
    x = a.X + u.reshape(-1, 6)[:, :3]
    ends = a.ends[droppers]
    d = x[ends[:, 1]] - x[ends[:, 0]]
    l = np.linalg.norm(d, axis=1)
    e = d / l[:, None]
    k_given = a.dropper_stiffness[droppers]
    dN = np.where(np.isnan(k_given), -a.axial_rigidity[droppers] * l / L0[droppers] ** 2,
                  -k_given)
    dN = np.where(N[droppers] > 0, dN, 0.0)
    free = a.dof.free
    B = np.zeros((len(free), len(droppers) + len(springs)))
    cols = np.arange(len(droppers))
    for k in range(3):
        ia, ib = where_free[6 * ends[:, 0] + k], where_free[6 * ends[:, 1] + k]
        ok_a, ok_b = ia >= 0, ib >= 0
        B[ia[ok_a], cols[ok_a]] += -dN[ok_a] * e[ok_a, k]
        B[ib[ok_b], cols[ok_b]] += dN[ok_b] * e[ok_b, k]
    spos = model.nodes.index(model.springs.node[springs])
    sdof = where_free[6 * spos + 2]
    B[sdof, len(droppers) + np.arange(len(springs))] = -model.springs.stiffness[springs, 2]
    lu = sla.splu(K[free][:, free].tocsc())
    return -lu.solve(B)[tfree]


def _report(model, asm, static, droppers, sel, history, initial) -> FormFindingReport:
    u = static.final
    pos = model.nodes.index(model.points.node)
    z = model.nodes.xyz[pos, 2] + u[pos, 2]
    dz = z - model.points.xyz[:, 2]
    N = static.axial_force[-1]
    x = asm.X + u[:, :3]
    ends = asm.ends[droppers]
    incl = x[ends[:, 0], 0] - x[ends[:, 1], 0]
    wires = {}
    ew = model.elements.wire
    design = element_tension(model)
    for i, w in enumerate(model.wires):
        if w.role in ("dropper",):
            continue
        mine = ew == i
        Nw = N[mine]
        c = model.conductors[w.conductor]
        wires[w.name] = {"tension_N": w.tension, "min_N": float(Nw.min()),
                         "max_N": float(Nw.max()), "T_over_A_MPa": w.tension / c.area / 1e6,
                         "max_dev": float(np.max(np.abs(Nw - design[mine])) / w.tension)}
    names = tuple(model.wires[model.elements.wire[d]].name for d in droppers)
    return FormFindingReport(
        max_deviation=float(np.max(np.abs(dz[sel]))) if sel.any() else 0.0,
        rms_deviation=float(np.sqrt(np.mean(dz[sel] ** 2))) if sel.any() else 0.0,
        initial_max_deviation=float(initial or 0.0),
        untargeted_max_deviation=float(np.max(np.abs(dz[~sel]))) if (~sel).any() else 0.0,
        dropper_force=N[droppers], dropper_length=asm.unstressed[droppers],
        dropper_inclination=incl, dropper_names=names, wire_stress=wires,
        iterations=tuple(history))


def regulated(model: Model, scale: float, **kwargs) -> FormFindingResult:
    """The line regulated for ``scale`` times its tensions, as it would be installed for
    them: every wire's tension (the anchors' balance-weight forces and the stitch wires'
    pretension) scaled, the messengers' and stitch wires' sag below their chords scaled by
    ``1 / scale`` (a string's sag under the same loads, so the droppers hang vertically
    again), and the droppers and elastic-support offsets found again so the contact wire
    keeps its target heights. What a full run of the line "at 0.5 T" means here; keeping
    the dropper clamps where they were at ``T`` would tilt the droppers by tens of cm as
    the messenger's length changes. ``kwargs`` go to :func:`form_find`."""
    if not scale > 0:
        raise ValueError(f"tension scale must be positive, not {scale!r}")
    wires = tuple(dataclasses.replace(w, tension=w.tension * scale) for w in model.wires)
    forces = dataclasses.replace(model.forces, vector=model.forces.vector * scale)
    xyz = _resagged(model, scale)
    _check_droppers(model, xyz, scale)
    moved = np.flatnonzero(np.any(xyz != model.nodes.xyz, axis=1))
    pts = model.points
    at = np.isin(pts.node, model.nodes.ids[moved])
    where = model.nodes.index(pts.node[at])
    history: list[float] = []
    for n_pass in range(1, REGULATION_PASSES + 1):
        pxyz = pts.xyz.copy()
        pxyz[at] = xyz[where]
        out = model.replace(wires=wires, forces=forces, unstressed_length=None,
                            nodes=dataclasses.replace(model.nodes, xyz=xyz),
                            points=dataclasses.replace(pts, xyz=pxyz))
        ff = form_find(out, **kwargs)
        # the string's sag is only near the loaded one (the dropper loads change with the
        # contact wire's tension where it has presag): hang the messenger where it came to
        # rest and find the droppers again, so its length fits and the droppers stay vertical
        dz = ff.static.final[moved, 2]
        change = float(np.abs(dz).max()) if len(moved) else 0.0
        log.info("regulated at %.3g T, pass %d: messenger %.1f mm from where it was hung",
                 scale, n_pass, change * 1e3)
        history.append(change)
        if change < REGULATION_TOL:
            return ff
        # the passes converge linearly, by a factor rho each (near 0.9 at low tension):
        # step to the limit of the geometric series (Aitken) once rho shows
        rho = history[-1] / history[-2] if len(history) > 2 else 0.0
        xyz = xyz.copy()
        xyz[moved, 2] += dz / (1.0 - rho) if 0.3 < rho < 0.98 else dz
    raise ConvergenceError(
        f"regulating the line at {scale:.3g} T: the messenger did not come to rest within "
        f"{REGULATION_TOL * 1e3:g} mm of where it was hung in {REGULATION_PASSES} "
        f"form-findings (mm per pass: {', '.join(f'{h * 1e3:.3f}' for h in history)})",
        history=history, partial=ff.static)


def _resagged(model: Model, scale: float) -> np.ndarray:
    """Node positions with each messenger's and stitch wire's height below the chord
    between its held points (supports, anchors, tension ends, the wire's ends) divided
    by ``scale``; messengers first, as the stitch wires hang from them."""
    xyz = model.nodes.xyz.copy()
    ends = model.nodes.index(model.elements.nodes)
    pts = model.points
    held_roles = ("support", "anchor", "tension")
    for role in ("messenger_wire", "stitch_wire"):
        for w, wire in enumerate(model.wires):
            if wire.role != role:
                continue
            nodes = np.unique(ends[model.elements.wire == w])
            nodes = nodes[np.argsort(xyz[nodes, 0], kind="stable")]
            held = model.nodes.index(pts.node[(pts.wire == w) & np.isin(pts.role, held_roles)])
            held = np.union1d(held, nodes[[0, -1]])
            held = held[np.argsort(xyz[held, 0], kind="stable")]
            x = xyz[nodes, 0]
            old = model.nodes.xyz[held, 2]
            chord_old = np.interp(x, model.nodes.xyz[held, 0], old)
            chord_new = np.interp(x, xyz[held, 0], xyz[held, 2])
            xyz[nodes, 2] = chord_new + (model.nodes.xyz[nodes, 2] - chord_old) / scale
    return xyz


def _check_droppers(model: Model, xyz: np.ndarray, scale: float) -> None:
    """Every dropper must still hang down from the resagged messenger (or stitch wire)."""
    drop = np.flatnonzero(model.element_roles == "dropper")
    if not len(drop):
        return
    ends = model.nodes.index(model.elements.nodes[drop])
    up = np.sign(model.nodes.xyz[ends[:, 0], 2] - model.nodes.xyz[ends[:, 1], 2])
    height = up * (xyz[ends[:, 0], 2] - xyz[ends[:, 1], 2])
    k = int(np.argmin(height))
    if height[k] <= 0:
        raise InputError(
            f"the line cannot be regulated at {scale:.3g} T: its messenger would sag "
            f"{-height[k] * 1e3:.0f} mm below the contact wire at dropper "
            f"{model.elements.ids[drop[k]]} (x = {xyz[ends[k]].mean(axis=0)[0]:.2f} m)")
