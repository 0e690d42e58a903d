"""The pantograph running on a reduced body or on a chain of bodies.

A Craig-Bampton body (or the joined chain, :class:`solvers.chain.Chain`) is a linear system
in its reduced coordinates ``q``: ``M q'' + C q' + K q = f``, with ``C = a M + b K`` the
line's Rayleigh damping. The pantograph sees it through the line's track
(:class:`catenary_io.track.Track`):

* the contact wires: each node's (uz, ry) is a row of the body's basis, so the wire's
  deflection at a contact point is the full engine's interpolation (the exact
  tensioned-beam shape functions, with the element's local compliance under the load)
  applied to those rows: a contact force ``F`` at ``x`` is the reduced force
  ``F w(x)^T B_e`` and the wire's height there ``z_s(x) + w(x)^T B_e q``;
* the droppers: their elongation vectors along the equilibrium chords become reduced
  rows ``D_r = B^T D``, so they slacken as on the line, wherever the body keeps the motion
  of their ends (with attachment vectors at the droppers, exactly in statics);
* the steady arms' uplift is recorded through their rows the same way.

The body is integrated in its own normal modes (the reduced eigenproblem), so the modal
engine's compiled loop (:mod:`solvers.time_loop`) runs it unchanged: all of them
(``f_cut=None``: the body exactly), or those below ``f_cut`` with the residual static
flexibility of the rest at the contact and the droppers, as the modal engine does on the
line (``K^-1`` from a factorisation of the reduced stiffness).

What a body cannot represent is refused: a track DOF the body holds no row for (a body
reduced without those nodes), a run outside the body's contact wires, a time step too
coarse for the body's highest fixed-interface mode (:data:`STEPS_PER_PERIOD`).

:class:`BodyLine` implements :class:`solvers.engine.InteractionLine` and
:class:`BodyEngine` :class:`solvers.engine.InteractionEngine`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from catenary_io.body import Chain
from catenary_io.errors import InputError, Problem, SolverError
from catenary_io.model import POINT_ROLES, Model
from catenary_io.track import Track, WireTrack
from solvers.dynamics import ContactWire, Integrator, LinearLine, ModalEngine

log = logging.getLogger(__name__)
STEPS_PER_PERIOD = 20  # HHT's period error at 20 steps a period is about 0.4 %
DENSE_LIMIT = 12000  # reduced size up to which the modes come from one dense solve (a
# chain of 10 831 coordinates: 150-170 s on 2 cores; beyond, sparse shift-invert by parts)


#: survey-point roles on the contact wire that get attachment vectors by default: every
#: point a pantograph passes that holds something (the static checks load these points)
CONTACT_POINT_ROLES = ("dropper", "steady_arm", "support", "stitch_end")


def check_attachment_roles(roles) -> None:
    """Refuse a role :func:`interaction_attachment` does not know (a typo would otherwise
    build a body without those attachment vectors, silently)."""
    unknown = sorted(set(roles) - set(POINT_ROLES) - {"contact_wire"})
    if unknown:
        raise InputError(Problem(
            f"unknown attachment role {', '.join(unknown)} (expected survey-point roles "
            f"{', '.join(POINT_ROLES)}, or contact_wire: every contact-wire node)",
            field="--attachment"))


def interaction_attachment(model: Model, roles=CONTACT_POINT_ROLES) -> np.ndarray:
    """Node ids for attachment vectors that make a body fit for a pantograph run: the
    contact wire's survey points with ``roles``, both ends of every dropper element
    (``dropper`` among ``roles``; a deck read back has elements but no survey points) and
    every node of the contact wires (``contact_wire`` among ``roles``).

    Without the droppers' upper ends a slackening dropper's compliance is wrong: EN 50318
    at 250 km/h (1 m elements, modes to 50 Hz) had its contact force's standard deviation
    20 % above the full engine's with the contact-wire points alone, 4 % with both ends.
    With fixed-interface modes to 2.5 x 20 Hz and the droppers' ends alone, EN 50318
    (0.25 m elements) had sigma at 250 km/h 2.2 % and the maximum at 300 km/h 3.0 % below
    the full engine's; with every contact-wire node as well, every quantity within 0.4 %.
    The line's static vertical flexibility is then exact at every contact-wire node, and
    the contact wire's dynamics above the kept modes is carried by those static shapes
    (a Ritz basis: its other DOF and its mass are still reduced). Some of the nodes only
    is worse than none: every second or fourth node put the minimum at 300 km/h 8-9 %
    low."""
    check_attachment_roles(roles)
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire], bool)
    nodes = [pts.node[cw & np.isin(pts.role, list(roles))]]
    if "dropper" in roles:
        nodes.append(model.elements.nodes[model.element_roles == "dropper"].reshape(-1))
    if "contact_wire" in roles:
        nodes.append(model.elements.nodes[model.element_roles == "contact_wire"].reshape(-1))
    return np.unique(np.concatenate(nodes).astype(np.int64))


def track_of(line: LinearLine) -> Track:
    """The track of a linearised line, its DOF named by key ``6 * node id + component``."""
    ids = line.model.nodes.ids
    key = ids[line.free // 6] * 6 + line.free % 6

    def keys(rows):
        rows = np.asarray(rows)
        return np.where(rows >= 0, key[np.maximum(rows, 0)], -1)

    wires = tuple(WireTrack(w.name, w.section, w.x, w.z, w.slope, keys(w.dofs), w.shape, w.k,
                            w.h, w.green) for w in line.wires)
    D = line.D.tocoo()
    return Track(line.model.name, wires, key[D.row], D.col.astype(np.int64), D.data,
                 np.asarray(line.N0, float), np.asarray(line.k_dropper, float),
                 keys(line.support_dofs), np.asarray(line.support_x, float),
                 tuple(line.support_names), tuple(float(v) for v in line.rayleigh))


@dataclass(frozen=True)
class BodyLine:
    """A body or chain with its track, in the shape the interaction reads a line in:
    ``O (n_obs, n)`` maps the reduced coordinates to the track's DOF (the wires'
    ``dofs``, ``support_dofs`` index its rows), ``D (n, n_d)`` the droppers' reduced
    elongation vectors; ``f_top`` [Hz] the highest fixed-interface mode of its bodies.
    ``modes`` keeps what :class:`BodyEngine` solves once per cut-off (its eigenvalues and
    the modes' track and dropper rows), so runs on the same body share it."""

    name: str
    K: np.ndarray | sp.csr_matrix
    M: np.ndarray | sp.csr_matrix
    O: np.ndarray | sp.csr_matrix
    D: np.ndarray
    rayleigh: tuple[float, float]
    N0: np.ndarray
    k_dropper: np.ndarray
    wires: tuple[ContactWire, ...]
    support_dofs: np.ndarray
    support_x: np.ndarray
    support_names: tuple[str, ...]
    f_top: float
    bodies: int = 1
    modes: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def n(self) -> int:
        return self.K.shape[0]

    def spans(self) -> np.ndarray:
        return np.unique(np.round(self.support_x, 6))

    @property
    def extent(self) -> tuple[float, float]:
        return (min(float(w.x[0]) for w in self.wires), max(float(w.x[-1]) for w in self.wires))

    def check_run(self, dt: float, start, end, analysis) -> None:
        """Refuse a run the body cannot represent (see the module docstring)."""
        limit = 1.0 / (STEPS_PER_PERIOD * self.f_top) if self.f_top > 0 else math.inf
        if dt > limit:
            raise InputError(Problem(
                f"time step {dt:g} s is too coarse for the body's highest fixed-interface "
                f"mode ({self.f_top:.4g} Hz): {STEPS_PER_PERIOD} steps a period need "
                f"dt <= {limit:.3g} s", entity=self.name, field="--dt"))
        lo, hi = self.extent
        for label, value in (("start", start), ("end", end),
                             *((("analysis", v) for v in analysis) if analysis else ())):
            if value is not None and not lo <= value <= hi:
                raise InputError(Problem(
                    f"the {label} {value:g} m lies outside the body's contact wires "
                    f"({lo:.1f} to {hi:.1f} m): a body carries a pantograph only along the "
                    "line it was reduced from", entity=self.name))

    def in_modes(self, engine: str) -> bool:
        """A body runs in its modes whichever engine is named."""
        return True

    def make_engine(self, integrator: Integrator, engine: str, f_cut: float):
        """:class:`BodyEngine`: every mode ('full'), or those below ``f_cut`` [Hz] with the
        others' residual flexibility ('modal')."""
        return BodyEngine(self, integrator, f_cut if engine == "modal" else None)


def _body_keys(body) -> np.ndarray:
    return body.node_ids[body.free_dofs // 6] * 6 + body.free_dofs % 6


def _observation(bodies, maps, n: int, keys: np.ndarray, name: str, dense: bool):
    """``(len(keys), n)``: each key's basis row (from the first body holding it) in the
    assembled coordinates; InputError naming the first key no body holds."""
    done = np.zeros(len(keys), bool)
    rows, cols, vals = [], [], []
    out = np.zeros((len(keys), n)) if dense else None
    for b, idx in zip(bodies, maps, strict=True):
        bk = _body_keys(b)
        order = np.argsort(bk)
        at = np.clip(np.searchsorted(bk[order], keys), 0, len(bk) - 1)
        hit = (bk[order][at] == keys) & ~done
        r = order[at[hit]]
        done |= hit
        block = b.basis[r]
        if dense:
            out[np.ix_(np.where(hit)[0], idx)] = block
        else:
            rr, cc = np.nonzero(block)
            rows.append(np.where(hit)[0][rr])
            cols.append(idx[cc])
            vals.append(block[rr, cc])
    if not done.all():
        k = int(keys[np.argmin(done)])
        comp = "ux uy uz rx ry rz".split()[k % 6]
        raise InputError(Problem(
            f"holds no row for node {k // 6} {comp} ({int((~done).sum())} of the track's "
            f"{len(keys)} DOF are missing): reduce the line with its contact wires and "
            "droppers kept in the basis", entity=name))
    if dense:
        return out
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(len(keys), n))


def body_line(source, track: Track, *, name: str = "") -> BodyLine:
    """The body (:class:`catenary_io.body.ReducedBody`) or chain
    (:class:`catenary_io.body.Chain`) ``source`` with its ``track``."""
    chain = isinstance(source, Chain)
    if chain:
        maps, n, _ = source.coordinate_map()
        bodies = source.bodies
        K, M = source.assemble()
        f_top = max(float(np.max(b.fixed_interface_hz, initial=0.0)) for b in bodies)
    else:
        bodies, maps, n = (source,), [np.arange(source.size)], source.size
        K, M = source.K, source.M
        f_top = float(np.max(source.fixed_interface_hz, initial=0.0))
    name = name or track.model or "body"
    keys = track.keys()
    O = _observation(bodies, maps, n, keys, name, dense=not chain)
    def rows(k):
        """Rows of ``O`` of the keys ``k`` (``keys`` is sorted and holds every key >= 0)."""
        k = np.asarray(k, np.int64)
        at = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
        return np.where((k >= 0) & (keys[at] == k), at, -1)

    n_d = len(track.N0)
    Dobs = sp.csc_matrix((track.dropper_value, (rows(track.dropper_keys),
                                                track.dropper_index)), shape=(len(keys), n_d))
    D = np.asarray((O.T @ Dobs).todense() if chain else (Dobs.T @ O).T)
    wires = tuple(ContactWire(w.name, w.section, w.x, w.z, w.slope, rows(w.keys), w.shape,
                              w.k, w.h, w.green) for w in track.wires)
    return BodyLine(name, K, M, O, D, track.rayleigh, track.N0, track.k_dropper, wires,
                    rows(track.support_keys), track.support_x, track.support_names, f_top,
                    len(bodies))


class BodyEngine(ModalEngine):
    """A :class:`BodyLine` in its normal modes: all of them (``f_cut=None``), or those
    below ``f_cut`` [Hz] with the residual flexibility of the others."""

    kind = "body"

    def __init__(self, line: BodyLine, integ: Integrator, f_cut: float | None = None):
        t0 = time.perf_counter()
        self.line, self.integ = line, integ
        lam, self.phi, self.PhiD = _projected_modes(line, f_cut)
        self.lam, self.n = lam, len(lam)
        self.f_cut = f_cut if f_cut is not None else float(np.sqrt(lam[-1]) / (2 * np.pi))
        self.Dt = self.PhiD
        a, b = line.rayleigh
        al = integ.alpha
        self.c1 = 1 + al
        self.keff = integ.a0 + (1 + al) * (integ.a1 * (a + b * lam) + lam)
        self.Gdd = (self.PhiD / self.keff) @ self.PhiD.T
        self.residual = self.n < line.n
        if self.residual:
            self._solve = _factor(line.K, line.name)
            KinvD = self._solve(line.D) if line.D.shape[1] else np.zeros((line.n, 0))
            self._KinvD = _rows_times(line.O, KinvD)
            self.Gdd = self.Gdd + (line.D.T @ KinvD - (self.PhiD / lam) @ self.PhiD.T) / self.c1
        scale = 1.0 / self.keff - (1.0 / (self.c1 * lam) if self.residual else 0.0)
        self._dropper_weights = np.ascontiguousarray((self.PhiD * scale).T)
        self.setup_seconds = time.perf_counter() - t0
        log.info("body engine: %d of %d reduced coordinates' modes (to %.4g Hz)%s, %d "
                 "droppers (%.2f s)", self.n, line.n, self.f_cut,
                 " + residual flexibility" if self.residual else "", line.D.shape[1],
                 self.setup_seconds)

    def kinv(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``O K^-1 O^T`` at the row pairs ``(a, b)`` of the track's DOF."""
        cols, where = np.unique(b, return_inverse=True)
        Ob = self.line.O[cols]
        X = self._solve(np.asarray(Ob.T.todense() if sp.issparse(Ob) else Ob.T))
        Oa = self.line.O[a]
        Oa = np.asarray(Oa.todense()) if sp.issparse(Oa) else Oa
        return np.einsum("kn,nk->k", Oa, X[:, where])


def _projected_modes(line: BodyLine, f_cut: float | None):
    """``(lam, O psi, D^T psi)`` of the body's modes (below ``f_cut``), solved once per
    cut-off and kept in ``line.modes`` (the eigensolve is most of a run's cost)."""
    if f_cut not in line.modes:
        lam, psi = _modes(line.K, line.M, f_cut)
        if np.any(lam <= 0):
            raise SolverError(f"{line.name}: the body has a non-positive eigenvalue "
                              "(unrestrained or unstable)")
        line.modes[f_cut] = (lam, _rows_times(line.O, psi), line.D.T @ psi)
    return line.modes[f_cut]


def _modes(K, M, f_cut):
    """Mass-normalised eigenpairs of the reduced system (all, or below ``f_cut``)."""
    hi = (2 * math.pi * f_cut) ** 2 if f_cut is not None else None
    if not sp.issparse(K) or K.shape[0] <= DENSE_LIMIT:
        Kd = K.toarray() if sp.issparse(K) else K
        Md = M.toarray() if sp.issparse(M) else M
        try:
            # every pair by divide and conquer, then the cut-off: LAPACK's subset driver
            # (bisection and inverse iteration) took 1 706 s for the 10 265 modes below
            # 100 Hz of a 10 831-coordinate chain, whose modes come in clusters of near-equal
            # ones (one per span and band); divide and conquer took 150-170 s for all
            lam, psi = la.eigh(Kd, Md, driver="gvd")
        except la.LinAlgError as exc:
            raise SolverError(f"the body's eigenproblem failed ({exc}): is its mass "
                              "positive definite?") from None
        if hi is None:
            return lam, psi
        keep = int(np.searchsorted(lam, hi, side="right"))
        return lam[:keep], psi[:, :keep]
    if hi is None:
        raise InputError(Problem(f"a chain of {K.shape[0]} coordinates is integrated in its "
                                 "modes below a cut-off: give one (the modal engine, "
                                 "--engine modal --f-cut HZ)", field="--f-cut"))
    from solvers.modes import modes_below

    return modes_below(K, M, hi)


OBSERVATION_ROWS = 2000  # rows of a chain's observation matrix multiplied at once


def _rows_times(O, X: np.ndarray) -> np.ndarray:
    """``O X`` (C-ordered). A chain's ``O`` is sparse but each of its rows is dense over
    one body's coordinates: rows a block at a time, each block dense over the columns it
    uses, so the product is one matrix product per block (the sparse product of a 10 831-
    coordinate chain's 10 265 modes took 130 s, memory-bound)."""
    if not sp.issparse(O):
        return np.ascontiguousarray(O @ X)
    O = O.tocsr()
    out = np.empty((O.shape[0], X.shape[1]))
    for a in range(0, O.shape[0], OBSERVATION_ROWS):
        block = O[a:a + OBSERVATION_ROWS]
        cols = np.unique(block.indices)
        out[a:a + block.shape[0]] = block[:, cols].toarray() @ X[cols]
    return out


def _factor(K, name: str):
    """A solve with the reduced stiffness (sparse LU for a chain, Cholesky for a body)."""
    if sp.issparse(K):
        lu = sla.splu(K.tocsc())
        return lu.solve
    try:
        c = la.cho_factor(K)
    except la.LinAlgError:
        raise SolverError(f"{name}: the reduced stiffness is not positive definite") from None
    return lambda r: la.cho_solve(c, r)
