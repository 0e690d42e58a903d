"""The checks stored with a reduced body (FEMBS-style): the body against the full model.

* frequencies: the body's free-interface frequencies below ``fmax`` against the full
  model's, mode by mode in order (:func:`index_error`), and with the interface held
  against the fixed-interface (Craig-Bampton) modes;
* mode shapes: the body's modes expanded to the full DOF paired with the full modes by
  the modal assurance criterion (:mod:`solvers.mac`), and the mass-weighted fraction of
  each full mode in the span of the body's modes (a cluster of near-equal modes may be
  rotated in it, so a low pair MAC there is no error);
* mass: total, centre of mass and inertia tensor from the body's node masses;
* static deflection under vertical unit loads at the contact wire's survey points;
* for a body regulated over a tension range, its frequencies at the range's scales
  against the full regulated line's, and the leave-one-out interpolation estimate;
* the Rayleigh damping its exported damping matrices carry across a band.

Each function returns a plain ``{name: value}`` of numbers and arrays (SI units, Hz);
a body takes them as new checks with :meth:`catenary_io.body.ReducedBody.with_checks`.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from catenary_io.body import ReducedBody, rayleigh_coefficients, rayleigh_ratio
from catenary_io.errors import InputError
from catenary_io.model import Model
from catenary_io.results import StaticResult
from solvers.assembly import Assembly
from solvers.mac import mac_matrix, pair_modes
from solvers.modes import eigen_by_parts, tangent_system
from solvers.reduction import static_deflection_check

MAC_MODES = 500  # modes paired by MAC in the checks (the Hungarian pairing is cubic)


def contact_wire_points(model: Model, nodes=None) -> np.ndarray:
    """Node ids of the survey points on a contact wire (where the static checks load
    the line), sorted; ``nodes``: only those among these ids."""
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire], bool)
    on = np.unique(pts.node[cw])
    return on if nodes is None else np.intersect1d(nodes, on)


def index_error(reduced: np.ndarray, full: np.ndarray) -> float:
    """Largest relative error of the body's frequencies ``reduced`` against the full
    model's ``full``, mode by mode in order; a body with fewer modes misses some: inf."""
    if not len(full):
        return 0.0
    if len(reduced) != len(full):
        return float(np.inf)
    return float(np.max(np.abs(reduced / full - 1)))


def body_checks(body: ReducedBody, model: Model, asm: Assembly, static: StaticResult, full,
                fmax: float, stiffness_change=None) -> dict:
    """The checks of a body against the full model ``full`` (a ModesResult, at least to
    ``fmax`` [Hz]):

    * ``max_frequency_error``: free-interface frequencies below ``fmax``, by index;
    * ``fixed_interface_frequency_error``: the body with its interface held against the
      full model's fixed-interface modes below ``fmax`` (the CB modes themselves);
    * ``mac_min`` / ``mac_below_0_9``: the body's modes below ``fmax`` expanded to the
      full DOF, paired with the full modes by best MAC (first ``MAC_MODES``); and
      ``subspace_min``: the least fraction (mass-weighted) of a full mode that lies in the
      span of the body's modes below ``fmax`` (1 when every full mode is represented);
    * ``mass``, ``mass_error`` (against the model's total mass), ``centre_of_mass`` [m]
      and ``inertia`` (about it) [kg m^2] from the body's node masses and positions;
    * ``static_deflection_error``: vertical unit loads at the contact wire's survey
      points, the body's deflection there against the full tangent solution.

    ``stiffness_change``: what a body reduced with the contact wire's exact bending adds to
    the tangent (:func:`solvers.dynamics.bending_change_at`), so the static check is
    against that line; ``full`` must then be that line's modes as well."""
    f_full = full.frequencies[full.frequencies < fmax]
    red, q = _lowest_modes(body, len(f_full))
    out = {"full_modes_below_fmax": int(len(f_full)), "fmax_hz": fmax,
           "max_frequency_error": index_error(red, f_full),
           "fixed_interface_frequency_error": _fixed_interface_error(body, fmax)}
    out.update(_shape_checks(body, asm, full, q, len(f_full)))
    out.update(mass_checks(body, model))
    out.update(_static_checks(body, model, asm, static, stiffness_change))
    return out


def _lowest_modes(body: ReducedBody, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The body's ``n`` lowest elastic frequencies [Hz] and their reduced shapes, solved
    once for the frequency check and the MAC."""
    n_b = len(body.interface_dofs)
    lam, q = la.eigh(body.K, body.M, subset_by_index=(0, min(body.size, n + n_b) - 1))
    q = q[:, lam > 0][:, :n]
    return np.sqrt(lam[lam > 0][:n]) / (2 * np.pi), q


def _fixed_interface_error(body: ReducedBody, fmax: float) -> float:
    """The body with its interface held against its own fixed-interface modes below
    ``fmax`` (those of the full model's interior)."""
    fixed = body.frequencies(fixed=np.arange(len(body.interface_dofs)))
    cb = body.fixed_interface_hz[body.fixed_interface_hz < fmax]
    return float(np.max(np.abs(fixed[:len(cb)] / cb - 1))) if len(cb) else 0.0


def _shape_checks(body: ReducedBody, asm: Assembly, full, q: np.ndarray, n: int) -> dict:
    """MAC pairing of the body's modes ``q`` (reduced) with the first of the full
    model's ``n`` modes below ``fmax``, and the fraction of each in the body's span."""
    k = min(n, MAC_MODES, q.shape[1])
    if not k:
        return {}
    mine = body.basis @ q[:, :k]
    theirs = full.shapes[:k].reshape(k, -1)[:, body.free_dofs].T
    macs = np.array([m for _, _, m in pair_modes(mac_matrix(theirs, mine))])
    M_theirs = asm.M[body.free_dofs][:, body.free_dofs] @ theirs
    captured = ((mine.T @ M_theirs) ** 2).sum(axis=0) / np.einsum("ik,ik->k", theirs,
                                                                     M_theirs)
    return {"mac_min": float(macs.min()), "mac_below_0_9": int(np.sum(macs < 0.9)),
            "mac_modes": int(k), "subspace_min": float(captured.min())}


def mass_checks(body: ReducedBody, model: Model) -> dict:
    """The body's ``mass`` [kg] and how far it is from the model's (``mass_error``), its
    ``centre_of_mass`` [m] and ``inertia`` about it [kg m^2], from its node masses."""
    m = np.asarray(body.node_mass, float)
    x = np.asarray(body.xyz, float)
    total = float(m.sum())
    c = (m[:, None] * x).sum(axis=0) / total
    r = x - c
    inertia = np.einsum("n,nij->ij", m, np.einsum("ni,ni->n", r, r)[:, None, None]
                        * np.eye(3)[None] - r[:, :, None] * r[:, None, :])
    return {"mass": total, "mass_error": abs(total / model.total_mass() - 1),
            "centre_of_mass": c, "inertia": inertia}


def _static_checks(body: ReducedBody, model: Model, asm: Assembly,
                   static: StaticResult, stiffness_change=None) -> dict:
    """The body's vertical deflection under unit loads at the contact wire's survey
    points against the full tangent solution (none without such points)."""
    load = contact_wire_points(model)
    if not len(load):
        return {}
    K, _ = tangent_system(asm, static, stiffness_change)
    where = np.full(asm.n, -1)
    where[asm.dof.free] = np.arange(len(asm.dof.free))
    rows = where[6 * model.nodes.index(load) + 2]
    rows = rows[rows >= 0]
    if not len(rows):
        return {}
    return {"static_deflection_error": static_deflection_check(body, K, rows),
            "static_load_points": int(len(rows))}


def regulated_checks(body: ReducedBody, samples, scales, fmax: float) -> dict:
    """Checks of a body regulated over a tension range: at each of ``scales`` (the range
    asked, a sample each) the body's free-interface frequencies below ``fmax`` against the
    full regulated line's (``samples``: ``[(scale, K, M, droppers)]``), by index; and the
    leave-one-out interpolation estimate (:meth:`ReducedBody.interpolation_check`)."""
    errors = []
    at = {round(s, 12): (K, M) for s, K, M, _ in samples}
    for s in scales:
        if float(s) == 1.0 or round(float(s), 12) not in at:
            continue
        K, M = at[round(float(s), 12)]
        lam = np.sort(np.concatenate([v for _, v, _ in eigen_by_parts(
            K, M, -1.0, (2 * np.pi * fmax) ** 2)]))
        full = np.sqrt(np.maximum(lam, 0)) / (2 * np.pi)
        red = body.frequencies(body.tensions * s)
        errors.append(index_error(red[red > 0][: len(full)], full))
    return {"regulated_scales": np.asarray(body.sample_scales, float),
            "regulated_check_scales": np.asarray([s for s in scales if float(s) != 1.0],
                                                 float),
            "regulated_frequency_errors": np.asarray(errors, float),
            "tension_interpolation_error": body.interpolation_check(fmax)}


def damping_checks(ratio: float, band: tuple[float, float]) -> dict:
    """What Rayleigh damping of ``ratio`` at the two frequencies of ``band`` [Hz] gives
    across the band: its coefficients, and its lowest ratio and where (between them)."""
    f1, f2 = (float(f) for f in band)
    if not (0 < f1 < f2) or not np.isfinite(f2) or not (0 <= ratio < 1):
        raise InputError(f"damping {ratio} in the band {f1}-{f2} Hz: expected a ratio in "
                         "[0, 1) and two frequencies 0 < f1 < f2")
    a, b = rayleigh_coefficients(ratio, f1, f2)
    f_min = float(np.sqrt(a / b) / (2 * np.pi)) if b > 0 else f2
    return {"damping_ratio": ratio, "damping_band_hz": np.array([f1, f2]),
            "damping_alpha": a, "damping_beta": b, "damping_min_ratio":
            float(rayleigh_ratio(a, b, f_min)) if b > 0 else ratio, "damping_min_hz": f_min}


def damping_band(frequencies: np.ndarray, fmax: float, band=None) -> tuple[float, float]:
    """The band where the damping ratio holds: ``band`` when given, else the first
    positive of ``frequencies`` [Hz] (the line's first mode) to ``fmax``."""
    return band or (float(frequencies[frequencies > 0][0]), fmax)


def line_checks(body: ReducedBody, model: Model, asm: Assembly, static: StaticResult, full,
                fmax: float, *, tension_range=(), samples=None, damping: float = 0.02,
                band=None, stiffness_change=None) -> dict:
    """Every check of a line's body, in the order the body file lists them:
    :func:`body_checks` against ``full``, the ``tension_scales`` it was reduced for,
    :func:`regulated_checks` on its ``samples``, and :func:`damping_checks` of ``damping``
    in ``band`` (default :func:`damping_band` of the full modes)."""
    out = body_checks(body, model, asm, static, full, fmax, stiffness_change)
    if len(tension_range):
        out["tension_scales"] = np.asarray(tension_range, float)
    if samples:
        out.update(regulated_checks(body, samples, tension_range, fmax))
    out.update(damping_checks(damping, damping_band(full.frequencies, fmax, band)))
    return out
