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
with the contact geometry and influence tables of each block prepared at once.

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

import numpy as np

from catenary_io.contact import InteractionResult, InteractionSettings, Pan, PanTrace
from catenary_io.errors import ConvergenceError, InputError, SolverError
from catenary_io.pantograph import Pantograph
from solvers.dynamics import FullEngine, Integrator, LinearLine, ModalEngine
from solvers.pantograph import matrices

log = logging.getLogger(__name__)
KMH = 1 / 3.6


def span_bounds(line: LinearLine) -> np.ndarray:
    """Span boundaries along the track: the contact wires' ends and the supports [m]."""
    lo = min(w.x[0] for w in line.wires)
    hi = max(w.x[-1] for w in line.wires)
    inner = line.spans()
    inner = inner[(inner > lo + 1e-6) & (inner < hi - 1e-6)]
    return np.concatenate([[lo], inner, [hi]])


def analysis_section(line: LinearLine, s: InteractionSettings) -> tuple[float, float]:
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


class _Contacts:
    """The contact points of all pantographs at one time: who touches which wire where."""

    def __init__(self, line, engine, pans, s):
        self.line, self.engine, self.pans = line, engine, pans
        self.k = s.contact_stiffness
        self.strips = [p.pantograph.strip_points() for p in pans]

    def at(self, xs):
        """``(ops, kc, zs, pan)`` of the contacts at pantograph positions ``xs``: the used
        slots of :meth:`slots` at one time, with the engine's observation of each."""
        valid, dof, w, zs, kc, owner = (a[0] for a in self.slots(np.asarray(xs, float)[:, None]))
        ops = [self.engine.contact_op(d, wt) for d, wt in zip(dof[valid], w[valid], strict=True)]
        return ops, kc[valid], zs[valid], owner[valid]

    def slots(self, X):
        """Every contact slot (pantograph, strip, contact wire; the order of :meth:`at`)
        at the pantograph positions ``X (n_p, k)``: ``valid``, element DOF ``dof``
        (constrained ones: 0 with weight 0), weights ``w``, static height ``zs``,
        stiffness ``kc``, ``owner``; arrays ``(k, slots, ...)``."""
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
        valid, dof, w, zs, kc, owner = (np.stack(c, axis=1) if i < 5 else
                                        np.broadcast_to(np.array(c), (X.shape[1], len(c)))
                                        for i, c in enumerate(zip(*cols, strict=True)))
        return valid, dof, w, zs, kc, np.ascontiguousarray(owner)


def _pan_system(p: Pantograph, integ: Integrator):
    M, C, K = matrices(p)
    al = integ.alpha
    keff = integ.a0 * M + (1 + al) * (integ.a1 * C + K)
    inv = np.linalg.inv(keff)
    return M, C, K, inv


def _static_start(engine, contacts, xs, totals, line):
    """Equilibrium of the line under the pantographs' static forces (active sets)."""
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
            return z, H, lam, mu
        active, slack = new_active, new_slack
    raise ConvergenceError("static contact at the start: the active sets of contacts and "
                           "slack droppers did not settle in 50 iterations")


def make_engine(line, s: InteractionSettings):
    """The engine ``s.engine`` names for ``line``. On a reduced body or chain
    (:class:`solvers.body_engine.BodyLine`) 'full' integrates every mode of the body and
    'modal' those below ``s.f_cut`` plus the others' residual flexibility."""
    integ = Integrator(s.dt, s.alpha)
    if hasattr(line, "check_run"):
        from solvers.body_engine import BodyEngine

        return BodyEngine(line, integ, s.f_cut if s.engine == "modal" else None)
    return FullEngine(line, integ) if s.engine == "full" else ModalEngine(line, integ, s.f_cut)


def simulate(line: LinearLine, pans: list[Pan], settings: InteractionSettings, *,
             engine=None, progress=None) -> InteractionResult:
    """Run ``pans`` along ``line``. ``engine``: a prepared engine to reuse (same dt/alpha).

    The time loop runs on one core: its many small BLAS calls only lose time to threads
    (a sweep runs its speeds in parallel instead)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _simulate(line, pans, settings, engine, progress)


def _simulate(line, pans, settings, engine, progress) -> InteractionResult:
    s = settings
    if not pans:
        raise InputError("no pantograph to run")
    integ = Integrator(s.dt, s.alpha)
    t_setup = time.perf_counter()
    if hasattr(line, "check_run"):  # a reduced body or chain: what it cannot represent
        line.check_run(s.dt, s.start, s.end, s.analysis)
    if engine is None:
        engine = make_engine(line, s)
    setup = time.perf_counter() - t_setup
    v = s.speed_kmh * KMH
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
    analysis = analysis_section(line, s)
    n_steps = int(math.ceil(travel / v / s.dt))
    contacts = _Contacts(line, engine, pans, s)
    totals = np.array([p.pantograph.static_force + p.pantograph.aero_force(s.speed_kmh)
                       for p in pans])

    def positions(t):
        return lead0 + v * t - behind

    z, H, lam, mu = _static_start(engine, contacts, positions(0.0), totals, line)
    ops, kc, zs, owner = contacts.at(positions(0.0))
    f_prev = engine.inject(ops, lam, mu)
    pan_sys = [_pan_system(p.pantograph, integ) for p in pans]

    n_p = len(pans)
    T = np.arange(n_steps + 1) * s.dt
    X = positions(T[:, None]).T  # (n_p, n_t)
    F = np.zeros((n_p, n_steps + 1))
    Y = np.zeros((n_p, n_steps + 1))
    NC = np.zeros((n_p, n_steps + 1), np.int8)
    W = np.full((n_p, n_steps + 1), np.nan)
    F[:, 0] = [lam[owner == p].sum() for p in range(n_p)]
    Y[:, 0] = H
    NC[:, 0] = [int(np.sum((owner == p) & (lam > 0))) for p in range(n_p)]
    spos = engine.to_z(line.support_dofs)
    U = np.zeros((n_steps + 1, len(spos)))
    U[0] = engine.values(z, spos)

    t0 = time.perf_counter()
    n_done, failed = _compiled_steps(engine, integ, line, contacts, positions, T, s, pan_sys,
                                     totals, H, z, f_prev, F, Y, NC, W, U, spos, progress)
    wall = time.perf_counter() - t0
    if failed:
        raise _failure(failed, T, positions, s, engine, X, F, Y, NC, W, U, pans, totals, line,
                       analysis, setup, wall,
                       f"the active sets of the contacts and {len(line.N0)} droppers did "
                       f"not settle in {s.max_active_set_iterations} iterations")
    return _result(s, engine, T, X, F, Y, NC, W, U, pans, totals, line, analysis, n_done,
                   setup, wall, True)


def _failure(n, T, positions, s, engine, X, F, Y, NC, W, U, pans, totals, line, analysis,
             setup, wall, why) -> ConvergenceError:
    """The error for contacts that did not settle at step ``n``; it keeps the result up to
    the step before as ``partial``."""
    x = positions(T[n])[0]
    log.error("step %d (t = %.4f s, x = %.2f m): %s", n, T[n], x, why)
    err = ConvergenceError(f"contact at step {n} (t = {T[n]:.4f} s, leading pantograph at "
                           f"x = {x:.2f} m): {why}; the result up to step {n - 1} is kept")
    err.partial = _result(s, engine, T, X, F, Y, NC, W, U, pans, totals, line, analysis, n - 1,
                          setup, wall, False)
    return err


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


def _compiled_steps(engine, integ, line, contacts, positions, T, s, pan_sys, totals, H, z,
                    f_prev, F, Y, NC, W, U, spos, progress):
    """The time loop, compiled (:mod:`solvers.time_loop`), in blocks of steps (progress is
    reported between blocks). Returns ``(steps done, failed step or 0)``."""
    from solvers.time_loop import DPBTRS, run_full, run_modal

    n_steps = len(T) - 1
    n_p = len(pan_sys)
    m = max(len(ps[0]) for ps in pan_sys)
    pad = np.zeros((4, n_p, m, m))
    for p, ps in enumerate(pan_sys):
        k = len(ps[0])
        for j in range(4):
            pad[j, p, :k, :k] = ps[j]
    Mp, Cp, Kp, Pinv = pad
    consts = np.array([integ.dt, integ.beta, integ.gamma, integ.a0, integ.a1, integ.alpha,
                       *line.rayleigh])
    state = [np.ascontiguousarray(a, float) for a in (z, np.zeros_like(z), np.zeros_like(z),
                                                        f_prev)]
    q, qv, qa = np.zeros((3, n_p, m))
    Lprev = np.asarray(totals, float).copy()
    slack = np.zeros(len(line.N0), np.bool_)
    pans = (Mp, Cp, Kp, Pinv, np.asarray(totals, float), np.asarray(H, float))
    tail = (*state, q, qv, qa, Lprev, slack, F, Y, NC, W, U)
    modal = engine.kind != "full"  # the modal loop: the line's modes, or a body's
    if modal:
        head = (engine.lam, engine.keff, engine.phi, engine.PhiD, engine.Gdd)
        obs = np.ascontiguousarray(engine.phi[spos])
    else:
        MK, Dt = engine.MK, engine.Dt
        head = (DPBTRS, MK.indptr, MK.indices, MK.data, engine.cbT, engine.lapack_ints.copy(),
                Dt.indptr, Dt.indices, Dt.data, engine.ZDT, np.asarray(engine.Gdd))
        obs = np.asarray(spos, np.int64)
    v = s.speed_kmh * KMH
    per_block = max(1, int(BLOCK_METRES / (v * s.dt)))
    first = 1
    while first <= n_steps:
        last = min(n_steps, first + per_block - 1)
        valid, dof, w, zs, kc, owner = contacts.slots(positions(T[first:last + 1, None]).T)
        if not modal:
            dof = engine.to_z(dof)
        used = dof[valid]  # (contacts, 4)
        uniq, inverse = (np.unique(used, return_inverse=True) if used.size
                         else (np.zeros(1, int), np.zeros(0, int)))
        row = np.zeros(dof.shape, int)
        row[valid] = inverse.reshape(used.shape)
        slots = (valid, np.ascontiguousarray(dof), np.ascontiguousarray(w), row, zs, kc,
                 owner)
        if modal:
            R, G = engine.contact_tables(uniq, _row_pairs(valid, row))
            failed = run_modal(first, last + 1, first, consts, *head, line.N0,
                               line.k_dropper, *slots, R, G, *pans, *tail, obs,
                               s.max_active_set_iterations)
        else:
            R, G, CT = engine.contact_tables(uniq)
            failed = run_full(first, last + 1, first, consts, *head, line.N0, line.k_dropper,
                              *slots, R, G, CT, *pans, *tail, obs,
                              s.max_active_set_iterations)
        if failed == -2:
            raise SolverError("the banded solve of the time integrator failed (LAPACK "
                              "dpbtrs)")
        if failed >= 0:
            return failed - 1, failed
        log.info("interaction %s km/h: %3.0f %% (t = %.2f s, x = %.1f m)", s.speed_kmh,
                 100 * last / n_steps, T[last], positions(T[last])[0])
        if progress:
            progress(last / n_steps)
        first = last + 1
    return n_steps, 0


def _result(s, engine, T, X, F, Y, NC, W, U, pans, totals, line, analysis, n_done, setup, wall,
            complete):
    k = n_done + 1
    traces = [PanTrace(p.name, p.behind, X[i, :k].copy(), F[i, :k].copy(), Y[i, :k].copy(),
                       NC[i, :k].copy(), float(totals[i]), W[i, :k].copy())
              for i, p in enumerate(pans)]
    info = {"engine": engine.kind, "dof": int(engine.n), "steps": int(n_done),
            "dt": s.dt, "alpha": s.alpha, "setup_s": setup, "wall_s": wall,
            "simulated_s": float(T[n_done]),
            "modes": int(engine.n) if engine.kind != "full" else None,
            "f_cut": engine.f_cut if engine.kind != "full" else None,
            "rayleigh": list(line.rayleigh)}
    return InteractionResult(s, engine.kind, T[:k].copy(), traces, line.support_x.copy(),
                             line.support_names, U[:k].copy(), analysis, info, complete)


