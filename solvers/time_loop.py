"""The interaction time loops, compiled (numba): one per engine, sharing the pantographs
and the contact/dropper active sets.

Each step (HHT-alpha, see :mod:`solvers.interaction`): the line's predictor and its
solution without contact forces, the pantographs' predictors (the head's free motion and
compliance), then the contact forces and the slack droppers' corrections solved exactly
by active sets on their influence coefficients, then the correctors. The loops run over
a block of steps with no Python inside.

* :func:`run_modal`: the modal line is diagonal, a step costs a few passes over the modal
  vector plus the droppers' modal rows;
* :func:`run_full`: every free DOF (engine order, after the reverse Cuthill-McKee
  permutation): the right-hand side ``[M | K] [x_M; x_K]`` as one CSR product, the
  solve with the banded Cholesky factor of ``K_eff``.

Contacts come in fixed slots (pantograph x strip x contact wire); a slot is used at a
step when its wire lies under the strip. Per step and slot the caller gives the element's
four DOF (``dof``: modal rows of ``phi``, or engine positions), their weights ``w``, the
row of each in the block's tables (``row``), the static height and the contact
stiffness; and per block the tables ``R`` (influence among the block's contact DOF:
residual flexibility for the modal engine, ``K_eff^-1`` for the full one), ``G`` (each
contact DOF's influence on every dropper's elongation), and for the full engine the
``K_eff^-1`` columns there.

Argument lists: numba's nopython functions take arrays, scalars and tuples of them, not
objects (a jitclass cannot be cached), so the loops take the groups of
:class:`solvers.engine.LoopState` as tuples, and the per-step helpers below (compiled
functions the loops call, the active sets' pieces inlined) take the arrays they read and
write one by one: long lists, but each array named where it is used, with no allocation
or indirection in the step.
"""

from __future__ import annotations

import ctypes

import numpy as np
from numba import njit
from numba.extending import get_cython_function_address

# LAPACK's banded Cholesky solve (scipy's), called from the compiled loop; passed to it as
# an argument so that numba can cache the loop (a ctypes global would prevent that)
_vp = ctypes.c_void_p
DPBTRS = ctypes.CFUNCTYPE(None, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp)(
    get_cython_function_address("scipy.linalg.cython_lapack", "dpbtrs"))


@njit(cache=True)
def _pan_predict(consts, Mp, Cp, Kp, Pinv, totals, H, q, qv, qa, Lprev, qu, qvv, qs, heads,
                 comp):
    """Pantograph predictors, their motion without contact force and the head's
    compliance (with the factor 1 + alpha)."""
    dt, beta, gamma, a0, a1, al = consts[0], consts[1], consts[2], consts[3], consts[4], \
        consts[5]
    c1 = 1.0 + al
    m = Mp.shape[1]
    rp = np.zeros(m)
    for p in range(totals.size):
        for i in range(m):
            qu[p, i] = q[p, i] + dt * qv[p, i] + dt * dt * (0.5 - beta) * qa[p, i]
            qvv[p, i] = qv[p, i] + dt * (1.0 - gamma) * qa[p, i]
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += (Mp[p, i, j] * a0 * qu[p, j]
                        + c1 * Cp[p, i, j] * (a1 * qu[p, j] - qvv[p, j])
                        + al * (Cp[p, i, j] * qv[p, j] + Kp[p, i, j] * q[p, j]))
            rp[i] = acc
        rp[0] += totals[p] + al * Lprev[p]
        for i in range(m):
            acc = 0.0
            for j in range(m):
                acc += Pinv[p, i, j] * rp[j]
            qs[p, i] = acc
        heads[p] = H[p] + qs[p, 0]
        comp[p] = c1 * Pinv[p, 0, 0]


@njit(cache=True)
def _pan_correct(n, consts, Pinv, H, valid, owner, kc, zs, lamc, q, qv, qa, qu, qvv, qs,
                 Lprev, F, Y, NC, W):
    """Pantograph correctors and the step's records (force, head, contacts, uplift)."""
    dt, gamma, a0, al = consts[0], consts[2], consts[3], consts[5]
    c1 = 1.0 + al
    C = valid.size
    for p in range(H.size):
        Lp = 0.0
        for i in range(C):
            if valid[i] and owner[i] == p:
                Lp += lamc[i]
        for i in range(Pinv.shape[1]):
            qn = qs[p, i] - c1 * Pinv[p, i, 0] * Lp
            qa[p, i] = a0 * (qn - qu[p, i])
            qv[p, i] = qvv[p, i] + gamma * dt * qa[p, i]
            q[p, i] = qn
        Lprev[p] = Lp
        F[p, n] = Lp
        Y[p, n] = H[p] + q[p, 0]
        count = 0
        uplift = 0.0
        for i in range(C):
            if valid[i] and owner[i] == p and lamc[i] > 0.0:
                count += 1
                uplift += Y[p, n] - lamc[i] / kc[i] - zs[i]
        NC[p, n] = count
        if count:
            W[p, n] = uplift / count


@njit(cache=True)
def _active_sets(valid, kc, gap0, Acc, Gcd, sd, N0, kd, Gdd, c1, slack, iters, lamc, mu):
    """Contact forces ``lamc`` and slack-dropper corrections ``mu`` at the new time, exact
    (active sets); ``slack`` holds the slack droppers, in and out. False when the sets did
    not settle in ``iters`` iterations. Its pieces are inlined (``inline="always"``): as
    calls they made the usual one-contact step 8 % slower (0.52 -> 0.56 us), inlined it
    is as fast as the single function was; an iteration with two contacts or slack
    droppers costs about 0.2 us more, under 0.2 % of a time step."""
    C = valid.size
    nd = N0.size
    act = np.zeros(C, np.bool_)
    S = np.zeros(nd, np.bool_)
    nc, n_slack = _initial_sets(valid, gap0, N0, kd, sd, slack, act, S, lamc, mu)
    if nc == 1 and n_slack == 0 and _single_contact(act, kc, gap0, Acc, Gcd, sd, N0, kd, c1,
                                                    lamc):
        slack[:] = S
        return True
    gap = np.zeros(C)
    new_act = np.zeros(C, np.bool_)
    new_S = np.zeros(nd, np.bool_)
    for _ in range(iters):
        Sx = _solve_sets(act, S, kc, gap0, Acc, Gcd, sd, N0, kd, Gdd, c1, lamc, mu)
        if _next_sets(valid, act, S, gap0, Acc, Gcd, Gdd, sd, N0, kd, c1, lamc, mu, Sx, gap,
                      new_act, new_S):
            for i in range(C):
                lamc[i] = kc[i] * max(gap[i], 0.0) if act[i] else 0.0
            slack[:] = S
            return True
        act[:] = new_act
        S[:] = new_S
    return False


@njit(cache=True, inline="always")
def _initial_sets(valid, gap0, N0, kd, sd, slack, act, S, lamc, mu):
    """The first guess, into ``act`` and ``S``: in touch where the gap without contact
    force is closed, slack where the dropper was or goes slack without them; ``lamc`` and
    ``mu`` zeroed. Returns the numbers of valid contacts and of slack droppers."""
    nc = 0
    n_slack = 0
    for i in range(valid.size):
        act[i] = valid[i] and gap0[i] > 0.0
        if valid[i]:
            nc += 1
        lamc[i] = 0.0
    for d in range(N0.size):
        mu[d] = 0.0
        S[d] = slack[d] or (N0[d] + kd[d] * sd[d] < 0.0)
        if S[d]:
            n_slack += 1
    return nc, n_slack


@njit(cache=True, inline="always")
def _single_contact(act, kc, gap0, Acc, Gcd, sd, N0, kd, c1, lamc):
    """The usual step: one contact in touch, every dropper taut. Its force into ``lamc``
    and True when no dropper goes slack under it."""
    for i in range(act.size):
        if act[i]:
            l1 = gap0[i] / (Acc[i, i] + 1.0 / kc[i])
            ok = True
            for d in range(N0.size):
                if N0[d] + kd[d] * (sd[d] + c1 * l1 * Gcd[i, d]) < 0.0:
                    ok = False
                    break
            if ok:
                lamc[i] = l1
                return True
    return False


@njit(cache=True, inline="always")
def _solve_sets(act, S, kc, gap0, Acc, Gcd, sd, N0, kd, Gdd, c1, lamc, mu):
    """Contact forces ``lamc`` and dropper corrections ``mu`` with the contacts ``act``
    in touch and the droppers ``S`` slack (one linear system). Returns the slack ones'
    indices."""
    A = np.where(act)[0]
    Sx = np.where(S)[0]
    na, ns = A.size, Sx.size
    mat = np.zeros((na + ns, na + ns))
    rhs = np.zeros(na + ns)
    for a in range(na):
        for b in range(na):
            mat[a, b] = Acc[A[a], A[b]]
        mat[a, a] += 1.0 / kc[A[a]]
        rhs[a] = gap0[A[a]]
        for b in range(ns):
            mat[a, na + b] = c1 * Gcd[A[a], Sx[b]]
            mat[na + b, a] = c1 * Gcd[A[a], Sx[b]]
    for a in range(ns):
        for b in range(ns):
            mat[na + a, na + b] = c1 * Gdd[Sx[a], Sx[b]]
        mat[na + a, na + a] -= 1.0 / kd[Sx[a]]
        rhs[na + a] = -(N0[Sx[a]] / kd[Sx[a]] + sd[Sx[a]])
    sol = np.linalg.solve(mat, rhs) if na + ns else np.zeros(0)
    for i in range(act.size):
        lamc[i] = 0.0
    for a in range(na):
        lamc[A[a]] = sol[a]
    for d in range(S.size):
        mu[d] = 0.0
    for b in range(ns):
        mu[Sx[b]] = sol[na + b]
    return Sx


@njit(cache=True, inline="always")
def _next_sets(valid, act, S, gap0, Acc, Gcd, Gdd, sd, N0, kd, c1, lamc, mu, Sx, gap,
               new_act, new_S):
    """The sets that the forces ``lamc``, ``mu`` imply (the gaps into ``gap``, the sets
    into ``new_act`` and ``new_S``); True when they are ``act`` and ``S`` again."""
    C = valid.size
    nd = N0.size
    ns = Sx.size
    for i in range(C):
        if not valid[i]:
            new_act[i] = False
            continue
        g = gap0[i]
        for j in range(C):
            if valid[j]:
                g -= Acc[i, j] * lamc[j]
        for b in range(ns):
            g -= c1 * Gcd[i, Sx[b]] * mu[Sx[b]]
        gap[i] = g
        new_act[i] = g > 0.0
    for d in range(nd):
        v = sd[d]
        for i in range(C):
            if valid[i]:
                v += c1 * Gcd[i, d] * lamc[i]
        for b in range(ns):
            v += c1 * Gdd[d, Sx[b]] * mu[Sx[b]]
        new_S[d] = N0[d] + kd[d] * v < 0.0
    same = True
    for i in range(C):
        same = same and new_act[i] == act[i]
    for d in range(nd):
        same = same and new_S[d] == S[d]
    return same


@njit(cache=True)
def _contact_influence(s, valid, w, row, owner, R, G, comp, c1, Acc, Gcd):
    """``Acc = (1 + alpha) (R-part) + head compliance`` and ``Gcd`` from the block's
    tables (the dynamic part of the modal engine is added by the caller)."""
    C = valid.shape[1]
    for i in range(C):
        if not valid[s, i]:
            continue
        for d in range(G.shape[1]):
            g = 0.0
            for a in range(4):
                g += w[s, i, a] * G[row[s, i, a], d]
            Gcd[i, d] = g
        for j in range(i, C):
            if not valid[s, j]:
                continue
            res = 0.0
            for a in range(4):
                for b in range(4):
                    res += w[s, i, a] * R[row[s, i, a], row[s, j, b]] * w[s, j, b]
            v = c1 * res
            if owner[s, i] == owner[s, j]:
                v += comp[owner[s, i]]
            Acc[i, j] = v
            Acc[j, i] = v


@njit(cache=True)
def _scratch(valid, N0, Mp):
    """Per-step work arrays of the contacts, droppers and pantographs."""
    C, nd, P, m = valid.shape[1], N0.size, Mp.shape[0], Mp.shape[1]
    return (np.zeros(C), np.zeros(C), np.zeros((C, C)), np.zeros((C, nd)), np.zeros(nd),
            np.zeros(P), np.zeros(P), np.zeros((P, m)), np.zeros((P, m)), np.zeros((P, m)))


@njit(cache=True)
def _line_predict(consts, z, zv, za, up, vp, xM, xK):
    """Newmark predictors ``up``, ``vp`` of the line and the HHT right-hand side's
    mass and stiffness parts: ``K_eff z~ = M xM + K xK - alpha f_prev``."""
    dt, beta, gamma, a0, a1, al, aR, bR = consts
    c1 = 1.0 + al
    for k in range(z.size):
        u_ = z[k] + dt * zv[k] + dt * dt * (0.5 - beta) * za[k]
        v_ = zv[k] + dt * (1.0 - gamma) * za[k]
        w_ = a1 * u_ - v_
        xM[k] = a0 * u_ + c1 * aR * w_ + al * aR * zv[k]
        xK[k] = c1 * bR * w_ + al * (bR * zv[k] + z[k])
        up[k] = u_
        vp[k] = v_


@njit(cache=True)
def run_modal(steps, consts, operators, slots, tables, pans, state, records):
    """Advance steps ``first .. last - 1`` of ``steps = (first, last, iterations)``
    (slot arrays indexed by ``step - first``; ``iterations``: the active sets' limit).
    Returns -1, or the step whose active sets did not settle (the state is then that of
    the step before). The groups of :class:`solvers.engine.LoopState` come as tuples
    (module docstring), ``operators = (lam, keff, phi, PhiD, Gdd, N0, kd, phiS)``,
    ``slots`` a :class:`solvers.engine.BlockContacts`, ``tables = (R, G)``."""
    first, last, iters = steps
    lam, keff, phi, PhiD, Gdd, N0, kd, phiS = operators
    valid, dof, w, row, zs, kc, owner = slots
    R, G = tables
    Mp, Cp, Kp, Pinv, totals, H = pans
    z, zv, za, fprev, q, qv, qa, Lprev, slack = state
    F, Y, NC, W, U = records
    dt, gamma, a0, al = consts[0], consts[2], consts[3], consts[5]
    c1 = 1.0 + al
    nm, nd, C = lam.size, N0.size, valid.shape[1]
    up, vp, xM, xK, zsp = np.empty(nm), np.empty(nm), np.empty(nm), np.empty(nm), np.empty(nm)
    vec = np.zeros((C, nm))
    gap0, lamc, Acc, Gcd, mu, heads, comp, qu, qvv, qs = _scratch(valid, N0, Mp)
    for n in range(first, last):
        s = n - first
        _line_predict(consts, z, zv, za, up, vp, xM, xK)
        for k in range(nm):
            zsp[k] = (xM[k] + lam[k] * xK[k] - al * fprev[k]) / keff[k]
        _pan_predict(consts, Mp, Cp, Kp, Pinv, totals, H, q, qv, qa, Lprev, qu, qvv, qs,
                     heads, comp)
        _contact_influence(s, valid, w, row, owner, R, G, comp, c1, Acc, Gcd)
        for i in range(C):
            if not valid[s, i]:
                continue
            for k in range(nm):
                vec[i, k] = 0.0
            for a in range(4):
                wa = w[s, i, a]
                if wa != 0.0:
                    for k in range(nm):
                        vec[i, k] += wa * phi[dof[s, i, a], k]
            acc = 0.0
            for k in range(nm):
                acc += vec[i, k] * zsp[k]
            gap0[i] = heads[owner[s, i]] - zs[s, i] - acc
        for i in range(C):
            if not valid[s, i]:
                continue
            for j in range(i, C):
                if valid[s, j]:
                    acc = 0.0
                    for k in range(nm):
                        acc += vec[i, k] * vec[j, k] / keff[k]
                    Acc[i, j] += c1 * acc
                    if j != i:
                        Acc[j, i] += c1 * acc
        sd = PhiD @ zsp
        if not _active_sets(valid[s], kc[s], gap0, Acc, Gcd, sd, N0, kd, Gdd, c1, slack,
                            iters, lamc, mu):
            return n
        for k in range(nm):
            f = 0.0
            for i in range(C):
                if lamc[i] != 0.0:
                    f += lamc[i] * vec[i, k]
            fprev[k] = f
        for d in range(nd):
            if mu[d] != 0.0:
                for k in range(nm):
                    fprev[k] += PhiD[d, k] * mu[d]
        for k in range(nm):
            zn = zsp[k] + c1 * fprev[k] / keff[k]
            za[k] = a0 * (zn - up[k])
            zv[k] = vp[k] + gamma * dt * za[k]
            z[k] = zn
        _pan_correct(n, consts, Pinv, H, valid[s], owner[s], kc[s], zs[s], lamc, q, qv, qa,
                     qu, qvv, qs, Lprev, F, Y, NC, W)
        U[n] = phiS @ z
    return -1


@njit(cache=True)
def _band_solve(dpbtrs, cbT, ints, x):
    """``x <- (U^T U)^-1 x`` by LAPACK's dpbtrs: ``cbT`` the upper banded Cholesky factor
    in Fortran band storage (C array ``(n, b + 1)``), ``ints`` int32 ``[n, b, 1, b + 1, n,
    info]``, ``ints[6]`` the character 'U'. Returns LAPACK's info."""
    dpbtrs(ints[6:].ctypes, ints[0:].ctypes, ints[1:].ctypes, ints[2:].ctypes, cbT.ctypes,
           ints[3:].ctypes, x.ctypes, ints[4:].ctypes, ints[5:].ctypes)
    return ints[5]


@njit(cache=True)
def run_full(steps, consts, operators, slots, tables, pans, state, records):
    """:func:`run_modal` for the full engine (-2: the banded solve failed), with
    ``operators = (dpbtrs, MKp, MKi, MKx, cbT, ints, Dp, Di, Dx, ZDT, Gdd, N0, kd, spos)``
    (:meth:`solvers.dynamics.FullEngine.compiled_operators`): ``dpbtrs``, ``cbT``,
    ``ints``: see :func:`_band_solve`; ``MK*``: CSR of ``[M | K]``; ``D*``: CSR of the
    droppers' elongation rows; ``ZDT = (K_eff^-1 D)^T``; ``spos``: the supports'
    positions; and ``tables = (R, G, CT)``, ``CT (k, n)`` the ``K_eff^-1`` columns at the
    block's contact positions (rows of ``R`` and ``G``)."""
    first, last, iters = steps
    dpbtrs, MKp, MKi, MKx, cbT, ints, Dp, Di, Dx, ZDT, Gdd, N0, kd, spos = operators
    valid, dof, w, row, zs, kc, owner = slots
    R, G, CT = tables
    Mp, Cp, Kp, Pinv, totals, H = pans
    z, zv, za, fprev, q, qv, qa, Lprev, slack = state
    F, Y, NC, W, U = records
    dt, gamma, a0, al = consts[0], consts[2], consts[3], consts[5]
    c1 = 1.0 + al
    n_dof, nd, C = z.size, N0.size, valid.shape[1]
    up, vp, zsp = np.empty(n_dof), np.empty(n_dof), np.empty(n_dof)
    xx = np.empty(2 * n_dof)
    sd = np.zeros(nd)
    gap0, lamc, Acc, Gcd, mu, heads, comp, qu, qvv, qs = _scratch(valid, N0, Mp)
    for n in range(first, last):
        s = n - first
        _line_predict(consts, z, zv, za, up, vp, xx[:n_dof], xx[n_dof:])
        for i in range(n_dof):
            acc = -al * fprev[i]
            for k in range(MKp[i], MKp[i + 1]):
                acc += MKx[k] * xx[MKi[k]]
            zsp[i] = acc
        if _band_solve(dpbtrs, cbT, ints, zsp):
            return -2
        _pan_predict(consts, Mp, Cp, Kp, Pinv, totals, H, q, qv, qa, Lprev, qu, qvv, qs,
                     heads, comp)
        _contact_influence(s, valid, w, row, owner, R, G, comp, c1, Acc, Gcd)
        for i in range(C):
            if valid[s, i]:
                acc = 0.0
                for a in range(4):
                    acc += w[s, i, a] * zsp[dof[s, i, a]]
                gap0[i] = heads[owner[s, i]] - zs[s, i] - acc
        for d in range(nd):
            acc = 0.0
            for k in range(Dp[d], Dp[d + 1]):
                acc += Dx[k] * zsp[Di[k]]
            sd[d] = acc
        if not _active_sets(valid[s], kc[s], gap0, Acc, Gcd, sd, N0, kd, Gdd, c1, slack,
                            iters, lamc, mu):
            return n
        # the new state: z = z~ + (1 + alpha) K_eff^-1 f, from the known columns
        for k in range(n_dof):
            fprev[k] = 0.0
        for i in range(C):
            if lamc[i] != 0.0:
                for a in range(4):
                    ca = lamc[i] * w[s, i, a]
                    if ca != 0.0:
                        fprev[dof[s, i, a]] += ca
                        col = row[s, i, a]
                        for k in range(n_dof):
                            zsp[k] += c1 * ca * CT[col, k]
        for d in range(nd):
            if mu[d] != 0.0:
                for k in range(Dp[d], Dp[d + 1]):
                    fprev[Di[k]] += Dx[k] * mu[d]
                for k in range(n_dof):
                    zsp[k] += c1 * ZDT[d, k] * mu[d]
        for k in range(n_dof):
            za[k] = a0 * (zsp[k] - up[k])
            zv[k] = vp[k] + gamma * dt * za[k]
            z[k] = zsp[k]
        _pan_correct(n, consts, Pinv, H, valid[s], owner[s], kc[s], zs[s], lamc, q, qv, qa,
                     qu, qvv, qs, Lprev, F, Y, NC, W)
        for j in range(spos.size):
            U[n, j] = z[spos[j]]
    return -1


@njit(cache=True)
def banded_inverse(cb):
    """The entries of ``K^-1`` inside the band of ``K = U^T U`` (``cb``: the upper banded
    Cholesky factor, LAPACK storage ``cb[b + i - j, j] = U[i, j]``), in the same storage.

    Takahashi's recurrence from the last row up: ``Z_ij = (delta_ij / U_ii - sum_{k>i}
    U_ik Z_kj) / U_ii`` for ``j >= i``; every ``Z_kj`` it needs lies in the band, so the
    cost is ``n b^2``.
    """
    b = cb.shape[0] - 1
    n = cb.shape[1]
    Z = np.zeros_like(cb)
    for i in range(n - 1, -1, -1):
        uii = cb[b, i]
        top = min(n - 1, i + b)
        for j in range(top, i - 1, -1):
            acc = 0.0
            for k in range(i + 1, top + 1):
                # Z_kj for k, j in (i, i + b]: stored at (min, max)
                lo, hi = (k, j) if k <= j else (j, k)
                acc += cb[b + i - k, k] * Z[b + lo - hi, hi]
            Z[b + i - j, j] = ((1.0 / uii if j == i else 0.0) - acc) / uii
    return Z


@njit(cache=True)
def pair_dots(phi, a, b, scale):
    """``sum_k phi[a_p, k] phi[b_p, k] scale_k`` for every pair ``p``."""
    out = np.zeros(a.size)
    for p in range(a.size):
        acc = 0.0
        for k in range(scale.size):
            acc += phi[a[p], k] * phi[b[p], k] * scale[k]
        out[p] = acc
    return out
