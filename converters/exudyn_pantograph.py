"""The pantograph running on a reduced body or chain in Exudyn (issue #20).

The same run as :func:`solvers.interaction.simulate` on a :class:`solvers.body_engine.BodyLine`
(a body, or a chain joined; up to ``DENSE_LIMIT`` coordinates, whose every mode is
integrated), with Exudyn's own time integration (generalized-alpha) and Exudyn items:

* the body in its normal modes, ``q = Psi eta`` (``Psi`` mass-normalised, from the reduced
  eigenproblem, as our body engine has them): one ``NodeGenericODE2`` of an
  ``ObjectGenericODE2`` with ``M = I``, ``K = Lambda`` and ``D = a I + b Lambda`` (the
  line's Rayleigh damping), all diagonal and sparse (with Exudyn's sparse solver): 0.24 ms
  a step for 727 modes alone, where the same matrices dense took 18 ms (the reduced
  ``M``, ``K`` as they are would be dense);
* each pantograph as its lumped chain: a ``Node1D`` and ``ObjectMass1D`` per mass, an
  ``ObjectConnectorCoordinateSpringDamper`` per stiffness/damping (the last one to the roof,
  a ground coordinate) and the static plus aerodynamic force as a ``LoadCoordinate`` on the
  head; coordinates are deviations from the pantograph's static state, as in our engine;
* the contact and the slack droppers: one ``ObjectGenericODE2`` over the body's node and the
  heads, without matrices, whose ``forceUserFunction`` applies the penalty contact
  ``F = k_c max(g, 0)``, ``g = y_head - z_s(x) - phi(x)^T eta``, of every strip on every
  contact wire above it (the weights ``phi(x) = w(x)^T (O Psi)_e`` move with the contact
  point: the full engine's exact tensioned-beam shape functions on the element under it,
  ``k_c`` in series with the element's local compliance) and the slack droppers'
  correction ``min(N, 0) Phi_D`` with ``N = N0 + k_d Phi_D eta``.

Jacobian: the contact object's ``jacobianUserFunction`` gives the heads' own contact
stiffness only. Its coupling to the body (a dense rank-one block ``k_c phi phi^T`` that
would fill Exudyn's sparse factor with ``r^2`` entries every step) is left to Exudyn's
modified Newton iterations: at ``dt = 0.5 ms`` the body's dynamic compliance at the contact
times ``k_c`` is about 0.003 and a dropper's about 0.01 (EN 50318), so each iteration gains
two to three digits and the Jacobian of the (linear, diagonal) body is factored once.

Start: the static equilibrium of our engine (:func:`solvers.interaction.static_start`: the
line under the pantographs' static forces, slack droppers included), the pantographs at
their static state. Records (contact force, head height, contacts in touch, the wire's
uplift under the contact and at the steady arms) are taken at every step by a post-step
user function (Exudyn's pre-step function sees the step's end time with its start state),
into the same :class:`solvers.interaction.InteractionResult` our engines return,
so :func:`solvers.statistics.statistics` gives the EN 50318 quantities with the same filter
and analysis section.

Numerical damping: Exudyn's generalized-alpha with the spectral radius of our HHT
``alpha`` (``rho_inf = (1 + alpha) / (1 - alpha)``, 0.905 at the default -0.05).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from catenary_io.contact import InteractionResult, InteractionSettings, Pan
from catenary_io.errors import InputError, Problem, SolverError
from solvers.body_engine import DENSE_LIMIT, BodyEngine, BodyLine
from solvers.dynamics import Integrator
from solvers.interaction import (
    ContactGeometry,
    Histories,
    InteractionRun,
    analysis_section,
    run_extent,
    static_start,
)

log = logging.getLogger(__name__)
BLOCK_STEPS = 500  # contact slots located at once


def _exudyn():
    try:
        import exudyn as exu
        from exudyn import itemInterface as items
    except ImportError:
        raise InputError("Exudyn is not installed (pip install exudyn)") from None
    return exu, items


class _ContactForces:
    """The contact object's user functions over ``[eta (r), heads (n_p)]``."""

    def __init__(self, run: InteractionRun, H):
        self.engine, self.contacts, self.positions = run.engine, run.contacts, \
            run.extent.positions
        self.H = np.asarray(H, float)
        self.r, self.n_p = run.engine.n, len(H)
        self.N0 = np.asarray(run.line.N0, float)
        self.kd = np.asarray(run.line.k_dropper, float)
        self.dt = float(run.settings.dt)
        self._geo: dict = {}
        self._block = (-BLOCK_STEPS, ())

    def geometry(self, t: float):
        """``(P (c, r), zs, kc, owner)`` of the contacts over the wire at the step nearest
        ``t`` (the solver's step end and the recorder share it); the slots are located a
        block of steps at a time, as our engine does."""
        n = int(round(t / self.dt))
        if n not in self._geo:
            if not self._block[0] <= n < self._block[0] + BLOCK_STEPS:
                steps = n + np.arange(BLOCK_STEPS)
                self._block = (n, self.contacts.slots(self.positions(steps[:, None] * self.dt).T))
            valid, dof, w, zs, kc, owner = (a[n - self._block[0]] for a in self._block[1])
            P = np.einsum("ca,car->cr", w[valid], self.engine.phi[dof[valid]])
            if len(self._geo) > 2:
                self._geo.pop(min(self._geo))
            self._geo[n] = (P, zs[valid], kc[valid], owner[valid])
        return self._geo[n]

    def contact(self, t: float, q: np.ndarray):
        """Contact forces ``lam (c,)`` [N] and their geometry at ``t`` for coordinates ``q``."""
        P, zs, kc, owner = self.geometry(t)
        eta, y = q[:self.r], q[self.r:]
        gap = self.H[owner] + y[owner] - zs - P @ eta
        return kc * np.maximum(gap, 0.0), P, zs, kc, owner

    def force(self, mbs, t, item, q, q_t):  # Exudyn's forceUserFunction
        q = np.asarray(q)
        lam, P, _, _, owner = self.contact(t, q)
        f = np.zeros(self.r + self.n_p)
        f[:self.r] = lam @ P
        f[self.r:] = -np.bincount(owner, lam, minlength=self.n_p)
        if len(self.N0):
            N = self.N0 + self.kd * (self.engine.PhiD @ q[:self.r])
            f[:self.r] += np.minimum(N, 0.0) @ self.engine.PhiD
        return f

    def jacobian(self, mbs, t, item, q, q_t, f_ode2, f_ode2_t):  # jacobianUserFunction
        lam, _, _, kc, owner = self.contact(t, np.asarray(q))
        k_head = np.bincount(owner, np.where(lam > 0, kc, 0.0), minlength=self.n_p)
        rows = [[self.r + p, self.r + p, f_ode2 * k] for p, k in enumerate(k_head) if k > 0]
        return _sparse(self.r + self.n_p, rows)


def _sparse(n: int, triplets):
    exu, _ = _exudyn()
    c = exu.MatrixContainer()
    c.SetWithSparseMatrix(np.array(triplets, float).reshape(-1, 3), n, n, useDenseMatrix=False)
    return c


def _diagonal(values: np.ndarray):
    n = len(values)
    return _sparse(n, np.stack([np.arange(n), np.arange(n), values], axis=1))


def _add_body(mbs, items, engine: BodyEngine, eta0: np.ndarray, rayleigh) -> int:
    """The body in its modes: ``eta'' + (a + b Lambda) eta' + Lambda eta = f``; its node."""
    a, b = rayleigh
    lam = engine.lam
    zero = [0.0] * engine.n
    node = mbs.AddNode(items.NodeGenericODE2(
        referenceCoordinates=zero, initialCoordinates=list(eta0), initialCoordinates_t=zero,
        numberOfODE2Coordinates=engine.n))
    mbs.AddObject(items.ObjectGenericODE2(
        nodeNumbers=[node], massMatrix=_diagonal(np.ones(engine.n)),
        stiffnessMatrix=_diagonal(lam), dampingMatrix=_diagonal(a + b * lam),
        forceVector=zero))
    return node


def _add_pantograph(mbs, items, pan: Pan, total: float) -> list[int]:
    """The lumped chain to the roof (coordinates from the static state); its nodes, head
    first. ``total`` [N]: static plus aerodynamic force on the head."""
    p = pan.pantograph
    ground = mbs.AddNode(items.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    roof = mbs.AddMarker(items.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    nodes, markers = [], []
    for m in p.masses:
        n = mbs.AddNode(items.Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0],
                                     initialVelocities=[0.0]))
        mbs.AddObject(items.ObjectMass1D(mass=float(m), nodeNumber=n))
        nodes.append(n)
        markers.append(mbs.AddMarker(items.MarkerNodeCoordinate(nodeNumber=n, coordinate=0)))
    below = markers[1:] + [roof]  # element i joins mass i and i + 1, the last the roof
    for upper, lower, k, c in zip(markers, below, p.stiffness, p.damping, strict=True):
        mbs.AddObject(items.ObjectConnectorCoordinateSpringDamper(
            markerNumbers=[lower, upper], stiffness=float(k), damping=float(c)))
    mbs.AddLoad(items.LoadCoordinate(markerNumber=markers[0], load=float(total)))
    return nodes


def _settings(exu, s: InteractionSettings, n_steps: int):
    """Exudyn's generalized-alpha at our fixed step, no solution file, quiet."""
    sim = exu.SimulationSettings()
    ti = sim.timeIntegration
    ti.numberOfSteps = n_steps
    ti.endTime = n_steps * s.dt
    ti.automaticStepSize = False
    ti.adaptiveStep = False  # a step that fails stops the run (the records are per step)
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = (1 + s.alpha) / (1 - s.alpha)
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = 1e-8  # tighter changes the forces by < 1e-5 N
    # the body is diagonal: a sparse factor (Exudyn's default is its dense LU)
    sim.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    sim.solution.file.write = False
    sim.solution.file.writeInitialValues = False
    sim.show.statistics = False
    sim.show.computationTime = False
    return sim


class _Recorder:
    """The post-step user function: the records of each step's new state."""

    def __init__(self, forces: _ContactForces, nodes, T, spos, progress):
        self.forces, self.nodes, self.T, self.progress = forces, nodes, T, progress
        self.hist = Histories.allocate(forces.n_p, len(T), len(spos))
        self.phiS = forces.engine.phi[spos]
        self.done = -1
        self._index = None
        self.slack_steps = self.slack_most = 0  # steps with a slack dropper, most at once

    def state(self, mbs) -> np.ndarray:
        """``[eta, heads]`` from Exudyn's current ODE2 coordinates."""
        if self._index is None:
            first = [mbs.GetNodeODE2Index(n) for n in self.nodes]
            self._index = np.concatenate([np.arange(first[0], first[0] + self.forces.r),
                                          np.array(first[1:], int)])
        return np.asarray(mbs.systemData.GetODE2Coordinates())[self._index]

    def record(self, mbs, t: float, q: np.ndarray | None = None) -> None:
        """Records of step ``t / dt`` from Exudyn's state (or ``q = [eta, heads]``)."""
        n = int(round(t / (self.T[1] - self.T[0])))
        if n >= len(self.T) or n <= self.done:
            return
        q = self.state(mbs) if q is None else q
        f = self.forces
        lam, _, zs, kc, owner = f.contact(self.T[n], q)
        y = f.H + q[f.r:]
        on = lam > 0
        h = self.hist
        h.force[:, n] = np.bincount(owner, lam, minlength=f.n_p)
        h.head[:, n] = y
        h.contacts[:, n] = np.bincount(owner, on, minlength=f.n_p)
        up = np.bincount(owner, np.where(on, y[owner] - lam / kc - zs, 0.0), minlength=f.n_p)
        h.wire_uplift[:, n] = np.where(h.contacts[:, n] > 0,
                                       up / np.maximum(h.contacts[:, n], 1), np.nan)
        h.support_uplift[n] = self.phiS @ q[:f.r]
        if len(f.N0):
            slack = int(np.sum(f.N0 + f.kd * (f.engine.PhiD @ q[:f.r]) < 0))
            self.slack_steps += slack > 0
            self.slack_most = max(self.slack_most, slack)
        self.done = n
        if self.progress and n % 2000 == 0:
            self.progress(n / (len(self.T) - 1))

    def post_step(self, mbs, t):  # Exudyn's PostStepUserFunction: t is the step's end
        self.record(mbs, t)
        return True


def run_pantograph_exudyn(line: BodyLine | str | Path, pans: list[Pan],
                          settings: InteractionSettings, *, progress=None) -> InteractionResult:
    """Run ``pans`` along the reduced body or chain ``line`` (or the body file or chain
    folder it names, as ``catenary reduce`` writes them) in Exudyn (module docstring).

    Same inputs and result as :func:`solvers.interaction.simulate` (``settings.engine`` and
    ``f_cut`` do not apply: every mode of the body is integrated). ``progress(fraction)`` is
    called now and then. ``result.info``: ``wall_s`` and ``cpu_s`` of Exudyn's time
    integration [s], ``slack_steps`` (steps with a slack dropper) and the most droppers
    slack at once."""
    exu, items = _exudyn()
    line = _body_line(line)
    t_setup = time.perf_counter()
    run = _prepare(line, pans, settings)
    s, engine, n_steps = run.settings, run.engine, run.extent.n_steps
    eta0, H, _, _ = static_start(engine, run.contacts, run.extent.positions(0.0), run.totals,
                                 run.line)
    mbs = exu.SystemContainer().AddSystem()
    body = _add_body(mbs, items, engine, eta0, run.line.rayleigh)
    heads = [_add_pantograph(mbs, items, p, f)[0] for p, f in zip(pans, run.totals, strict=True)]
    forces = _ContactForces(run, H)
    mbs.AddObject(items.ObjectGenericODE2(nodeNumbers=[body, *heads],
                                          forceUserFunction=forces.force,
                                          jacobianUserFunction=forces.jacobian))
    rec = _Recorder(forces, [body, *heads], run.t, engine.to_z(run.line.support_dofs),
                    progress)
    rec.record(mbs, 0.0, np.concatenate([eta0, np.zeros(len(pans))]))
    mbs.SetPostStepUserFunction(rec.post_step)
    mbs.Assemble()
    setup = time.perf_counter() - t_setup
    wall, cpu, why = _solve(exu, mbs, s, n_steps)
    if why is not None or rec.done < n_steps:
        T = run.t
        raise SolverError(f"Exudyn's time integration stopped at step {rec.done + 1} of "
                          f"{n_steps} (t = {T[rec.done + 1 if rec.done < n_steps else -1]:.4f}"
                          f" s, leading pantograph at x = "
                          f"{run.extent.positions(T[rec.done])[0]:.2f} m){why or ''}")
    log.info("exudyn: %d steps of %d body modes in %.1f s (setup %.1f s)", n_steps, engine.n,
             wall, setup)
    return _result(run, rec, setup, (wall, cpu))


def _body_line(line: BodyLine | str | Path) -> BodyLine:
    """The body ``line`` (or the one the file or folder names), refused where Exudyn
    cannot run it."""
    if isinstance(line, str | Path):
        from converters.simulate import load_line

        line = load_line(str(line))
    if not isinstance(line, BodyLine):
        raise InputError("Exudyn runs the pantograph on a reduced body or chain (a body file, "
                         "a chain folder or a BodyLine): reduce the line first (catenary "
                         "reduce)")
    if line.n > DENSE_LIMIT:
        raise InputError(Problem(
            f"a chain of {line.n} coordinates: Exudyn integrates every mode of the body, "
            f"found by a dense eigensolve of at most {DENSE_LIMIT} coordinates; reduce the "
            "line to fewer or smaller bodies, or run our modal engine on it (catenary "
            "simulate --engine modal --f-cut HZ)", entity=line.name))
    return line


def _prepare(line: BodyLine, pans: list[Pan], s: InteractionSettings) -> InteractionRun:
    """The run of ``pans`` on ``line`` as our engine runs it, with the body's modes."""
    if not pans:
        raise InputError("no pantograph to run")
    line.check_run(s.dt, s.start, s.end, s.analysis)
    extent = run_extent(line, pans, s)
    analysis = analysis_section(line, s)
    integ = Integrator(s.dt, s.alpha)
    engine = BodyEngine(line, integ)
    totals = np.array([p.pantograph.static_force + p.pantograph.aero_force(s.speed_kmh)
                       for p in pans])
    return InteractionRun(s, integ, line, engine, pans, extent,
                          ContactGeometry(line, engine, pans, s), totals, analysis,
                          np.arange(extent.n_steps + 1) * s.dt)


def _solve(exu, mbs, s: InteractionSettings, n_steps: int):
    """Exudyn's time integration: ``(wall, cpu [s], None)``, or the reason as the third
    when it failed (Exudyn's own error, or '' when it only returned False)."""
    t0, c0 = time.perf_counter(), time.process_time()
    # Exudyn prints to the console (a warning of the user functions' allocations, which
    # are by design, and its failure banner): the library logs and raises instead
    printing = exu.config.printToConsole
    exu.config.printToConsole = False
    why = None
    try:
        with threadpool_limits(limits=1):  # small products: threads only lose time
            if not mbs.SolveDynamic(_settings(exu, s, n_steps)):
                why = ""
    except Exception as exc:  # noqa: BLE001 (Exudyn's own errors: ours names the step)
        why = f": {exc}"
    finally:
        exu.config.printToConsole = printing
    return time.perf_counter() - t0, time.process_time() - c0, why


def _result(run: InteractionRun, rec: _Recorder, setup: float,
            times: tuple[float, float]) -> InteractionResult:
    s, line, n = run.settings, run.line, len(run.t)
    info = {"engine": "exudyn", "dof": int(run.engine.n), "steps": n - 1, "dt": s.dt,
            "alpha": s.alpha, "spectral_radius": (1 + s.alpha) / (1 - s.alpha),
            "setup_s": setup, "wall_s": times[0], "cpu_s": times[1],
            "simulated_s": float(run.t[-1]),
            "modes": int(run.engine.n), "f_cut": None, "rayleigh": list(line.rayleigh),
            "slack_steps": rec.slack_steps, "slack_droppers_most": rec.slack_most}
    return InteractionResult(s, "exudyn", run.t, rec.hist.traces(run, n), line.support_x.copy(),
                             line.support_names, rec.hist.support_uplift, run.analysis, info,
                             True)
