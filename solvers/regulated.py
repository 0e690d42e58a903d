"""Samples of a line regulated at other tensions: their scales, the line form-found again
at each (:func:`solvers.formfinding.regulated`), its droppers' state there, and the
droppers of a regulated body. How a body interpolates between the samples (and why the
droppers are kept apart): :mod:`catenary_io.body`, where :class:`Droppers` and
:func:`weights` live (imported here as well, their old home).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from catenary_io.body import SAMPLE_POINTS, Droppers, weights  # noqa: F401 (old home)
from catenary_io.errors import ConvergenceError, InputError
from catenary_io.model import Model
from solvers.assembly import Assembly, axial_state, internal_force, prepare

log = logging.getLogger(__name__)
SAMPLE_STEP = 0.125  # spacing in 1 / (tension scale) of a regulated body's samples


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


def build_droppers(basis: np.ndarray, rows: np.ndarray, asm: Assembly, states) -> Droppers:
    """The :class:`Droppers` of a body on ``basis`` ``(n_free, r)``: ``rows`` from
    :func:`dropper_rows`, ``states`` the :func:`dropper_state` of each sample."""
    drop = np.flatnonzero(asm.tension_only)
    padded = np.vstack([basis, np.zeros((1, basis.shape[1]))])  # row -1: constrained
    C = padded[rows[:, 1]] - padded[rows[:, 0]]
    return Droppers(C, asm.axial_rigidity[drop].copy(), asm.dropper_stiffness[drop].copy(),
                    *(np.array([st[k] for st in states]) for k in ("L0", "length", "N",
                                                                   "axis")))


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
