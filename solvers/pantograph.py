"""Lumped-mass pantographs: transfer functions, test-bench simulation, identification.

Equations (masses from the head, 1, to the frame next to the roof, N; y up):

    M y'' + C y' + K y = f_static + f_aero - e_1 F_c

with K, C the chain matrices (``k_i`` between masses i and i+1, ``k_N`` to the roof). The
bench drives a bar with a prescribed displacement ``z_b`` pressed on the head; ``F_c`` is
the contact force (compressive positive), with the contact

* rigid: ``y_1 = z_b`` (bilateral constraint);
* bilateral spring-damper: ``F_c = k_c (y_1 - z_b) + c_c (y_1' - z_b')``;
* unilateral spring-damper: the same, but never negative (the head can lift off).

Transfer function: ``H(f) = F_c / z_b`` (complex amplitudes of the harmonic parts), the
force per unit bar displacement [N/m]; apparent mass ``H / (-omega^2)`` [kg]. With
``D = K - omega^2 M + i omega C``: rigid ``H = -(D_11 - D_1r D_rr^-1 D_r1)``; elastic
``H = k*(k* G_11 - 1)`` with ``G = (D + k* e_1 e_1^T)^-1``, ``k* = k_c + i omega c_c``.
D is tridiagonal, so both are computed by the impedance recursion up the chain: with
``z_i = k_i + i omega c_i``, ``S_N = -omega^2 m_N + z_N`` and
``S_i = -omega^2 m_i + z_i S_(i+1) / (z_i + S_(i+1))`` (the stiffness seen looking down from
mass i), rigid ``H = -S_1`` and elastic ``H = -gamma S_1``, ``gamma = k* / (S_1 + k*)``. The
head-driven shape ``u_1 = 1``, ``u_(i+1) = u_i z_i / (z_i + S_(i+1))`` gives the exact
derivatives ``dH/dp = -gamma^2 u^T (dD/dp) u`` used by the identification, a bounded
least-squares fit with an evaluation and time budget (:func:`fit`).

The bench (after the seed study): uplift ramped between 1 and 3 s, a sinusoidal bar
motion faded in between 5 and 6 s, the transfer function estimated on 7-22 s by a
least-squares fit of the excitation harmonic to force and bar motion. Excitation type 1:
amplitude ``a1 / f``; type 2: amplitude giving a constant dynamic force amplitude. The
integration is Newmark's average acceleration, vectorised over all frequencies at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from catenary_io.errors import ConvergenceError, InputError, Problem, SolverError
from catenary_io.pantograph import (
    FREQUENCY_RANGE_HZ,
    MAGNITUDE_RANGE,
    MAX_MASSES,
    RANGES,
    Pantograph,
    is_finite_number,
)


@dataclass(frozen=True)
class Contact:
    """Contact between bar (or wire) and head: ``kind`` rigid, bilateral or unilateral."""

    kind: str = "unilateral"
    stiffness: float = 5e5  # N/m (the seed's tuned value)
    damping: float = 500.0  # N s/m (the seed's tuned value)

    def __post_init__(self):
        if self.kind not in ("rigid", "bilateral", "unilateral"):
            raise InputError(f"contact kind '{self.kind}' is not rigid, bilateral or unilateral")
        if self.kind != "rigid" and not (math.isfinite(self.stiffness) and self.stiffness > 0):
            raise InputError(f"contact stiffness {self.stiffness} N/m: must be finite and "
                             "above 0")
        if self.kind != "rigid" and not (math.isfinite(self.damping) and self.damping >= 0):
            raise InputError(f"contact damping {self.damping} N s/m: must be finite and at "
                             "least 0")


@dataclass(frozen=True)
class TransferFunction:
    """Contact force per unit bar displacement ``value`` [N/m] at ``frequency`` [Hz]."""

    frequency: np.ndarray
    value: np.ndarray
    label: str = ""

    @property
    def apparent_mass(self) -> np.ndarray:
        """Force per unit bar acceleration [kg]."""
        w = 2 * np.pi * self.frequency
        return self.value / (-(w**2))

    @property
    def magnitude(self) -> np.ndarray:
        return np.abs(self.value)

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.angle(self.value))


def _chain(values) -> np.ndarray:
    """``(n, n)`` matrix of a chain: element i joins masses i and i+1, the last the roof."""
    v = np.asarray(values, dtype=float)
    diagonal = v.copy()
    diagonal[1:] += v[:-1]
    return np.diag(diagonal) - np.diag(v[:-1], 1) - np.diag(v[:-1], -1)


def matrices(p: Pantograph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices ``(n, n)`` of the chain."""
    return np.diag(np.asarray(p.masses, dtype=float)), _chain(p.damping), _chain(p.stiffness)


def _chain_response(m, k, c, w, contact: Contact) -> tuple[np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """Transfer function ``H (n_f,)``, head-driven shape ``u (n_f, n)`` and contact factor
    ``gamma (n_f,)`` of the chain with masses ``m``, stiffnesses ``k``, dampings ``c``
    ``(n,)`` at circular frequencies ``w (n_f,)``, by the impedance recursion from the
    roof up (module docstring)."""
    n = len(m)
    z = k[None, :] + 1j * w[:, None] * c[None, :]  # each element's dynamic stiffness
    inertia = -(w[:, None] ** 2) * m[None, :]
    S = inertia[:, -1] + z[:, -1]  # looking down from the lowest mass
    u = np.ones((len(w), n), dtype=complex)
    t = np.empty((len(w), n), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i in range(n - 2, -1, -1):
            t[:, i] = z[:, i] / (z[:, i] + S)
            S = inertia[:, i] + t[:, i] * S
        u[:, 1:] = np.cumprod(t[:, :-1], axis=1)
        if contact.kind == "rigid":
            gamma = np.ones(len(w))
        else:
            kc = contact.stiffness + 1j * w * contact.damping
            gamma = kc / (S + kc)
        H = -gamma * S
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(u))):
        raise SolverError("the pantograph's dynamic stiffness is singular at one of the "
                          "frequencies (an undamped resonance hit exactly): move the "
                          "frequencies or add damping")
    return H, u, gamma


def frequency_response(p: Pantograph, frequency, contact: Contact | None = None,
                       label: str = "") -> TransferFunction:
    """Analytic transfer function from the matrices (see the module docstring),
    vectorised over the frequencies [Hz]."""
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    contact = contact or Contact("rigid")
    H = _chain_response(*(np.asarray(v, dtype=float) for v in (p.masses, p.stiffness,
                                                               p.damping)),
                        2 * np.pi * f, contact)[0]
    return TransferFunction(f, H, label or f"{p.name}, {contact.kind} contact")


@dataclass(frozen=True)
class BenchSettings:
    """The test-bench run (times in s). ``excitation``: 1 (amplitude ``a1 / f``) or 2
    (amplitude for a constant dynamic force ``force_amplitude``).

    ``start``: how the sine begins ("sinusoidal excitation started between t = 5 s and
    6 s", primer section 5, reads either way): ``'fade'`` (default) raises its amplitude
    smoothly over ``excitation_start``; ``'switch'`` switches it on at
    ``excitation_start[0]`` at zero phase, so the bar's velocity jumps by ``a w`` and the
    contact mode (the head on the contact spring, ~40 Hz) is struck. Contact damping is
    what removes that transient before the evaluation window: with ``cc = 0`` it rings on
    (the presets' heads have little or no damping of their own) and, in unilateral
    contact, keeps the head bouncing."""

    contact: Contact = Contact()
    excitation: int = 1
    a1: float = 0.01  # m Hz: 10 mm at 1 Hz [U]
    force_amplitude: float = 20.0  # N [U]
    ramp: tuple[float, float] = (1.0, 3.0)
    excitation_start: tuple[float, float] = (5.0, 6.0)
    window: tuple[float, float] = (7.0, 22.0)
    dt: float = 5e-4
    bar_mass: float = 5.0  # kg [U]: reported in the actuator force only
    start: str = "fade"


@dataclass(frozen=True)
class BenchRun:
    """Time histories of a bench run: ``(n_t,)`` times, ``(n_f, n_t)`` per frequency."""

    time: np.ndarray
    frequency: np.ndarray
    bar: np.ndarray
    contact_force: np.ndarray
    head: np.ndarray
    actuator_force: np.ndarray
    transfer: TransferFunction


def _smooth(t, t0, t1):
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return s * s * (3 - 2 * s)


def _smooth_dt(t, t0, t1):
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    inside = (t > t0) & (t < t1)
    return np.where(inside, 6 * s * (1 - s) / (t1 - t0), 0.0)


def bench(p: Pantograph, frequency, settings: BenchSettings | None = None) -> BenchRun:
    """Simulate the bench at every frequency (vectorised) and estimate the transfer function."""
    s = settings or BenchSettings()
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    if s.excitation == 1:
        amp = s.a1 / f
    elif s.excitation == 2:
        h = frequency_response(p, f, s.contact)
        amp = s.force_amplitude / np.abs(h.value)
    else:
        raise InputError(f"excitation type {s.excitation} is not 1 or 2")
    if s.start not in ("fade", "switch"):
        raise InputError(f"excitation start {s.start!r} is not 'fade' or 'switch'")
    M, C, K = matrices(p)
    dt = s.dt
    t = np.arange(0.0, s.window[1] + dt / 2, dt)
    zb, vb = _bar_motion(s, f, t, amp)
    # bar acceleration for the actuator force (numerical, second order)
    ab = np.gradient(vb, dt, axis=1)
    up = np.zeros(p.n)
    up[p.static_force_mass] = p.static_force
    uplift = _smooth(t, *s.ramp)[:, None] * up[None, :]  # (n_t, n)
    beta, gamma = 0.25, 0.5
    a0, a1_ = 1 / (beta * dt**2), gamma / (beta * dt)
    if s.contact.kind == "rigid":
        force, head = _bench_rigid(M, C, K, uplift, zb, vb, ab, a0, a1_, dt, beta, gamma)
    else:
        force, head = _bench_compliant(M, C, K, s.contact, uplift, zb, vb, a0, a1_, dt, beta,
                                       gamma)
    transfer = _estimate(t, f, force, zb, s.window)
    actuator = force + s.bar_mass * ab
    return BenchRun(t, f, zb, force, head, actuator,
                    TransferFunction(f, transfer, f"{p.name}: bench, {s.contact.kind} contact, "
                                     f"excitation type {s.excitation}"))


def _bar_motion(s: BenchSettings, f: np.ndarray, t: np.ndarray,
                amp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bar's height and velocity ``(n_f, n_t)``: sines of amplitude ``amp`` [m] at the
    frequencies ``f`` [Hz], faded in or switched on (``s.start``)."""
    w = 2 * np.pi * f[:, None]
    if s.start == "fade":
        env = _smooth(t, *s.excitation_start)[None, :]
        denv = _smooth_dt(t, *s.excitation_start)[None, :]
    else:
        env = (t >= s.excitation_start[0]).astype(float)[None, :]
        denv = np.zeros((1, len(t)))
    phase = w * (t[None, :] - s.excitation_start[0])
    zb = amp[:, None] * env * np.sin(phase)
    vb = amp[:, None] * (denv * np.sin(phase) + env * w * np.cos(phase))
    return zb, vb


def _bench_compliant(M, C, K, contact: Contact, uplift, zb, vb, a0, a1_, dt, beta, gamma):
    """Bench with a contact spring and damper between bar and head (mass 1): Newmark on
    every mass, the unilateral contact's on/off state iterated within each step (at most
    three passes). Returns the contact force and the head height ``(n_f, n_t)``."""
    n = M.shape[0]
    nf, nt = zb.shape
    force = np.zeros((nf, nt))
    head = np.zeros((nf, nt))
    kc, cc = contact.stiffness, contact.damping
    E = np.zeros((n, n))
    E[0, 0] = 1.0
    Ks = {True: K + kc * E, False: K}
    Cs = {True: C + cc * E, False: C}
    inv = {on: np.linalg.inv(Ks[on] + a1_ * Cs[on] + a0 * M) for on in (True, False)}
    u = np.zeros((nf, n))
    v = np.zeros((nf, n))
    acc = np.zeros((nf, n))
    active = np.ones(nf, dtype=bool)
    for i in range(1, nt):
        fi = np.broadcast_to(uplift[i], (nf, n)).copy()
        for _ in range(3):
            unew = np.empty_like(u)
            for on in (True, False):
                sel = active if on else ~active
                if not sel.any():
                    continue
                rhs = fi[sel].copy()
                if on:
                    rhs[:, 0] += kc * zb[sel, i] + cc * vb[sel, i]
                rhs += (M @ (a0 * u[sel] + v[sel] / (beta * dt)
                             + (1 / (2 * beta) - 1) * acc[sel]).T).T
                rhs += (Cs[on] @ (a1_ * u[sel] + (gamma / beta - 1) * v[sel]
                                  + dt * (gamma / (2 * beta) - 1) * acc[sel]).T).T
                unew[sel] = rhs @ inv[on].T
            anew = a0 * (unew - u) - v / (beta * dt) - (1 / (2 * beta) - 1) * acc
            vnew = v + dt * ((1 - gamma) * acc + gamma * anew)
            fc = kc * (unew[:, 0] - zb[:, i]) + cc * (vnew[:, 0] - vb[:, i])
            if contact.kind == "bilateral":
                break
            want = fc > 0
            if np.array_equal(want, active):
                break
            active = want
        u, v, acc = unew, vnew, anew
        force[:, i] = np.where(active | (contact.kind == "bilateral"), fc, 0.0)
        head[:, i] = u[:, 0]
    return force, head


def _bench_rigid(M, C, K, uplift, zb, vb, ab, a0, a1_, dt, beta, gamma):
    """Bench with the head moving with the bar: masses 2..N integrated, force from row 1."""
    n = M.shape[0]
    nf, nt = zb.shape
    force = np.zeros((nf, nt))
    if n == 1:
        for i in range(nt):
            force[:, i] = uplift[i, 0] - (M[0, 0] * ab[:, i] + C[0, 0] * vb[:, i]
                                          + K[0, 0] * zb[:, i])
        return force, zb.copy()
    r = slice(1, n)
    Mr, Cr, Kr = M[r, r], C[r, r], K[r, r]
    inv = np.linalg.inv(Kr + a1_ * Cr + a0 * Mr)
    u = np.zeros((nf, n - 1))
    v = np.zeros((nf, n - 1))
    acc = np.zeros((nf, n - 1))
    for i in range(1, nt):
        rhs = np.broadcast_to(uplift[i, 1:], (nf, n - 1)).copy()
        rhs -= np.outer(zb[:, i], K[r, 0]) + np.outer(vb[:, i], C[r, 0]) + np.outer(ab[:, i],
                                                                                     M[r, 0])
        rhs += (Mr @ (a0 * u + v / (beta * dt) + (1 / (2 * beta) - 1) * acc).T).T
        rhs += (Cr @ (a1_ * u + (gamma / beta - 1) * v + dt * (gamma / (2 * beta) - 1)
                      * acc).T).T
        unew = rhs @ inv.T
        anew = a0 * (unew - u) - v / (beta * dt) - (1 / (2 * beta) - 1) * acc
        vnew = v + dt * ((1 - gamma) * acc + gamma * anew)
        u, v, acc = unew, vnew, anew
        force[:, i] = (uplift[i, 0] - M[0, 0] * ab[:, i] - C[0, 0] * vb[:, i]
                       - K[0, 0] * zb[:, i] - u @ K[0, 1:] - v @ C[0, 1:] - acc @ M[0, 1:])
    return force, zb.copy()


def _estimate(t, f, force, zb, window) -> np.ndarray:
    """Complex amplitude ratio of the excitation harmonic (least squares on the window)."""
    sel = (t >= window[0]) & (t <= window[1])
    ts = t[sel]
    out = np.empty(len(f), dtype=complex)
    for k, fk in enumerate(f):
        w = 2 * np.pi * fk
        A = np.column_stack([np.ones_like(ts), np.cos(w * ts), np.sin(w * ts)])
        cf = np.linalg.lstsq(A, force[k, sel], rcond=None)[0]
        cz = np.linalg.lstsq(A, zb[k, sel], rcond=None)[0]
        out[k] = (cf[1] - 1j * cf[2]) / (cz[1] - 1j * cz[2])
    return out


def mean_force(run: BenchRun, window: tuple[float, float] = BenchSettings.window) -> np.ndarray:
    """Mean contact force over the evaluation ``window`` [s], per frequency [N]."""
    sel = (run.time >= window[0]) & (run.time <= window[1])
    return run.contact_force[:, sel].mean(axis=1)


@dataclass(frozen=True)
class FitResult:
    """Identified pantograph, goodness of fit, which parameters the data determine and
    where the optimiser stopped."""

    pantograph: Pantograph
    relative_rms: float  # rms of |H_fit - H_meas| / |H_meas|
    max_relative: float
    r_squared: float  # NaN where the measured values are all equal
    sensitivity: dict  # parameter -> relative sensitivity of the fit to it
    iterations: int  # the optimiser's function evaluations in the start kept
    evaluations: int = 0  # model evaluations (responses, Jacobians), all starts together
    stop: str = ""  # why the start kept stopped; and where the budget ran out, if it did


PARAMS = ("masses", "stiffness", "damping")
#: the fit's budget: model evaluations (a response or a Jacobian, all starts together),
#: seconds, and measured points
FIT_EVALUATIONS = 3000
FIT_SECONDS = 60.0
FIT_MAX_POINTS = 10_000
#: where the fit searches (log scale: stiffness and damping from 1e-3, not 0)
FIT_BOX = {"masses": (RANGES["masses"][0], RANGES["masses"][1]),
           "stiffness": (1e-3, RANGES["stiffness"][1]),
           "damping": (1e-3, RANGES["damping"][1])}


class _Spent(Exception):
    """The fit's evaluation or time budget ran out."""


@dataclass
class _Budget:
    """Evaluations and seconds for the whole fit; each start gets at most ``share``
    evaluations, so that one start crawling along a flat valley leaves the others theirs."""

    evaluations: int
    seconds: float
    share: int
    used: int = 0
    used_here: int = 0
    started: float = field(default_factory=time.perf_counter)

    def spend(self) -> None:
        if self.used_here >= self.share or self.spent():
            raise _Spent
        self.used += 1
        self.used_here += 1

    def spent(self) -> bool:
        return self.used >= self.evaluations or self.elapsed() > self.seconds

    def elapsed(self) -> float:
        return time.perf_counter() - self.started


@dataclass(frozen=True)
class _Start:
    """One least-squares run: log-parameters, rms relative error, how it ended."""

    logx: np.ndarray
    rms: float
    iterations: int
    message: str
    jac: np.ndarray | None = None


def fit(frequency, measured, n_masses: int, *, initial: Pantograph | None = None,
        contact: Contact | None = None, bounds: tuple[float, float] = (1e-3, 1e3),
        static_force: float = 0.0, name: str = "identified", source: str = "",
        max_evaluations: int = FIT_EVALUATIONS, time_limit_s: float = FIT_SECONDS,
        max_points: int = FIT_MAX_POINTS) -> FitResult:
    """Fit masses, stiffnesses and dampings of an ``n_masses`` chain to a measured
    transfer function (complex ``measured`` [N/m] at ``frequency`` [Hz], ``(n,)`` each;
    ``source`` names where they came from, in errors and in the result).

    Parameters are fitted on a log scale within ``bounds`` times their initial values
    and within :data:`FIT_BOX`; the residual is the complex error relative to the
    measured magnitude, with its exact Jacobian. Without ``initial`` the fit starts from
    a few neutral guesses and keeps the best. It stops within ``max_evaluations`` model
    evaluations and ``time_limit_s`` seconds: where no start converged by then it raises
    :class:`ConvergenceError` saying where it stopped (start, iterations, error).
    Parameters the band cannot determine (e.g. a roof stiffness whose resonance lies far
    below the lowest frequency) show a small sensitivity.
    """
    where = source or "the measured transfer function"
    f, h = _fit_data(frequency, measured, n_masses, max_points, where)
    _check_fit_options(initial, n_masses, bounds, static_force, max_evaluations, time_limit_s,
                       where)
    contact = contact or Contact("rigid")
    guesses = [initial] if initial is not None else _initial_guesses(f, h, n_masses)
    budget = _Budget(max_evaluations, float(time_limit_s),
                     max(max_evaluations // len(guesses), 1))
    done, stopped = [], []  # (start, guess); (start number, start)
    for k, guess in enumerate(guesses, start=1):
        budget.used_here = 0
        try:
            done.append((_fit_from(f, h, guess, contact, bounds, budget, where), guess))
        except _Spent as exc:
            stopped.append((k, exc.args[0]))
            if budget.spent():
                break
    if not done:
        _raise_spent(stopped, len(guesses), budget, where, guesses)
    best, guess = min(done, key=lambda d: d[0].rms)
    stop = best.message.rstrip(".")
    if stopped:
        stop += (f"; {len(stopped)} of {len(guesses)} starts stopped unconverged at their "
                 f"budget (starts {', '.join(str(k) for k, _ in stopped)}; {budget.used} "
                 f"evaluations, {budget.elapsed():.1f} s in all)")
    return _result(f, h, best, guess, contact, static_force, name, where, budget.used, stop)


def _fit_data(frequency, measured, n_masses, max_points, where) -> tuple[np.ndarray, np.ndarray]:
    """The measured data as float and complex ``(n,)`` arrays, refused unless fit for it."""
    try:
        f = np.asarray(frequency, dtype=float)
        h = np.asarray(measured, dtype=complex)
    except (TypeError, ValueError):
        raise InputError(Problem("frequency and measured values must be numbers", where)) \
            from None
    if not (isinstance(n_masses, int) and not isinstance(n_masses, bool)
            and 1 <= n_masses <= MAX_MASSES):
        raise InputError(Problem(f"the number of masses is {n_masses!r}: an integer 1.."
                                 f"{MAX_MASSES}", where, field="n_masses"))
    need = max(3, math.ceil(1.5 * n_masses) + 1)
    (f_low, f_high), (h_low, h_high) = FREQUENCY_RANGE_HZ, MAGNITUDE_RANGE
    problems = []
    if f.ndim != 1 or h.shape != f.shape:
        problems.append(f"frequencies {f.shape} and values {h.shape}: need two 1-D arrays of "
                        "one length")
    elif len(f) < need or len(f) > max_points:
        problems.append(f"{len(f)} frequencies: fitting {n_masses} masses ({3 * n_masses} "
                        f"parameters, two equations per frequency) needs at least {need}"
                        if len(f) < need else f"{len(f)} frequencies: over the fit's budget "
                        f"of {max_points} (resample, or raise max_points)")
    elif not (np.all((f >= f_low) & (f <= f_high)) and len(np.unique(f)) == len(f)):
        problems.append(f"frequencies must lie within {f_low:g}-{f_high:g} Hz, each given once")
    elif not np.all((np.abs(h) >= h_low) & (np.abs(h) <= h_high)):
        problems.append(f"measured values must be finite, of magnitude {h_low:g}-{h_high:g} "
                        "N/m (the error is relative to |H|: not zero)")
    if problems:
        raise InputError([Problem(m, where) for m in problems])
    return f, h


def _check_fit_options(initial, n_masses, bounds, static_force, max_evaluations,
                       time_limit_s, where) -> None:
    problems = []
    low, high = RANGES["static_force"]
    if not (is_finite_number(static_force) and low <= static_force <= high):
        problems.append(("static_force", f"is {static_force!r}: must lie within "
                                         f"{low:g}-{high:g} N"))
    try:
        lo, hi = (float(b) for b in bounds)
        good = math.isfinite(lo) and math.isfinite(hi) and 0 < lo < 1 < hi
    except (TypeError, ValueError):
        good = False
    if not good:
        problems.append(("bounds", f"are {bounds!r}: two factors, 0 < low < 1 < high"))
    if not (isinstance(max_evaluations, int) and max_evaluations >= 1):
        problems.append(("max_evaluations", f"is {max_evaluations!r}: an integer, at least 1"))
    if not (is_finite_number(time_limit_s) and time_limit_s > 0):
        problems.append(("time_limit_s", f"is {time_limit_s!r}: seconds, above 0"))
    if initial is not None and initial.n != n_masses:
        problems.append(("initial", f"the initial pantograph has {initial.n} masses, not "
                                    f"{n_masses}"))
    if problems:
        raise InputError([Problem(m, where, field=k) for k, m in problems])


def _search_box(guess: Pantograph, bounds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log of the start, lower and upper bounds ``(3n,)``: ``bounds`` times the start,
    within :data:`FIT_BOX`."""
    n = guess.n
    low = np.repeat([FIT_BOX[k][0] for k in PARAMS], n)
    high = np.repeat([FIT_BOX[k][1] for k in PARAMS], n)
    x0 = np.clip(np.concatenate([getattr(guess, k) for k in PARAMS]), low, high)
    lo = np.maximum(x0 * bounds[0], low)
    hi = np.minimum(x0 * bounds[1], high)
    return np.log(x0), np.log(lo), np.log(hi)


def _split(x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses, stiffnesses and dampings of the parameters ``x = (m, k, c)``."""
    return np.split(np.asarray(x, dtype=float), 3)


def _response_jacobian(x, w, contact: Contact) -> tuple[np.ndarray, np.ndarray]:
    """``H (n_f,)`` and ``dH/dx (n_f, 3n)`` for ``x = (m, k, c)``: with the head-driven
    shape ``u`` (``u_1 = 1``) and ``q_i = u_i - u_(i+1)`` across element i (``u_(n+1) = 0``),
    ``dH = -gamma^2 u^T dD u``: ``dH/dm_i = gamma^2 w^2 u_i^2``, ``dH/dk_i = -gamma^2 q_i^2``,
    ``dH/dc_i = -i w gamma^2 q_i^2``."""
    H, u, gamma = _chain_response(*_split(x), w, contact)
    q = u - np.concatenate([u[:, 1:], np.zeros((len(w), 1))], axis=1)
    w = w[:, None]
    g2 = (gamma**2)[:, None]
    return H, g2 * np.hstack([w**2 * u**2, -(q**2), -1j * w * q**2])


def _fit_from(f, h, guess, contact, bounds, budget: _Budget, where) -> _Start:
    """One least-squares run from ``guess`` (raises :class:`_Spent` with the best point
    seen when the budget runs out)."""
    from scipy.optimize import least_squares

    w = 2 * np.pi * f
    scale = np.abs(h)
    x0, lo, hi = _search_box(guess, bounds)
    best = [math.inf, x0]

    def residual(logx):
        budget.spend()
        x = np.exp(logx)
        r = (_chain_response(*_split(x), w, contact)[0] - h) / scale
        out = np.concatenate([r.real, r.imag])
        cost = float(out @ out)
        if cost < best[0]:
            best[:] = cost, logx.copy()
        return out

    def jacobian(logx):
        budget.spend()
        x = np.exp(logx)
        J = _response_jacobian(x, w, contact)[1] * x[None, :] / scale[:, None]
        if not np.all(np.isfinite(J)):
            raise SolverError("the fit's derivatives are not finite (parameters "
                              f"{np.array2string(x, precision=4)})")
        return np.vstack([J.real, J.imag])

    try:
        if not np.all(np.isfinite(residual(x0))):
            raise SolverError(f"{where}: the fit's start gives a non-finite transfer function")
        res = least_squares(residual, x0, jac=jacobian, bounds=(lo, hi), x_scale=1.0,
                            max_nfev=budget.share, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    except _Spent:
        raise _Spent(_Start(best[1], math.sqrt(best[0] / len(f)), budget.used_here,
                            "stopped")) from None
    except SolverError as exc:
        raise SolverError(f"{where}: {exc}") from None
    if res.status <= 0:  # the optimiser's own limit: no better than running out of budget
        raise _Spent(_Start(res.x, math.sqrt(2 * res.cost / len(f)), int(res.nfev),
                            res.message))
    return _Start(res.x, math.sqrt(2 * res.cost / len(f)), int(res.nfev), res.message,
                  res.jac)


def _raise_spent(stopped, n_starts, budget: _Budget, where, guesses):
    """No start converged: say where each stopped and keep the best point as partial."""
    k, start = min(stopped, key=lambda s: s[1].rms)
    partial = None
    rms = "not evaluated"
    if math.isfinite(start.rms):
        partial = _pantograph(guesses[k - 1], np.exp(start.logx), "partial fit")
        rms = f"{start.rms * 100:.3g} % (start {k})"
    raise ConvergenceError(
        f"{where}: no start of the fit converged within its budget ({budget.used} of "
        f"{budget.evaluations} evaluations, at most {budget.share} a start; "
        f"{budget.elapsed():.1f} s of {budget.seconds:g} s): {len(stopped)} of {n_starts} "
        f"starts stopped, best rms relative error {rms}. Raise max_evaluations or "
        "time_limit_s, or start from a known pantograph",
        history=[(j, s.iterations, s.rms) for j, s in stopped], partial=partial)


def _pantograph(guess: Pantograph, x, name: str) -> Pantograph:
    n = guess.n
    return guess.with_changes(name=name, masses=tuple(x[:n].tolist()),
                              stiffness=tuple(x[n:2 * n].tolist()),
                              damping=tuple(x[2 * n:].tolist()))


def _result(f, h, best: _Start, guess, contact, static_force, name, where, evaluations,
            stop) -> FitResult:
    n = guess.n
    x = np.exp(best.logx)
    hm = _chain_response(*_split(x), 2 * np.pi * f, contact)[0]
    rel = np.abs(hm - h) / np.abs(h)
    spread = np.sum(np.abs(h - h.mean()) ** 2)
    r2 = 1 - np.sum(np.abs(hm - h) ** 2) / spread if spread > 0 else math.nan
    sens = np.sqrt(np.sum(best.jac**2, axis=0)) / math.sqrt(best.jac.shape[0])
    names = [f"{k}[{i + 1}]" for k in PARAMS for i in range(n)]
    p = _pantograph(guess, x, name).with_changes(
        static_force=float(static_force),
        source=f"identified from {where} over {f.min():g}-{f.max():g} Hz ({len(f)} points) "
               "by catenary-toolkit")
    return FitResult(p, float(np.sqrt(np.mean(rel**2))), float(rel.max()), float(r2),
                     dict(zip(names, sens.tolist(), strict=True)), best.iterations,
                     evaluations, stop)


def _initial_guesses(f, h, n) -> list[Pantograph]:
    """Neutral starts: the high-frequency apparent mass as the head mass, the frame masses
    equal, half and twice it, stiffnesses from the peak dynamic stiffness (all within
    :data:`FIT_BOX`, where the search box clips them)."""
    w = 2 * np.pi * f
    m_head = float(np.clip(np.median(np.abs(h[-3:] / w[-3:] ** 2)), 0.5, FIT_BOX["masses"][1]))
    k_head = float(np.clip(np.abs(h).max(), 1.0, FIT_BOX["stiffness"][1]))
    out = []
    for frame in (1.0, 0.5, 2.0):
        for kscale in (0.1, 0.03):
            masses = (m_head,) + (m_head * frame,) * (n - 1)
            stiffness = tuple([k_head * kscale] * (n - 1) + [50.0])
            out.append(Pantograph("initial", masses, stiffness, tuple([10.0] * n)))
    return out
