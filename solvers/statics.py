"""Nonlinear statics with Nastran NLPARM meaning.

Gravity, anchor tensions and the initial strains (wire pretension, stitch wires, dropper
lengths) are applied together, in ONE load case, scaled by a load factor that runs from
``1/NINC`` to 1 (proportional loading keeps a cable's shape nearly constant, since sag
~ w L^2 / (8 T) does not change when w and T scale together). In each increment Newton's
method solves ``R(u) = f_int(u) - lambda F = 0``; an increment that fails is retried with
a work-based line search (Crisfield) before it is bisected.

Convergence (``conv`` letters as Nastran's CONV): U ``|du| / |u| < epsu``,
P ``|R| / |lambda F| < epsp``, W ``|du . R| / |u . lambda F| < epsw``. A diverging or
unconverged increment is bisected up to ``maxbis`` times; when that fails the error says
which increment, iteration and residuals, and keeps what converged.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse.linalg as sla

from catenary_io.errors import ConvergenceError, InputError
from catenary_io.model import Model
from catenary_io.results import Increment, StaticResult
from solvers import threads
from solvers.assembly import Assembly, internal_force, prepare

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class NonlinearSettings:
    """NLPARM fields (same names). Defaults are tighter than Nastran's: Newton converges
    quadratically here and the checks need sub-millimetre answers."""

    ninc: int = 1
    maxiter: int = 50
    conv: str = "PW"
    epsu: float = 1e-6
    epsp: float = 1e-7
    epsw: float = 1e-11
    maxdiv: int = 5
    maxbis: int = 6
    intout: bool = False
    line_search: bool = False  # True: from the first iteration; False: on failure only

    def with_changes(self, **changes) -> NonlinearSettings:
        unknown = set(changes) - set(self.__dataclass_fields__)
        if unknown:
            raise InputError(f"unknown NLPARM setting(s): {', '.join(sorted(unknown))}")
        return replace(self, **changes)


def _solve(K, r):
    return sla.spsolve(K.tocsc(), r)


def _line_search(asm: Assembly, u, du, R, F, L0, tol: float = 0.5, steps: int = 6) -> float:
    """Work-based line search (Crisfield): a step length ``alpha`` that brings the work
    of the residual along ``du``, ``s(alpha) = du . R(u + alpha du)``, down to
    ``tol * |s(0)|``, by regula falsi on [0, 1]. The full step is kept when it already
    satisfies that, or when it falls short (s(1) still negative)."""
    free = asm.dof.free
    s0 = float(du @ R)

    def work(alpha):
        trial = u.copy()
        trial[free] += alpha * du
        _, f, _ = internal_force(asm, trial, L0, tangent=False)
        return float(du @ (f - F)[free])

    s1 = work(1.0)
    if s0 >= 0 or abs(s1) <= tol * abs(s0) or s1 < 0:
        return 1.0
    a_lo, s_lo, a_hi, s_hi = 0.0, s0, 1.0, s1
    alpha = 1.0
    for _ in range(steps):
        alpha = a_lo - s_lo * (a_hi - a_lo) / (s_hi - s_lo)
        s_a = work(alpha)
        if abs(s_a) <= tol * abs(s0):
            break
        if s_a > 0:
            a_hi, s_hi = alpha, s_a
        else:
            a_lo, s_lo = alpha, s_a
    return max(alpha, 0.05)


def _newton(asm: Assembly, u: np.ndarray, lam: float, s: NonlinearSettings):
    """Newton iterations at load factor ``lam`` from ``u``. Returns (u, Increment, N)."""
    free = asm.dof.free
    F = lam * (asm.F_gravity + asm.F_tension)
    L0 = asm.unstressed_at(lam)
    Fn = max(np.linalg.norm(F[free]), 1e-30)
    res_hist, du_hist = [], []
    diverging = 0
    N, f, K = internal_force(asm, u, L0)
    R = (f - F)[free]
    for it in range(1, s.maxiter + 1):
        try:
            du = _solve(K[free][:, free], -R)
        except RuntimeError as exc:  # singular matrix
            log.debug("singular tangent: %s", exc)
            return u, Increment(lam, it, False, tuple(res_hist), tuple(du_hist)), N
        if not np.all(np.isfinite(du)):
            return u, Increment(lam, it, False, tuple(res_hist), tuple(du_hist)), N
        alpha = _line_search(asm, u, du, R, F, L0) if s.line_search else 1.0
        trial = u.copy()
        trial[free] += alpha * du
        u = trial
        N, f, K = internal_force(asm, u, L0)
        R = (f - F)[free]
        err_p = np.linalg.norm(R) / Fn
        un = max(np.linalg.norm(u[free]), 1e-12)
        err_u = alpha * np.linalg.norm(du) / un
        err_w = abs(alpha * du @ R) / max(abs(u[free] @ F[free]), 1e-30)
        res_hist.append(float(err_p))
        du_hist.append(float(err_u))
        if len(res_hist) > 1 and res_hist[-1] > res_hist[-2]:
            diverging += 1
        ok = (("U" not in s.conv or err_u < s.epsu) and ("P" not in s.conv or err_p < s.epsp)
              and ("W" not in s.conv or err_w < s.epsw))
        if ok:
            return u, Increment(lam, it, True, tuple(res_hist), tuple(du_hist)), N
        if diverging >= s.maxdiv:
            break
    return u, Increment(lam, len(res_hist), False, tuple(res_hist), tuple(du_hist)), N


@threads.limited()
def solve_static(model: Model, settings: NonlinearSettings | None = None, *,
                 assembly: Assembly | None = None, u0: np.ndarray | None = None,
                 planar: bool | None = None) -> StaticResult:
    """Nonlinear static equilibrium under gravity + tensions + initial strains.

    Returns a :class:`StaticResult` with every increment stored when ``intout`` is set,
    else the final state. Raises :class:`ConvergenceError` (with the history and the last
    converged state as ``partial``) when an increment cannot be converged.
    """
    s = settings or NonlinearSettings()
    asm = assembly or prepare(model, planar=planar)
    u = np.zeros(asm.n) if u0 is None else np.asarray(u0, float).copy()
    lam, step = 0.0, 1.0 / s.ninc
    history: list[Increment] = []
    stored_u, stored_lam, stored_N = [], [], []
    bisections = 0
    t0 = time.perf_counter()
    while lam < 1.0 - 1e-12:
        target = min(1.0, lam + step)
        u_new, inc, N = _newton(asm, u, target, s)
        if not inc.converged and not s.line_search:
            # plain Newton is fastest for taut wires; a work-based line search rescues
            # the increments where it overshoots, before any bisection
            u_new, inc, N = _newton(asm, u, target, replace(s, line_search=True))
        if inc.converged:
            history.append(replace(inc, bisections=bisections))
            u, lam = u_new, target
            log.info("increment %d: load factor %.4f converged in %d iterations "
                     "(load error %.1e)", len(history), lam, inc.iterations, inc.residual[-1])
            if s.intout or lam >= 1.0 - 1e-12:
                stored_u.append(u.copy())
                stored_lam.append(lam)
                stored_N.append(N)
            continue
        history.append(inc)
        if bisections >= s.maxbis:
            partial = _result(model, stored_u or [u], stored_lam or [lam],
                              stored_N or [np.zeros(len(model.elements))], history)
            raise ConvergenceError(
                f"nonlinear static did not converge: increment {len(history)} (load factor "
                f"{target:.4f}) after {inc.iterations} iterations and {bisections} bisections; "
                f"load errors {', '.join(f'{r:.2e}' for r in inc.residual[-5:])}; last "
                f"converged load factor {lam:.4f}", history=history, partial=partial)
        bisections += 1
        step /= 2
        log.info("increment at load factor %.4f did not converge: bisecting (step %.4g)",
                 target, step)
    log.info("nonlinear static: %d increments, %d Newton iterations, %.2f s", len(history),
             sum(h.iterations for h in history), time.perf_counter() - t0)
    return _result(model, stored_u, stored_lam, stored_N, history)


def _result(model, us, lams, Ns, history) -> StaticResult:
    n = len(model.nodes)
    N = np.array(Ns, dtype=float)
    return StaticResult(
        node_ids=model.nodes.ids.copy(),
        displacements=np.array([u.reshape(n, 6) for u in us]),
        load_factors=np.array(lams, dtype=float),
        element_ids=model.elements.ids.copy(),
        axial_force=N, axial_stress=N / model.element_property("area")[None, :],
        history=tuple(history), title="nonlinear static")


@threads.limited()
def solve_linear_static(model: Model, *, include_prestress: bool = True,
                        planar: bool | None = None) -> StaticResult:
    """Linear static about the reference geometry.

    With ``include_prestress`` the geometric stiffness of the wire tensions at the
    reference geometry is included (linear prestressed statics). Nastran's STATSUB preload
    subcase is not this: it is a plain linear static whose element forces then form the
    differential stiffness of the modes. Without it a tensioned wire has no transverse
    stiffness but its tiny EI, so the answer would be a kilometre-scale sag: that request
    is refused.
    """
    has_tension = any(w.tension > 0 for w in model.wires)
    if has_tension and not include_prestress:
        raise InputError("a linear static analysis of tensioned wires without their "
                         "geometric stiffness is meaningless (a taut wire has almost no "
                         "bending stiffness: sags of kilometres); use the nonlinear static "
                         "solver or include the prestress")
    asm = prepare(model, planar=planar)
    free = asm.dof.free
    u = np.zeros(asm.n)
    N, f, K = internal_force(asm, u, asm.unstressed)
    F = asm.F_gravity + asm.F_tension - f
    u[free] = _solve(K[free][:, free], F[free])
    if not np.all(np.isfinite(u)) or np.max(np.abs(u[free])) > 1e3:
        raise InputError("linear static gave no finite, plausible answer (singular or "
                         "unstable model)")
    N2, _, _ = internal_force(asm, u, asm.unstressed, tangent=False)
    return _result(model, [u], [1.0], [N2], [Increment(1.0, 1, True, ())])


def max_rotation(result: StaticResult) -> float:
    """Largest nodal rotation [rad] of the final state (a check of the small-rotation
    bending assumption; below ~0.1 rad it holds)."""
    return float(np.max(np.abs(result.final[:, 3:]))) if result.final.size else math.nan
