"""Pantograph-catenary interaction in the time domain.

One or more lumped-mass pantographs run at constant speed under the line linearised
about its static equilibrium (:mod:`solvers.dynamics`). Each contact strip of each
pantograph touches every contact wire above it (two at an overlap) through a unilateral
penalty spring: ``F = k_c max(g, 0)`` with the penetration ``g = y_head - z_wire(x, t)``
and ``z_wire`` the wire's static height plus its dynamic deflection, both through the
element's cubic Hermite interpolation at the moving contact point.

Time integration: HHT-alpha (Hilber, Hughes and Taylor 1977; ``alpha = 0`` is Newmark's
average acceleration) on catenary and pantographs together. The effective matrix is
constant, so it is factored once; each step solves a predictor and then the small
nonlinear complementarity of the contacts and slack droppers exactly, by an active-set
iteration on their influence coefficients (no iteration on the full system). The loop is
compiled (:mod:`solvers.time_loop`, one per engine) and runs block by block of steps,
with the contact geometry and influence tables of each block prepared at once. The loop
reaches the line and its engine only through the contract of :mod:`solvers.engine`
(:class:`~solvers.engine.InteractionLine`, :class:`~solvers.engine.InteractionEngine`):
it never asks which engine it runs.

Start: the line in static equilibrium under the pantographs' static contact force (a
static contact solve, so no start-up impact); pantograph coordinates are deviations from
their static state (the roof spring's rest position is taken where the static force
balances). Forces are recorded at every step; statistics are computed over an analysis
section after a low-pass filter (:mod:`solvers.statistics`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from catenary_io.contact import InteractionResult, InteractionSettings, Pan, PanTrace
from catenary_io.errors import ConvergenceError, InputError, SolverError
from catenary_io.pantograph import Pantograph
from solvers.dynamics import Integrator
from solvers.engine import (
    BlockContacts,
    ContactSlots,
    ContactTables,
    InteractionEngine,
    InteractionLine,
    LoopState,
    StaticContact,
)
from solvers.pantograph import matrices

log = logging.getLogger(__name__)
KMH = 1 / 3.6


def span_bounds(line: InteractionLine) -> np.ndarray:
    """Span boundaries along the track: the contact wires' ends and the supports [m]."""
    lo = min(w.x[0] for w in line.wires)
    hi = max(w.x[-1] for w in line.wires)
    inner = line.spans()
    inner = inner[(inner > lo + 1e-6) & (inner < hi - 1e-6)]
    return np.concatenate([[lo], inner, [hi]])


def analysis_section(line: InteractionLine, s: InteractionSettings) -> tuple[float, float]:
    """The statistics' section [m]: ``s.analysis``, else the line less ``s.run_in``
    spans at the start and ``s.run_out`` at the end."""
    if s.analysis is not None:
        a, b = map(float, s.analysis)
        if not b > a:
            raise InputError(f"analysis section {a}:{b} m is empty")
        return a, b
    bounds = span_bounds(line)
    n = len(bounds) - 1
    if s.run_in + s.run_out >= n:
        raise InputError(f"the line has {n} spans: too few to leave out {s.run_in} run-in "
                         f"and {s.run_out} run-out spans")
    return float(bounds[s.run_in]), float(bounds[n - s.run_out])



@dataclass(frozen=True)
class RunExtent:
    """Where a run goes: the leading pantograph starts at ``lead0`` [m] and runs at
    ``speed`` [m/s] for ``n_steps`` steps; ``behind (n_p,)`` [m]: each pantograph's
    distance behind the leading one."""

    lead0: float
    speed: float
    behind: np.ndarray
    n_steps: int

    def positions(self, t):
        """Each pantograph's position [m] at the time ``t`` [s]: ``(n_p,)`` for a number,
        ``(n_t, n_p)`` for ``t (n_t, 1)``."""
        return self.lead0 + self.speed * t - self.behind


def run_extent(line: InteractionLine, pans: list[Pan], s: InteractionSettings) -> RunExtent:
    """The extent of running ``pans`` along ``line`` with ``s``: from ``s.start`` (default:
    the contact wires' start) until the rear pantograph reaches ``s.end`` (default: their
    end), every strip on a contact wire all the time."""
    behind = np.array([p.behind for p in pans], float)
    if np.any(behind < 0):
        raise InputError("a pantograph's distance behind the leading one must not be negative")
    bounds = span_bounds(line)
    x_lo, x_hi = bounds[0], bounds[-1]
    lead0 = (s.start if s.start is not None else x_lo) + behind.max()
    rear_end = s.end if s.end is not None else x_hi - behind.max()
    strip = max(abs(o) for p in pans for o, _ in p.pantograph.strip_points())
    lead0 = max(lead0, x_lo + behind.max() + strip)
    rear_end = min(rear_end, x_hi - strip - behind.max())
    travel = rear_end - (lead0 - behind.max())
    if not travel > 0:
        raise InputError(f"the line ({x_lo:.1f} to {x_hi:.1f} m) is too short for pantographs "
                         f"{behind.max():.1f} m apart")
    v = s.speed_kmh * KMH
    return RunExtent(lead0, v, behind, int(math.ceil(travel / v / s.dt)))


class ContactGeometry:
    """The contact points of all pantographs: who touches which wire where, at one time
    (:meth:`at`) or at many (:meth:`slots`). ``line``/``engine``: the line and its engine
    (:mod:`solvers.engine`); ``pans``: the pantographs; ``settings``: the contact
    stiffness."""

    def __init__(self, line: InteractionLine, engine: InteractionEngine, pans: list[Pan],
                 settings: InteractionSettings):
        self.line, self.engine, self.pans = line, engine, pans
        self.k = settings.contact_stiffness
        self.strips = [p.pantograph.strip_points() for p in pans]

    def at(self, xs):
        """``(ops, kc, zs, pan)`` of the contacts at pantograph positions ``xs (n_p,)``
        [m]: the used slots of :meth:`slots` at one time, with the engine's observation
        of each (:meth:`solvers.engine.InteractionEngine.contact_op`)."""
        one = ContactSlots(*(a[0] for a in self.slots(np.asarray(xs, float)[:, None])))
        valid = one.valid
        ops = [self.engine.contact_op(d, wt)
               for d, wt in zip(one.dof[valid], one.w[valid], strict=True)]
        return ops, one.kc[valid], one.zs[valid], one.owner[valid]

    def slots(self, X) -> ContactSlots:
        """Every contact slot (pantograph, strip, contact wire; the order of :meth:`at`)
        at the pantograph positions ``X (n_p, k)`` [m], arrays ``(k, slots, ...)``; held
        DOF come as DOF 0 with weight 0."""
        cols = []
        for p in range(X.shape[0]):
            for offset, share in self.strips[p]:
                xc = X[p] + offset
                for wire in self.line.wires:
                    ok = (wire.x[0] <= xc) & (xc <= wire.x[-1])
                    _, wts, d, z, local = wire.locate_many(np.clip(xc, wire.x[0], wire.x[-1]))
                    held = d < 0
                    cols.append((ok, np.where(held, 0, d), np.where(held, 0.0, wts), z,
                                 1.0 / (1.0 / (self.k * share) + local), p))
        valid, dof, w, zs, kc, owner = zip(*cols, strict=True)
        owner = np.ascontiguousarray(np.broadcast_to(np.array(owner), (X.shape[1], len(cols))))
        return ContactSlots(*(np.stack(c, axis=1) for c in (valid, dof, w, zs, kc)), owner)


def _pan_system(p: Pantograph, integ: Integrator):
    M, C, K = matrices(p)
    al = integ.alpha
    keff = integ.a0 * M + (1 + al) * (integ.a1 * C + K)
    inv = np.linalg.inv(keff)
    return M, C, K, inv


def static_start(engine: InteractionEngine, contacts: ContactGeometry, xs: np.ndarray,
                 totals: np.ndarray, line: InteractionLine) -> StaticContact:
    """The line in equilibrium under the pantographs' static forces ``totals (n_p,)`` [N]
    at their positions ``xs (n_p,)`` [m]: contacts and slack droppers by active sets."""
    ops, kc, zs, owner = contacts.at(xs)
    n_p = len(xs)
    nd = len(line.N0)
    cols = [engine.static_solve(engine.inject([op], [1.0], np.zeros(0))) for op in ops]
    dcols = {}
    active = np.ones(len(ops), bool)
    slack: list[int] = []
    for _ in range(50):
        A = np.where(active)[0]
        for d in slack:
            if d not in dcols:
                e = np.zeros(nd)
                e[d] = 1.0
                dcols[d] = engine.static_solve(engine.inject([], [], e))
        ys = [cols[i] for i in A] + [dcols[d] for d in slack]
        elong = [engine.Dt @ y for y in ys] if slack else []
        na, ns = len(A), len(slack)
        size = na + ns + n_p
        S = np.zeros((size, size))
        r = np.zeros(size)
        for i, ci in enumerate(A):
            for j, y in enumerate(ys):
                S[i, j] = engine.observe(y, ops[ci])
            S[i, i] += 1 / kc[ci]
            S[i, na + ns + owner[ci]] = -1.0  # - H_p
            r[i] = -zs[ci]
        for i, d in enumerate(slack):
            row = na + i
            for j in range(len(ys)):
                S[row, j] = elong[j][d]
            S[row, row] -= 1 / line.k_dropper[d]
            r[row] = -line.N0[d] / line.k_dropper[d]
        for p in range(n_p):
            row = na + ns + p
            mine = [i for i, ci in enumerate(A) if owner[ci] == p]
            if not mine:
                raise InputError(f"pantograph {p + 1} has no contact wire above it at "
                                 f"x = {xs[p]:.3f} m")
            S[row, mine] = 1.0
            r[row] = totals[p]
        sol = np.linalg.solve(S, r)
        lam = np.zeros(len(ops))
        lam[A] = sol[:na]
        mu = np.zeros(nd)
        mu[slack] = sol[na:na + ns]
        H = sol[na + ns:]
        z = sum((y * c for y, c in zip(ys, sol[:na + ns], strict=True)),
                np.zeros(engine.n))
        gaps = np.array([H[owner[i]] - zs[i] - engine.observe(z, ops[i])
                         for i in range(len(ops))])
        N = line.N0 + line.k_dropper * (engine.Dt @ z)
        new_active = gaps > 0
        new_slack = sorted(np.where(N < 0)[0].tolist())
        if np.array_equal(new_active, active) and new_slack == slack:
            return StaticContact(z, H, lam, mu)
        active, slack = new_active, new_slack
    raise ConvergenceError("static contact at the start: the active sets of contacts and "
                           "slack droppers did not settle in 50 iterations")


def make_engine(line: InteractionLine, s: InteractionSettings) -> InteractionEngine:
    """The engine ``s.engine`` names for ``line``. On a reduced body or chain
    (:class:`solvers.body_engine.BodyLine`) 'full' integrates every mode of the body and
    'modal' those below ``s.f_cut`` plus the others' residual flexibility."""
    return line.make_engine(Integrator(s.dt, s.alpha), s.engine, s.f_cut)


def simulate(line: InteractionLine, pans: list[Pan], settings: InteractionSettings, *,
             engine: InteractionEngine | None = None, progress=None) -> InteractionResult:
    """Run ``pans`` along ``line``. ``engine``: a prepared engine to reuse (same dt/alpha).

    The time loop runs on one core: its many small BLAS calls only lose time to threads
    (a sweep runs its speeds in parallel instead)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _simulate(line, pans, settings, engine, progress)


@dataclass(frozen=True)
class InteractionRun:
    """One run as its loop, its failure and its result read it: the settings, the HHT
    constants, the line and its engine, the pantographs, where they run, their contact
    geometry, static plus aerodynamic forces, the statistics' section and the times."""

    settings: InteractionSettings
    integrator: Integrator
    line: InteractionLine
    engine: InteractionEngine
    pans: list[Pan]
    extent: RunExtent
    contacts: ContactGeometry
    totals: np.ndarray  # (n_p,) static plus aerodynamic force [N]
    analysis: tuple[float, float]
    t: np.ndarray  # (n_t,) [s]


@dataclass
class Histories:
    """The records of every step, allocated once and filled in place by the time loop:
    ``(n_p, n_t)`` per pantograph, ``support_uplift (n_t, n_s)`` [m] the contact wire's
    dynamic uplift at the steady arms."""

    force: np.ndarray  # [N]
    head: np.ndarray  # [m]
    contacts: np.ndarray  # int8
    wire_uplift: np.ndarray  # [m], NaN without contact
    support_uplift: np.ndarray

    @classmethod
    def allocate(cls, n_p: int, n_t: int, n_s: int) -> Histories:
        return cls(np.zeros((n_p, n_t)), np.zeros((n_p, n_t)), np.zeros((n_p, n_t), np.int8),
                   np.full((n_p, n_t), np.nan), np.zeros((n_t, n_s)))

    def traces(self, run: InteractionRun, k: int) -> list[PanTrace]:
        """The pantographs' traces of the first ``k`` steps (copies)."""
        X = run.extent.positions(run.t[:, None]).T  # (n_p, n_t)
        return [PanTrace(p.name, p.behind, X[i, :k].copy(), self.force[i, :k].copy(),
                         self.head[i, :k].copy(), self.contacts[i, :k].copy(),
                         float(run.totals[i]), self.wire_uplift[i, :k].copy())
                for i, p in enumerate(run.pans)]


def _simulate(line, pans, settings, engine, progress) -> InteractionResult:
    s = settings
    if not pans:
        raise InputError("no pantograph to run")
    integ = Integrator(s.dt, s.alpha)
    t_setup = time.perf_counter()
    line.check_run(s.dt, s.start, s.end, s.analysis)
    if engine is None:
        engine = make_engine(line, s)
    setup = time.perf_counter() - t_setup
    extent = run_extent(line, pans, s)
    totals = np.array([p.pantograph.static_force + p.pantograph.aero_force(s.speed_kmh)
                       for p in pans])
    run = InteractionRun(s, integ, line, engine, pans, extent,
                         ContactGeometry(line, engine, pans, s), totals,
                         analysis_section(line, s), np.arange(extent.n_steps + 1) * s.dt)
    hist, loop = _start(run)
    t0 = time.perf_counter()
    n_done, failed = _compiled_steps(run, loop, progress)
    wall = time.perf_counter() - t0
    if failed:
        raise _failure(run, hist, failed, (setup, wall),
                       f"the active sets of the contacts and {len(line.N0)} droppers did "
                       f"not settle in {s.max_active_set_iterations} iterations")
    return _result(run, hist, n_done, (setup, wall), True)


def _start(run: InteractionRun) -> tuple[Histories, LoopState]:
    """The records of step 0 and the compiled loop's state, from the static start."""
    engine, line, n_p = run.engine, run.line, len(run.pans)
    x0 = run.extent.positions(0.0)
    z, H, lam, mu = static_start(engine, run.contacts, x0, run.totals, line)
    ops, _, _, owner = run.contacts.at(x0)
    f_prev = engine.inject(ops, lam, mu)
    spos = engine.to_z(line.support_dofs)
    hist = Histories.allocate(n_p, len(run.t), len(spos))
    hist.force[:, 0] = [lam[owner == p].sum() for p in range(n_p)]
    hist.head[:, 0] = H
    hist.contacts[:, 0] = [int(np.sum((owner == p) & (lam > 0))) for p in range(n_p)]
    hist.support_uplift[0] = engine.values(z, spos)
    return hist, _loop_state(run, z, f_prev, H, hist, spos)


def _loop_state(run: InteractionRun, z, f_prev, H, hist: Histories, spos) -> LoopState:
    """The compiled loop's arrays (:class:`solvers.engine.LoopState`) at the start:
    the line at ``z`` with the previous force ``f_prev``, the heads at ``H``."""
    integ, line = run.integrator, run.line
    pan_sys = [_pan_system(p.pantograph, integ) for p in run.pans]
    n_p = len(pan_sys)
    m = max(len(ps[0]) for ps in pan_sys)
    pad = np.zeros((4, n_p, m, m))
    for p, ps in enumerate(pan_sys):
        k = len(ps[0])
        for j in range(4):
            pad[j, p, :k, :k] = ps[j]
    consts = np.array([integ.dt, integ.beta, integ.gamma, integ.a0, integ.a1, integ.alpha,
                       *line.rayleigh])
    state = [np.ascontiguousarray(a, float) for a in (z, np.zeros_like(z), np.zeros_like(z),
                                                        f_prev)]
    q, qv, qa = np.zeros((3, n_p, m))
    totals = np.asarray(run.totals, float)
    slack = np.zeros(len(line.N0), np.bool_)
    return LoopState(consts, (*pad, totals, np.asarray(H, float)),
                     (*state, q, qv, qa, totals.copy(), slack),
                     (hist.force, hist.head, hist.contacts, hist.wire_uplift,
                      hist.support_uplift),
                     run.engine.compiled_operators(spos), run.settings.max_active_set_iterations)


def _row_pairs(valid, row) -> np.ndarray:
    """The unique table-row pairs ``(p, 2)`` of DOF of contacts at the same step."""
    k = max(int(row.max()) + 1, 1)
    keys = [np.zeros(1, int)]
    for i in range(valid.shape[1]):
        for j in range(i, valid.shape[1]):
            both = valid[:, i] & valid[:, j]
            if both.any():
                keys.append((row[both, i][:, :, None] * k + row[both, j][:, None, :]).ravel())
    keys = np.unique(np.concatenate(keys))
    return np.stack([keys // k, keys % k], axis=1)


BLOCK_METRES = 50.0  # travel per block of the compiled loop (its tables' extent)


def _block(run: InteractionRun, first: int,
           last: int) -> tuple[BlockContacts, ContactTables]:
    """The contact slots of steps ``first .. last`` in the engine's order and the block's
    influence tables at their unique DOF."""
    geo = run.contacts.slots(run.extent.positions(run.t[first:last + 1, None]).T)
    dof = run.engine.to_z(geo.dof)
    used = dof[geo.valid]  # (contacts, 4)
    uniq, inverse = (np.unique(used, return_inverse=True) if used.size
                     else (np.zeros(1, int), np.zeros(0, int)))
    row = np.zeros(dof.shape, int)
    row[geo.valid] = inverse.reshape(used.shape)
    block = BlockContacts(geo.valid, np.ascontiguousarray(dof), np.ascontiguousarray(geo.w),
                          row, geo.zs, geo.kc, geo.owner)
    return block, run.engine.contact_tables(uniq, _row_pairs(geo.valid, row))


def _compiled_steps(run: InteractionRun, loop: LoopState, progress) -> tuple[int, int]:
    """The time loop, compiled (the engine's :meth:`run_block`), in blocks of steps
    (progress is reported between blocks). Returns ``(steps done, failed step or 0)``."""
    s, n_steps = run.settings, run.extent.n_steps
    per_block = max(1, int(BLOCK_METRES / (run.extent.speed * s.dt)))
    first = 1
    while first <= n_steps:
        last = min(n_steps, first + per_block - 1)
        failed = run.engine.run_block(loop, first, last + 1, *_block(run, first, last))
        if failed == -2:
            raise SolverError("the banded solve of the time integrator failed (LAPACK "
                              "dpbtrs)")
        if failed >= 0:
            return failed - 1, failed
        log.info("interaction %s km/h: %3.0f %% (t = %.2f s, x = %.1f m)", s.speed_kmh,
                 100 * last / n_steps, run.t[last], run.extent.positions(run.t[last])[0])
        if progress:
            progress(last / n_steps)
        first = last + 1
    return n_steps, 0


def _failure(run: InteractionRun, hist: Histories, n: int, times: tuple[float, float],
             why: str) -> ConvergenceError:
    """The error for contacts that did not settle at step ``n``; it keeps the result up to
    the step before as ``partial``. ``times``: set-up and loop wall time [s]."""
    t = run.t[n]
    x = run.extent.positions(t)[0]
    log.error("step %d (t = %.4f s, x = %.2f m): %s", n, t, x, why)
    err = ConvergenceError(f"contact at step {n} (t = {t:.4f} s, leading pantograph at "
                           f"x = {x:.2f} m): {why}; the result up to step {n - 1} is kept")
    err.partial = _result(run, hist, n - 1, times, False)
    return err


def _result(run: InteractionRun, hist: Histories, n_done: int, times: tuple[float, float],
            complete: bool) -> InteractionResult:
    """The result of the first ``n_done`` steps; ``times``: set-up and loop wall time [s]."""
    s, engine, line = run.settings, run.engine, run.line
    k = n_done + 1
    info = {"engine": engine.kind, "dof": int(engine.n), "steps": int(n_done),
            "dt": s.dt, "alpha": s.alpha, "setup_s": times[0], "wall_s": times[1],
            "simulated_s": float(run.t[n_done]), "modes": engine.modes, "f_cut": engine.f_cut,
            "rayleigh": list(line.rayleigh)}
    return InteractionResult(s, engine.kind, run.t[:k].copy(), hist.traces(run, k),
                             line.support_x.copy(), line.support_names,
                             hist.support_uplift[:k].copy(), run.analysis, info, complete)
