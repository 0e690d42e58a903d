"""Symmetric banded LDL^T factorisation (no pivoting), compiled: inertia counts and the
shift-invert solves of the eigen-solver.

A line's matrices are narrow-banded after a reverse Cuthill-McKee ordering (half-bandwidth
12 for a planar line, a few tens in 3D). ``K - sigma M`` is symmetric indefinite; its
``L D L^T`` factorisation without pivoting gives Sylvester's inertia directly (the number
of negative ``D`` is the number of eigenvalues below ``sigma``, the count SuperLU gave
before with the same no-pivoting rule) and solves at ``O(n w)`` per right-hand side, a
block of right-hand sides in one pass. Without pivoting a pivot can be small when the
shift lies very near an eigenvalue of a leading block; the eigen-solver checks every
eigenpair's residual and falls back to a pivoting LU when a slice does not converge.

The loops are serial (no ``parallel=True``: a solve at ``O(n w)`` is too short to share),
so numba's thread layer and ``NUMBA_NUM_THREADS`` play no part; the threads around them
are :mod:`solvers.threads`'s.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit

from catenary_io.errors import SolverError
from solvers.ordering import rcm_band

# reassociation and fused multiply-adds only (vectorised loops); no assumption that values
# are finite: a failed factorisation must still show as inf or NaN in D
FAST = {"reassoc", "contract"}


@njit(cache=True, fastmath=FAST)
def _factor(B):
    """In place: ``B[i, k] = A[i, i - k]`` (k = 0..w) becomes ``L[i, i - k]`` for k >= 1 and
    ``D[i]`` at k = 0."""
    n, w1 = B.shape
    w = w1 - 1
    t = np.empty(w1)
    for i in range(n):
        j0 = max(0, i - w)
        for j in range(j0, i):
            s = B[i, i - j]
            lo = max(j0, j - w)
            for m in range(lo, j):
                s -= t[m - j0] * B[j, j - m]
            t[j - j0] = s  # L[i, j] * D[j]
            B[i, i - j] = s / B[j, 0]
        d = B[i, 0]
        for j in range(j0, i):
            d -= t[j - j0] * B[i, i - j]
        B[i, 0] = d


@njit(cache=True)
def _solve(B, X):
    """In place ``X <- (L D L^T)^-1 X`` for ``X`` of shape ``(n, r)``."""
    n, w1 = B.shape
    w = w1 - 1
    r = X.shape[1]
    for i in range(n):
        for j in range(max(0, i - w), i):
            c = B[i, i - j]
            for k in range(r):
                X[i, k] -= c * X[j, k]
    for i in range(n):
        c = 1.0 / B[i, 0]
        for k in range(r):
            X[i, k] *= c
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, min(n, i + w + 1)):
            c = B[j, j - i]
            for k in range(r):
                X[i, k] -= c * X[j, k]


@njit(cache=True)
def _columns_as_rows(B):
    """``Lt[i, k] = L[i + k, i]``: the band's columns stored as rows."""
    n, w1 = B.shape
    Lt = np.zeros_like(B)
    for j in range(n):
        for k in range(1, min(w1 - 1, n - 1 - j) + 1):
            Lt[j, k] = B[j + k, k]
    return Lt


@njit(cache=True, fastmath=FAST)
def _solve_gather(B, Lt, q, d, y):
    """``d * z[q]`` with ``z = (L D L^T)^-1 s``, ``s[q] = d * y`` (zero elsewhere): one
    right-hand side given and returned on the rows ``q`` of the band order. Both passes
    are column updates over contiguous rows of ``Lt`` and ``B`` (no dependent sums; on a
    3D line's band the solve is bound by reading the factor once per pass)."""
    n, w1 = B.shape
    w = w1 - 1
    z = np.zeros(n)
    for j in range(q.size):
        z[q[j]] = d[j] * y[j]
    for i in range(n):
        zi = z[i]
        m = min(w, n - 1 - i)
        zz = z[i + 1:i + 1 + m]
        ll = Lt[i, 1:1 + m]
        for k in range(m):
            zz[k] -= ll[k] * zi
    for i in range(n):
        z[i] /= B[i, 0]
    for i in range(n - 1, -1, -1):
        zi = z[i]
        for k in range(1, min(w, i) + 1):
            z[i - k] -= B[i, k] * zi
    out = np.empty(q.size)
    for j in range(q.size):
        out[j] = d[j] * z[q[j]]
    return out


class ShiftedBand:
    """``K - sigma M`` in band storage after one reverse Cuthill-McKee ordering of the
    pattern of ``K + M``; :meth:`factor` gives the LDL^T at any shift. ``width`` is known
    at once; the band arrays are built on the first factorisation (a caller that finds
    the band too wide never pays for them)."""

    def __init__(self, K: sp.spmatrix, M: sp.spmatrix):
        self._KM = K.tocsr(), M.tocsr()
        self.n = K.shape[0]
        self.perm, _, self.width = rcm_band(abs(self._KM[0]) + abs(self._KM[1]))
        self._bands = None
        self._inv = np.empty(self.n, dtype=np.int64)  # band position of each DOF
        self._inv[self.perm] = np.arange(self.n)

    def _band(self, A: sp.coo_matrix) -> np.ndarray:
        B = np.zeros((self.n, self.width + 1))
        low = A.row >= A.col
        np.add.at(B, (A.row[low], A.row[low] - A.col[low]), A.data[low])
        return B

    def factor(self, sigma: float) -> BandLDL:
        if self._bands is None:
            p = self.perm
            self._bands = tuple(self._band(A[p][:, p].tocoo()) for A in self._KM)
        Kb, Mb = self._bands
        B = Kb - sigma * Mb
        _factor(B)
        d = B[:, 0]
        if not np.all(np.isfinite(d)) or np.any(d == 0.0):
            raise SolverError(f"LDL^T factorisation of K - sigma M failed at sigma = "
                              f"{sigma:.6g}: the shift is an eigenvalue")
        return BandLDL(B, self.perm, self._inv)


class BandLDL:
    """A factorised ``K - sigma M``: ``negatives`` (the inertia count) and ``solve``."""

    def __init__(self, B: np.ndarray, perm: np.ndarray, inv: np.ndarray):
        self._B = B
        self._perm = perm
        self._inv = inv
        self._Lt_cache = None  # the columns as rows, made on the first solve (a count
        # needs only D)
        self.negatives = int(np.count_nonzero(B[:, 0] < 0))

    @property
    def _Lt(self) -> np.ndarray:
        if self._Lt_cache is None:
            self._Lt_cache = _columns_as_rows(self._B)
        return self._Lt_cache

    def scaled_solver(self, rows: np.ndarray, d: np.ndarray):
        """``y -> d * [(K - sigma M)^-1 (D d y)]_rows``: the operator of the standard form
        on the DOF ``rows`` with the scaling ``d`` (``D`` puts ``d * y`` on ``rows``)."""
        q = np.ascontiguousarray(self._inv[rows])
        d = np.ascontiguousarray(d, dtype=float)
        B, Lt = self._B, self._Lt
        return lambda y: _solve_gather(B, Lt, q, d, np.ascontiguousarray(y, dtype=float))

    def solve(self, x: np.ndarray) -> np.ndarray:
        """``(K - sigma M)^-1 x`` for a vector or an ``(n, r)`` block."""
        if x.ndim == 1:
            return _solve_gather(self._B, self._Lt, self._inv, np.ones(len(x)),
                                 np.ascontiguousarray(x, dtype=float))
        X = np.ascontiguousarray(x.reshape(len(x), -1)[self._perm], dtype=float)
        _solve(self._B, X)
        out = np.empty_like(X)
        out[self._perm] = X
        return out
