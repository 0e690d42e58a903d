"""Samples of a line regulated at other tensions, and their interpolation.

A body *regulated* over a tension range (``craig_bampton(..., regulated=True)``) carries
the reduced matrices of the line form-found again at sample tension scales ``s``
(:func:`solvers.formfinding.regulated`), on one basis. Between samples:

* the stiffness of the wires goes as ``s K_1 + K_0 + K_-1 / s + K_-2 / s^2`` (geometric
  part with the tension; elastic part with the messenger's slope ~ 1/s, squared), i.e.
  ``s`` times a cubic in ``1/s``: that cubic through the four samples nearest in ``1/s``
  (exact for a constant mass too);
* the droppers are kept apart (:class:`Droppers`): their tangent
  ``k e e^T + N / l (I - e e^T)`` has ``k = EA / L0`` and ``N / l`` going as one over the
  dropper's length, which no polynomial in ``1/s`` follows once a dropper gets short
  (Re200 at 0.6 T: a 0.27 m dropper's stiffness interpolated 8.6 % off put the
  frequencies 22 % off; with the droppers apart 0.01 %). Their lengths, forces and axes
  are smooth in ``1/s`` and are what is interpolated.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from catenary_io.errors import ConvergenceError, InputError
from catenary_io.model import Model
from solvers.assembly import Assembly, axial_state, internal_force, prepare

log = logging.getLogger(__name__)
SAMPLE_STEP = 0.125  # spacing in 1 / (tension scale) of a regulated body's samples
SAMPLE_POINTS = 4  # samples interpolated between (a cubic in 1 / scale)


def weights(scales: np.ndarray, scale: float, use=None, times_s: bool = True) -> np.ndarray:
    """Interpolation weights of the samples at ``scales`` for ``scale``: the cubic in
    ``1/s`` through the four samples nearest in ``1/s`` among ``use`` (indices; default
    all), times ``s`` when ``times_s`` (see the module docstring)."""
    lo, hi = scales[0], scales[-1]
    if not lo * (1 - 1e-9) <= scale <= hi * (1 + 1e-9):
        raise InputError(f"tension scale {scale:g} is outside the range the body was "
                         f"regulated for ({lo:g} to {hi:g})")
    use = np.arange(len(scales)) if use is None else np.asarray(use)
    u = 1.0 / scales
    near = use[np.argsort(np.abs(u[use] - 1.0 / scale), kind="stable")[:SAMPLE_POINTS]]
    w = np.zeros(len(scales))
    for i in near:
        others = near[near != i]
        w[i] = np.prod((1.0 / scale - u[others]) / (u[i] - u[others]))
        if times_s:
            w[i] *= scale / scales[i]
    return w


def regulated_scales(tension_scales, step: float = SAMPLE_STEP) -> np.ndarray:
    """Sample scales (ascending) covering ``min(tension_scales, 1)`` to
    ``max(tension_scales, 1)``, evenly spaced in ``1/scale`` at most ``step`` apart (denser
    at low tension, where the sag changes fastest), with 1 and the scales asked among
    them."""
    x = np.asarray(tension_scales, float)
    if not len(x) or np.any(~(x > 0)):
        raise InputError(f"tension scales must be positive numbers, not {list(x)}")
    u_lo, u_hi = 1.0 / max(x.max(), 1.0), 1.0 / min(x.min(), 1.0)
    below = np.linspace(u_lo, 1.0, int(np.ceil((1.0 - u_lo) / step - 1e-9)) + 1)
    above = np.linspace(1.0, u_hi, int(np.ceil((u_hi - 1.0) / step - 1e-9)) + 1)
    grid = np.union1d(1.0 / np.concatenate([above[::-1], below[-2::-1]]), x)
    return grid[np.append(True, np.diff(np.log(grid)) > 1e-9)]  # the scales asked among them


def dropper_state(asm: Assembly, u: np.ndarray) -> dict:
    """The droppers' unstressed lengths ``L0``, lengths ``length`` [m], axial forces ``N``
    [N] and unit axes ``axis`` (bottom to top as the elements run) at displacements ``u``."""
    drop = np.flatnonzero(asm.tension_only)
    x = asm.X + u.reshape(-1, 6)[:, :3]
    d = x[asm.ends[drop, 1]] - x[asm.ends[drop, 0]]
    length = np.linalg.norm(d, axis=1)
    N, _, _ = axial_state(asm, u, asm.unstressed, tangent=False)
    return {"L0": asm.unstressed[drop].copy(), "length": length, "N": N[drop],
            "axis": d / length[:, None]}


def dropper_rows(asm: Assembly, free: np.ndarray) -> np.ndarray:
    """``(d, 2, 3)`` free-DOF rows of each dropper's end translations (-1: constrained)."""
    where = np.full(asm.n, -1)
    where[free] = np.arange(len(free))
    ends = asm.ends[np.flatnonzero(asm.tension_only)]
    return where[6 * ends[:, :, None] + np.arange(3)[None, None, :]]


@dataclass(frozen=True)
class Droppers:
    """The droppers of a regulated body: reduced end-translation differences ``C``
    ``(d, 3, r)`` (second end less first), ``EA`` and given stiffness ``k_given`` (NaN:
    ``EA / L0`` applies) ``(d,)``, and per sample ``(s, d)`` their ``L0``, ``length``,
    ``N`` and ``(s, d, 3)`` ``axis``."""

    C: np.ndarray
    EA: np.ndarray
    k_given: np.ndarray
    L0: np.ndarray
    length: np.ndarray
    N: np.ndarray
    axis: np.ndarray

    @classmethod
    def build(cls, basis: np.ndarray, rows: np.ndarray, asm: Assembly, states) -> Droppers:
        drop = np.flatnonzero(asm.tension_only)
        padded = np.vstack([basis, np.zeros((1, basis.shape[1]))])  # row -1: constrained
        C = padded[rows[:, 1]] - padded[rows[:, 0]]
        return cls(C, asm.axial_rigidity[drop].copy(), asm.dropper_stiffness[drop].copy(),
                   *(np.array([st[k] for st in states]) for k in ("L0", "length", "N",
                                                                  "axis")))

    def tangent(self, L0, length, N, axis) -> np.ndarray:
        """Reduced tangent ``sum_d k e e^T + N / l (I - e e^T)`` of the droppers in that
        state (a slack one, ``N <= 0``, adds nothing)."""
        taut = N > 0
        k = np.where(taut, np.where(np.isnan(self.k_given), self.EA / L0, self.k_given), 0.0)
        beta = np.where(taut, N / length, 0.0)
        b = np.einsum("dkr,dk->dr", self.C, axis)
        C2 = self.C.reshape(-1, self.C.shape[2])
        return (b.T * (k - beta)) @ b + (C2.T * np.repeat(beta, 3)) @ C2

    def at_sample(self, i: int) -> np.ndarray:
        return self.tangent(self.L0[i], self.length[i], self.N[i], self.axis[i])

    def interpolated(self, scales: np.ndarray, scale: float, use=None) -> np.ndarray:
        """The tangent at ``scale`` from the samples' states: lengths and axes as cubics
        in ``1/s``, forces (weight share plus the presag's share of the tension) as ``s``
        times one."""
        w = weights(scales, scale, use, times_s=False)
        ws = weights(scales, scale, use, times_s=True)
        axis = np.tensordot(w, self.axis, axes=1)
        axis /= np.linalg.norm(axis, axis=1)[:, None]
        return self.tangent(w @ self.L0, w @ self.length, ws @ self.N, axis)


def regulated_samples(model: Model, scales, free: np.ndarray, mass: str = "mixed"):
    """``[(scale, K, M, dropper state)]``: free-DOF tangent stiffness and mass of ``model``
    regulated at each of ``scales`` other than 1 (form-found again; see
    :func:`solvers.formfinding.regulated`), and :func:`dropper_state` there."""
    from solvers.formfinding import regulated

    if not len(model.points):
        raise InputError("a body regulated at other tensions needs a line with survey "
                         "points to form-find (the contact wire's target heights)")
    out = []
    for s in scales:
        if s == 1.0:
            continue
        t = time.perf_counter()
        try:
            ff = regulated(model, float(s))
        except ConvergenceError as exc:
            raise InputError(f"the line cannot be regulated at {s:.3g} T ({exc}): narrow "
                             f"the tension range") from None
        asm = prepare(ff.model, mass=mass)
        if not np.array_equal(asm.dof.free, free):
            raise InputError(f"the line regulated at {s:g} T has other free DOF")
        u = ff.static.final.reshape(-1)
        _, _, K = internal_force(asm, u, asm.unstressed)
        out.append((float(s), K[free][:, free].tocsc(), asm.M[free][:, free].tocsc(),
                    dropper_state(asm, u)))
        log.info("regulated at %.3g T (droppers found again) in %.1f s", s,
                 time.perf_counter() - t)
    return out
