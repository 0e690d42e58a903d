"""Normal modes of the prestressed line, with EIGRL meaning (V1, V2, ND).

The eigenproblem ``K_T phi = omega^2 M phi`` uses the tangent stiffness at the static
equilibrium (material + geometric stiffness of the tensions, springs, slack droppers
dropped) and the constant mass matrix.

Every mode in the band is found, also for long lines whose spectrum has thousands of
modes in clusters: the band is sliced, and Sylvester's law of inertia counts the modes
below each shift exactly (the number of negative pivots of an LDL^T factorisation of
``K - sigma M``: the compiled banded one of :mod:`solvers.banded` for a line's narrow band,
SuperLU with symmetric ordering and no off-diagonal pivoting otherwise). Each slice is
solved by shift-invert Lanczos (ARPACK) around its centre, in standard form when the mass
is diagonal (lumped), and checked against that count; a slice whose count does not match
is solved again with a pivoting factorisation, then split.

The extraction is latency-bound (many small BLAS calls around single-threaded banded
solves) and runs with the BLAS threads of :mod:`solvers.threads` (one unless the user
says otherwise): two threads were 10 % slower idle and 5-13x slower beside one or
two busy processes (benchmarks/thread_load.py).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from catenary_io.errors import InputError, SolverError
from catenary_io.model import Model
from catenary_io.results import ModesResult, StaticResult
from solvers import threads
from solvers.assembly import Assembly, internal_force, prepare
from solvers.ordering import rcm_band

log = logging.getLogger(__name__)
SLICE_MODES = 40  # target number of modes per slice (80: 15 % slower on EN 50318 to 80 Hz)


@dataclass(frozen=True)
class EigenRequest:
    """EIGRL fields: frequency band ``v1``..``v2`` [Hz] and/or number of modes ``nd``."""

    v1: float = 0.0
    v2: float | None = 30.0
    nd: int | None = None

    def __post_init__(self):
        if self.v2 is None and self.nd is None:
            raise InputError("EIGRL needs V2 or ND")
        if self.v2 is not None and self.v2 <= self.v1:
            raise InputError(f"EIGRL V2 ({self.v2}) must be above V1 ({self.v1})")
        if self.nd is not None and self.nd < 1:
            raise InputError("EIGRL ND must be at least 1")


def _factor(A: sp.spmatrix):
    return sla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True})


BAND_MAX = 64  # half-bandwidth up to which the shift-invert solves use a banded LU


def _shifted_solver(A: sp.spmatrix):
    """``x -> A^-1 x`` with pivoting: a banded LU (LAPACK dgbtrf) after a reverse
    Cuthill-McKee ordering when the band is narrow, SuperLU otherwise. The fallback of
    :class:`Shifts` when its LDL^T solves do not converge a slice."""
    from scipy.linalg.lapack import dgbtrf, dgbtrs

    p, B, bw = rcm_band(A)
    if bw > BAND_MAX:
        return _factor(A).solve
    ab = np.zeros((3 * bw + 1, A.shape[0]))
    ab[2 * bw + B.row - B.col, B.col] = B.data
    lu, piv, info = dgbtrf(ab, bw, bw)
    if info:
        raise SolverError(f"shift-invert factorisation failed (LAPACK info {info}): "
                          "the shift is an eigenvalue")

    def solve(x):
        y, info = dgbtrs(lu, bw, bw, x[p], piv)
        out = np.empty_like(y)
        out[p] = y
        return out

    return solve


def count_below(K: sp.spmatrix, M: sp.spmatrix, lam: float) -> int:
    """Number of eigenvalues below ``lam`` (Sylvester inertia of ``K - lam M``)."""
    return Shifts(K, M).count(lam)


class Shifts:
    """``K - sigma M`` at the shifts of one eigenproblem: inertia counts and shift-invert
    solves. Narrow-banded matrices (a line's, after reverse Cuthill-McKee) use the
    compiled LDL^T of :mod:`solvers.banded` (a count or a factorisation costs about a
    millisecond on 7 000 DOF); wider ones SuperLU with symmetric ordering and no
    off-diagonal pivoting (the same no-pivoting rule, so the same counts)."""

    def __init__(self, K: sp.spmatrix, M: sp.spmatrix):
        from solvers.banded import ShiftedBand  # numba (about 1 s to import): on first use

        self.K, self.M = K, M
        band = ShiftedBand(K, M)
        self.band = band if band.width <= BAND_MAX else None
        diag = M.diagonal()
        self.diagonal_mass = (M - sp.diags(diag)).count_nonzero() == 0 and \
            bool(np.all(diag >= 0)) and bool(np.any(diag > 0))
        self.massive = diag > 0  # with a lumped mass the rotations are massless
        self.sqrt_mass = np.sqrt(diag[self.massive])
        self._last = None

    def count(self, lam: float) -> int:
        if self.band is not None:
            return self.band.factor(lam).negatives
        lu = _factor(self.K - lam * self.M)
        if not np.array_equal(lu.perm_r, lu.perm_c):
            raise SolverError("inertia count failed: the factorisation pivoted off the "
                              "diagonal")
        return int(np.count_nonzero(lu.U.diagonal() < 0))

    def _ldl(self, sigma: float):
        """The band's LDL^T at ``sigma`` (the last one is kept: a slice factors once)."""
        if self._last is None or self._last[0] != sigma:
            self._last = (sigma, self.band.factor(sigma))
        return self._last[1]

    def solver(self, sigma: float, pivoting: bool = False):
        """``x -> (K - sigma M)^-1 x``."""
        if self.band is not None and not pivoting:
            return self._ldl(sigma).solve
        return _shifted_solver(self.K - sigma * self.M)

    def standard_operator(self, sigma: float, solve, pivoting: bool = False):
        """``y -> d * [(K - sigma M)^-1 (D d y)]_m`` on the DOF ``m`` with mass, ``d`` the
        square root of their (diagonal) mass: the shift-inverted standard form."""
        m, d = self.massive, self.sqrt_mass
        if self.band is not None and not pivoting:
            return self._ldl(sigma).scaled_solver(np.where(m)[0], d)
        n = len(m)

        def matvec(y):
            x = np.zeros(n)
            x[m] = d * y
            return d * solve(x)[m]

        return matvec


def _slice(shifts: Shifts, lo, hi, expected, tol, pivoting=False):
    """All eigenpairs with lo <= lambda < hi; ``expected`` from the inertia counts."""
    K, M = shifts.K, shifts.M
    if expected == 0:
        return np.zeros(0), np.zeros((K.shape[0], 0))
    sigma = 0.5 * (lo + hi)
    n = K.shape[0]
    if n <= 600:  # small: dense is exact and faster than ARPACK
        vals, vecs = _dense(K.toarray(), M.toarray())
        inside = (vals >= lo) & (vals < hi)
        return vals[inside], vecs[:, inside]
    # exactly the slice: with the shift at its centre, its modes are the ``expected``
    # largest |1 / (lambda - sigma)|; asking for more (modes outside the slice, which
    # converge slowest) cost twice the time
    k = min(n - 2, expected)
    solve = shifts.solver(sigma, pivoting)
    if shifts.diagonal_mass:
        # standard form on the DOF with mass: D^T S D with D = M^1/2 (n x n_m),
        # S = (K - sigma M)^-1; its eigenvalues are 1 / (lambda - sigma), phi = S D psi /
        # theta (= D^-1 psi where every DOF has mass); no mass products inside ARPACK and,
        # with massless rotations, a third less work in it
        m, d = shifts.massive, shifts.sqrt_mass
        op = sla.LinearOperator((len(d), len(d)), dtype=float,
                                matvec=shifts.standard_operator(sigma, solve, pivoting))
        theta, psi = sla.eigsh(op, k=min(k, len(d) - 2), which="LM", tol=tol,
                               v0=start_vector(len(d)))
        vals = sigma + 1.0 / theta
        if m.all():
            vecs = psi / d[:, None]
        else:
            X = np.zeros((n, psi.shape[1]))
            X[m] = psi * d[:, None]
            vecs = solve(X) / theta  # every solver here takes a block
    else:
        op = sla.LinearOperator(K.shape, matvec=solve, dtype=float)
        vals, vecs = sla.eigsh(K, k=k, M=M, sigma=sigma, which="LM", OPinv=op, tol=tol,
                               v0=start_vector(n))
    inside = (vals >= lo) & (vals < hi)
    vals, vecs = vals[inside], vecs[:, inside]
    if not pivoting and (len(vals) != expected or _residual(K, M, vals, vecs) > RESIDUAL_MAX):
        # the LDL^T has no pivoting: a count that does not match, or pairs that are not
        # eigenpairs of K and M (a small pivot spoiling the solves), are solved again
        return _slice(shifts, lo, hi, expected, tol, pivoting=True)
    return vals, vecs


RESIDUAL_MAX = 1e-8  # ||K phi - lambda M phi|| / (||K phi|| + |lambda| ||M phi||)


def _dense(K: np.ndarray, M: np.ndarray):
    """All eigenpairs of a small pencil, also with massless DOF (a lumped mass's
    rotations): those are condensed statically, exactly."""
    import scipy.linalg as la

    m = np.diag(M) > 0
    if m.all() or (M - np.diag(np.diag(M))).any():
        return la.eigh(K, M)
    z = ~m
    G = -np.linalg.solve(K[np.ix_(z, z)], K[np.ix_(z, m)])
    Kc = K[np.ix_(m, m)] + K[np.ix_(m, z)] @ G
    vals, vm = la.eigh(0.5 * (Kc + Kc.T), M[np.ix_(m, m)])
    vecs = np.zeros((K.shape[0], len(vals)))
    vecs[m] = vm
    vecs[z] = G @ vm
    return vals, vecs


def _residual(K, M, vals, vecs) -> float:
    """Largest relative residual of the eigenpairs ``(vals, vecs)``."""
    if not len(vals):
        return 0.0
    Kv, Mv = K @ vecs, M @ vecs
    r = np.linalg.norm(Kv - Mv * vals, axis=0)
    scale = np.linalg.norm(Kv, axis=0) + np.abs(vals) * np.linalg.norm(Mv, axis=0)
    return float(np.max(r / np.maximum(scale, 1e-300)))


@threads.limited()
def eigen_band(K: sp.spmatrix, M: sp.spmatrix, lo: float, hi: float, *, tol: float = 0.0,
               slice_modes: int = SLICE_MODES, depth: int = 0):
    """Every eigenpair of ``K phi = lambda M phi`` with ``lo <= lambda < hi``."""
    shifts = Shifts(K, M)
    n_lo, n_hi = shifts.count(lo), shifts.count(hi)
    found: list = []
    _band(shifts, lo, hi, n_lo, n_hi, tol, slice_modes, depth, found)
    if not found:
        return np.zeros(0), np.zeros((K.shape[0], 0))
    # one copy at the end (joining at every level of the bisection copied the shapes
    # once per level: 10 % of the time on a long line)
    return np.concatenate([v for v, _ in found]), np.hstack([x for _, x in found])


def _band(shifts, lo, hi, n_lo, n_hi, tol, slice_modes, depth, found):
    """Append the eigenpairs of ``[lo, hi)`` to ``found``, slice by slice in order."""
    expected = n_hi - n_lo
    if expected <= slice_modes or depth > 30:
        vals, vecs = _slice(shifts, lo, hi, expected, tol)
        if len(vals) == expected:
            if expected:
                found.append((vals, vecs))
            return
        if depth > 30:
            raise SolverError(f"eigen-slice [{lo:.6g}, {hi:.6g}) found {len(vals)} of "
                              f"{expected} modes")
    # split at the spectral midpoint (in frequency, where clusters are spread evenly)
    mid = (0.5 * (math.sqrt(max(lo, 0)) + math.sqrt(hi))) ** 2
    if not lo < mid < hi:
        mid = 0.5 * (lo + hi)
    n_mid = shifts.count(mid)
    _band(shifts, lo, mid, n_lo, n_mid, tol, slice_modes, depth + 1, found)
    _band(shifts, mid, hi, n_mid, n_hi, tol, slice_modes, depth + 1, found)


@threads.limited()
def modes_below(K: sp.spmatrix, M: sp.spmatrix, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues below ``hi`` [(rad/s)^2] of a sparse ``(K, M)`` (all parts,
    :func:`eigen_by_parts`), ascending, and the shapes ``(n, modes)``, mass-normalised."""
    parts = eigen_by_parts(K.tocsc(), M.tocsc(), -1.0, hi)
    lam = np.concatenate([v for _, v, _ in parts]) if parts else np.zeros(0)
    q = np.zeros((K.shape[0], len(lam)))
    col = 0
    for dofs, vals, vecs in parts:
        q[dofs, col:col + len(vals)] = vecs
        col += len(vals)
    order = np.argsort(lam, kind="stable")
    # q[:, order] alone is Fortran-ordered (numpy puts the indexed axis first): the engines
    # gather rows of it every block, which made the modal loop 20-30 % slower
    lam, q = lam[order], np.ascontiguousarray(q[:, order])
    q /= np.sqrt(np.einsum("ik,ik->k", q, M @ q))
    return lam, q


def start_vector(n: int) -> np.ndarray:
    """ARPACK's start vector, the same every run (scipy otherwise draws it from the OS's
    entropy, so mode signs and near-equal modes changed between runs of the same input)."""
    return np.random.default_rng(20261217).uniform(-1.0, 1.0, n)


def eigen_by_parts(K: sp.spmatrix, M: sp.spmatrix, lo: float, hi: float):
    """:func:`eigen_band` one mechanically independent part (tension section) at a time:
    ``[(dofs, eigenvalues, shapes on dofs), ...]`` for the parts with modes in the band."""
    parts = []
    for dofs in components(K, M):
        lam, vec = eigen_band(K[dofs][:, dofs].tocsc(), M[dofs][:, dofs].tocsc(), lo, hi)
        if len(lam):
            parts.append((dofs, lam, vec))
    return parts


def tangent_system(asm: Assembly, static: StaticResult | None,
                   change: sp.spmatrix | None = None):
    """Free-DOF tangent stiffness and mass at the static state (reference if None);
    ``change`` (all DOF) added to the stiffness, e.g. the contact wire's exact bending
    (:func:`solvers.dynamics.bending_change_at`)."""
    u = np.zeros(asm.n) if static is None else static.final.reshape(-1)
    _, _, K = internal_force(asm, u, asm.unstressed)
    if change is not None:
        K = (K + change).tocsr()
    free = asm.dof.free
    return K[free][:, free].tocsc(), asm.M[free][:, free].tocsc()


def components(K: sp.spmatrix, M: sp.spmatrix) -> list[np.ndarray]:
    """DOF sets of the mechanically independent parts (e.g. tension sections)."""
    from scipy.sparse.csgraph import connected_components

    graph = (abs(K) + abs(M)).tocsr()
    n_parts, label = connected_components(graph, directed=False)
    return [np.where(label == k)[0] for k in range(n_parts)]


@threads.limited()
def solve_modes(model: Model, static: StaticResult | None = None,
                request: EigenRequest | None = None, *, assembly: Assembly | None = None,
                planar: bool | None = None, mass: str = "mixed",
                slice_modes: int = SLICE_MODES,
                stiffness_change: sp.spmatrix | None = None) -> ModesResult:
    """Normal modes of the line prestressed at ``static`` (or at the reference geometry).

    Mechanically independent parts (tension sections) are solved separately, so the
    cost grows with the line's length, not its square. Returns mass-normalised shapes
    ``(k, n_nodes, 6)`` (float32, the precision of an OP2 file), participation factors
    and effective masses for unit translations/rotations about the origin.
    ``stiffness_change``: see :func:`tangent_system`.
    """
    req = request or EigenRequest()
    asm = assembly or prepare(model, planar=planar, mass=mass)
    t0 = time.perf_counter()
    K, M = tangent_system(asm, static, stiffness_change)
    lo = (2 * math.pi * req.v1) ** 2 if req.v1 > 0 else -1e-6 * _scale(K, M)
    shifts = Shifts(K, M)
    if req.v2 is not None:
        hi = (2 * math.pi * req.v2) ** 2
        if req.nd is not None and req.nd < shifts.count(hi) - shifts.count(lo):
            hi = _upper_for(shifts, lo, req.nd)
    else:
        hi = _upper_for(shifts, lo, req.nd)
    n_total = shifts.count(hi) - shifts.count(lo)
    log.info("modes: %d below %.4g Hz (inertia count), %d DOF", n_total,
             math.sqrt(hi) / (2 * math.pi), K.shape[0])
    rigid = _rigid_modes(asm)
    vals_all, parts, done = [], [], 0
    for dofs in components(K, M):
        Kc, Mc = K[dofs][:, dofs].tocsc(), M[dofs][:, dofs].tocsc()
        vals, vecs = eigen_band(Kc, Mc, lo, hi, slice_modes=slice_modes)
        if not len(vals):
            continue
        vecs = vecs / np.sqrt(np.einsum("ik,ik->k", vecs, Mc @ vecs))
        part = vecs.T @ (Mc @ rigid[:, dofs].T)
        vals_all.append(vals)
        parts.append((dofs, vecs.astype(np.float32), part))
        done += len(vals)
        log.info("modes: %d of %d found (%.1f s)", done, n_total, time.perf_counter() - t0)
    if not vals_all:
        vals = np.zeros(0)
    else:
        vals = np.concatenate(vals_all)
    order = np.argsort(vals, kind="stable")
    keep = order[: req.nd] if req.nd is not None else order
    rank = np.full(len(vals), -1)
    rank[keep] = np.arange(len(keep))
    n = len(model.nodes)
    free = asm.dof.free
    shapes = np.zeros((len(keep), 6 * n), dtype=np.float32)
    participation = np.zeros((len(keep), 6))
    start = 0
    for dofs, vecs, part in parts:
        r = rank[start:start + vecs.shape[1]]
        sel = r >= 0
        shapes[np.ix_(r[sel], free[dofs])] = vecs[:, sel].T
        participation[r[sel]] = part[sel]
        start += vecs.shape[1]
    log.info("modes: %d found in %.2f s", len(keep), time.perf_counter() - t0)
    return ModesResult(node_ids=model.nodes.ids.copy(), eigenvalues=vals[keep],
                       shapes=shapes.reshape(len(keep), n, 6),
                       generalized_mass=np.ones(len(keep)), participation=participation,
                       effective_mass=participation**2, title="prestressed normal modes")


def _scale(K, M) -> float:
    d = K.diagonal() / np.maximum(M.diagonal(), 1e-30)
    return float(np.median(np.abs(d)))


def _upper_for(shifts: Shifts, lo, nd) -> float:
    """An eigenvalue bound with at least ``nd`` modes between ``lo`` and it."""
    base = shifts.count(lo)
    hi = max(lo, 0) + 1.0
    while shifts.count(hi) - base < nd:
        hi *= 4
        if hi > 1e16:
            raise SolverError(f"could not bracket {nd} modes")
    return hi


def _rigid_modes(asm: Assembly) -> np.ndarray:
    """Unit rigid translations and rotations about the origin on the free DOF (6, n_free)."""
    X = asm.X
    n = asm.n
    rigid = np.zeros((6, n))
    for k in range(3):
        rigid[k, k::6] = 1.0
        rigid[3 + k, 3 + k::6] = 1.0
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    rigid[3, 1::6], rigid[3, 2::6] = -z, y
    rigid[4, 0::6], rigid[4, 2::6] = z, -x
    rigid[5, 0::6], rigid[5, 1::6] = -y, x
    return rigid[:, asm.dof.free]
