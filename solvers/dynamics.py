"""The prestressed line linearised about its static equilibrium, for time integration.

Dynamic displacements ``u`` are measured from the static equilibrium (form-found or
not). The line is linear about it, with the tangent stiffness ``K`` (material and
geometric stiffness of the tensions, bending, springs, every dropper taut), the mass ``M``
and Rayleigh damping ``C = a M + b K``; the one nonlinearity kept is the droppers'
slackening. A dropper's force is ``N = N0 + k delta`` with ``delta = d^T u`` its
elongation and ``N0`` its static force; when ``N`` would be negative the dropper is
slack, which adds the correction ``min(N, 0) d`` to the external forces (it cancels the
compression the linear model would carry).

Contact wires are seen by the pantograph through the element shape functions: on the
element under the contact point the vertical displacement is the beam's cubic Hermite
interpolation of the end deflections and slopes (``dw/dx = -ry``), so the wire moves
smoothly under a passing contact point and crossing a node makes no jump. The static
height is interpolated the same way with nodal slopes from the adjacent chords (a C1
cubic through the equilibrium nodes).

Two engines integrate the same equations:

* :class:`FullEngine`: every free DOF; the constant effective matrix of the time
  integrator is factored once (banded Cholesky after a reverse Cuthill-McKee ordering);
* :class:`ModalEngine`: the prestressed normal modes below a cut-off (modal
  superposition, exact when every mode is kept; the droppers' slackening and the contact
  act through the modes' values at the droppers and the contact wire, plus the truncated
  modes' static flexibility there): about 12x faster than real time on the EN 50318 case.

Both implement :class:`solvers.engine.InteractionEngine` (the line implements
:class:`solvers.engine.InteractionLine`); their time loops are compiled
(:mod:`solvers.time_loop`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla
from scipy.linalg.lapack import dpbtrs

from catenary_io.body import rayleigh_coefficients
from catenary_io.errors import InputError, SolverError
from catenary_io.model import Model
from catenary_io.results import StaticResult
from solvers import tension_beam as tb
from solvers.assembly import element_dofs, element_frames, internal_force, prepare, scatter
from solvers.engine import ContactTables, LoopState
from solvers.modes import modes_below, rcm_band
from solvers.tension_beam import KH_MIN, shape_functions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ContactWire:
    """A contact wire as the pantograph sees it: elements sorted along x.

    ``x`` ``(m + 1,)`` node abscissae at equilibrium; ``z``/``slope`` static height and
    slope at the nodes; ``dofs`` ``(m + 1, 2)`` free-DOF index of (uz, ry) of each node, -1
    where constrained.
    """

    name: str
    section: str
    x: np.ndarray
    z: np.ndarray
    slope: np.ndarray
    dofs: np.ndarray
    # exact tensioned-beam elements (solvers.tension_beam): per element shape-function
    # coefficients (m, 4, 4), k (m,), chord length (m,), clamped Green's function (m, G)
    shape: np.ndarray | None = None
    k: np.ndarray | None = None
    h: np.ndarray | None = None
    green: np.ndarray | None = None

    def locate_many(self, x: np.ndarray):
        """At every abscissa of ``x (k,)``: the element index ``e (k,)``, the weights of
        its dynamic DOF ``w (k, 4)`` (uz_a, ry_a, uz_b, ry_b), their free-DOF indices
        ``d (k, 4)`` (-1 where constrained), the static height ``z (k,)`` and the
        element's local compliance under a load there ``local (k,)`` [m/N] (0 with cubic
        elements)."""
        x = np.asarray(x, float)
        e = np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, len(self.x) - 2)
        hx = self.x[e + 1] - self.x[e]
        s = (x - self.x[e]) / hx
        s2, s3 = s * s, s * s * s
        N = np.stack([1 - 3 * s2 + 2 * s3, (s - 2 * s2 + s3) * hx, 3 * s2 - 2 * s3,
                      (s3 - s2) * hx], axis=-1)
        local = np.zeros(len(x))
        if self.shape is not None:
            exact = self.k[e] * self.h[e] >= KH_MIN
            if exact.any():
                ee = e[exact]
                N[exact] = shape_functions(self.shape[ee], self.k[ee], self.h[ee],
                                           s[exact] * self.h[ee])
                table = self.green[ee]
                pos = s[exact] * (table.shape[1] - 1)
                j = np.minimum(pos.astype(int), table.shape[1] - 2)
                rows = np.arange(len(ee))
                local[exact] = table[rows, j] + (pos - j) * (table[rows, j + 1]
                                                             - table[rows, j])
        # the static height through the same shape functions (nodal slopes: the mean of
        # the adjacent chords; with exact elements a kink is rounded over sqrt(EI / N))
        z = (N[:, 0] * self.z[e] + N[:, 1] * self.slope[e] + N[:, 2] * self.z[e + 1]
             + N[:, 3] * self.slope[e + 1])
        # slope = -ry: the rotation weights change sign
        w = N * np.array([1.0, -1.0, 1.0, -1.0])
        d = np.concatenate([self.dofs[e], self.dofs[e + 1]], axis=1)
        return e, w, d, z, local


@dataclass(frozen=True)
class LinearLine:
    """Free-DOF matrices about the equilibrium, droppers and what the pantograph sees."""

    model: Model
    free: np.ndarray  # global DOF of each free row
    K: sp.csr_matrix
    M: sp.csr_matrix
    rayleigh: tuple[float, float]  # (a, b): C = a M + b K
    D: sp.csc_matrix  # (n_free, n_d) dropper elongation vectors
    N0: np.ndarray  # (n_d,) static dropper forces [N]
    k_dropper: np.ndarray  # (n_d,) [N/m]
    dropper_elements: np.ndarray  # (n_d,) element positions
    wires: tuple[ContactWire, ...]
    support_dofs: np.ndarray  # (n_s,) free-DOF index of uz of the contact wire at supports
    support_x: np.ndarray  # (n_s,)
    support_names: tuple[str, ...]

    @property
    def n(self) -> int:
        return self.K.shape[0]

    def spans(self) -> np.ndarray:
        """Support abscissae of the line (sorted, unique) [m]."""
        return np.unique(np.round(self.support_x, 6))

    def check_run(self, dt: float, start, end, analysis) -> None:
        """Nothing to refuse: the linearised line represents every run along its contact
        wires (the run's extent is checked by :func:`solvers.interaction.run_extent`)."""

    def in_modes(self, engine: str) -> bool:
        """The modal engine runs the line in its modes, the full engine in its DOF."""
        return engine == "modal"

    def make_engine(self, integrator: Integrator, engine: str, f_cut: float):
        """:class:`FullEngine` ('full') or :class:`ModalEngine` below ``f_cut`` [Hz]."""
        if engine == "full":
            return FullEngine(self, integrator)
        return ModalEngine(self, integrator, f_cut)


def linearise(model: Model, static: StaticResult, *, damping_ratio: float | None = None,
              damping_band: tuple[float, float] = (1.0, 20.0),
              rayleigh: tuple[float, float] | None = None, mass: str = "mixed",
              exact_contact_wire: bool = True) -> LinearLine:
    """The line about ``static``. Damping: ``rayleigh = (a, b)``, or ``damping_ratio`` of
    critical at the two frequencies of ``damping_band`` [Hz] (default: the model's
    ``damping_ratio`` meta value, else 0.005). ``exact_contact_wire``: the contact wires'
    vertical bending uses the exact tensioned-beam element (:mod:`solvers.tension_beam`)."""
    asm = prepare(model, mass=mass)
    u = static.final.reshape(-1)
    N, _, K = internal_force(asm, u, asm.unstressed)
    cw_elements = np.where(model.element_roles == "contact_wire")[0]
    exact = None
    if exact_contact_wire and len(cw_elements):
        exact, dK = _exact_bending(model, asm, u, N, cw_elements)
        K = (K + dK).tocsr()
    free = asm.dof.free
    where = np.full(asm.n, -1)
    where[free] = np.arange(len(free))
    Kf = K[free][:, free].tocsr()
    Mf = asm.M[free][:, free].tocsr()
    if rayleigh is None:
        ratio = damping_ratio if damping_ratio is not None else \
            float(model.meta.get("damping_ratio", 0.005))
        rayleigh = rayleigh_coefficients(ratio, *damping_band)
    x = asm.X + static.final[:, :3]
    D, N0, kd, drop = _droppers(model, asm, x, where, N, len(free))
    wires = _contact_wires(model, x, where, exact)
    sdofs, sx, names = _steady_arms(model, x, where)
    return LinearLine(model=model, free=free, K=Kf, M=Mf, rayleigh=tuple(rayleigh), D=D,
                      N0=N0, k_dropper=kd, dropper_elements=drop, wires=wires,
                      support_dofs=sdofs, support_x=sx, support_names=names)


def _droppers(model: Model, asm, x, where, N, n_free: int):
    """The droppers' elongation vectors along their equilibrium chords ``D (n_free, d)``,
    static forces, stiffnesses and element positions."""
    roles = model.element_roles
    drop = np.where(roles == "dropper")[0]
    ends = asm.ends[drop]
    d = x[ends[:, 1]] - x[ends[:, 0]]
    e = d / np.linalg.norm(d, axis=1)[:, None]
    rows, cols, vals = [], [], []
    for k in (0, 1, 2):
        for end, sign in ((0, -1.0), (1, 1.0)):
            r = where[6 * ends[:, end] + k]
            ok = (r >= 0) & (np.abs(e[:, k]) > 0)
            rows.append(r[ok])
            cols.append(np.where(ok)[0])
            vals.append(sign * e[ok, k])
    D = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_free, len(drop)))
    L0 = asm.unstressed[drop]
    kd = np.where(np.isnan(asm.dropper_stiffness[drop]), asm.axial_rigidity[drop] / L0,
                  asm.dropper_stiffness[drop])
    N0 = N[drop]
    if np.any(N0 <= 0):
        k = int(np.argmax(N0 <= 0))
        log.warning("dropper %s is slack at equilibrium (N = %.3g N)",
                    model.wires[model.elements.wire[drop[k]]].name, N0[k])
    return D, N0, kd, drop


def _contact_wires(model: Model, x, where, exact) -> tuple[ContactWire, ...]:
    """Every contact wire as the pantograph sees it (nodes sorted along x)."""
    wires = []
    for w_index, w in enumerate(model.wires):
        if w.role != "contact_wire":
            continue
        nodes = model.wire_nodes(w_index)
        pos = model.nodes.index(nodes)
        xs, zs = x[pos, 0], x[pos, 2]
        order = np.argsort(xs)
        pos, xs, zs = pos[order], xs[order], zs[order]
        if np.any(np.diff(xs) <= 0):
            raise InputError(f"contact wire {w.name}: nodes do not advance along x; the "
                             "interaction needs a wire that runs along the track")
        chord = np.diff(zs) / np.diff(xs)
        slope = np.concatenate([[chord[0]], 0.5 * (chord[:-1] + chord[1:]), [chord[-1]]])
        dofs = np.stack([where[6 * pos + 2], where[6 * pos + 4]], axis=1)
        extra = _wire_elements(model, w_index, pos, exact) if exact is not None else {}
        wires.append(ContactWire(w.name, w.section, xs, zs, slope, dofs, **extra))
    if not wires:
        raise InputError(f"model {model.name}: no contact wire to run a pantograph on")
    return tuple(wires)


def _wire_elements(model: Model, w_index: int, pos, exact) -> dict:
    """The exact elements' data of wire ``w_index`` in the order of its sorted nodes."""
    first = model.nodes.index(model.elements.nodes[:, 0])
    second = model.nodes.index(model.elements.nodes[:, 1])
    mine = np.where(model.elements.wire == w_index)[0]
    key = {(a, b): e for e, a, b in zip(mine, first[mine], second[mine], strict=True)}
    key.update({(b, a): e for (a, b), e in list(key.items())})
    elems = np.array([key[(pos[i], pos[i + 1])] for i in range(len(pos) - 1)])
    loc = exact["where"][elems]
    return {"shape": exact["A"][loc], "k": exact["k"][loc], "h": exact["h"][loc],
            "green": exact["g"][loc]}


def _steady_arms(model: Model, x, where):
    """Free-DOF index of the contact wire's uz at its steady arms, their x and names."""
    pts = model.points
    cw_roles = np.array([model.wires[i].role for i in pts.wire], dtype=object)
    sa = np.where((pts.role == "steady_arm") & (cw_roles == "contact_wire"))[0]
    sdofs = where[6 * model.nodes.index(pts.node[sa]) + 2]
    keep = sdofs >= 0
    names = tuple(f"{model.wires[pts.wire[i]].name}@x={pts.xyz[i, 0]:.6g}" for i in sa[keep])
    return sdofs[keep], x[model.nodes.index(pts.node[sa[keep]]), 0], names


def contact_wire_bending(model: Model, asm, u: np.ndarray, N: np.ndarray) -> sp.csr_matrix:
    """The change from the cubic to the exact tensioned-beam bending stiffness of the
    contact wires (all DOF), the tangent the interaction's line uses: a reduction from
    ``K + this`` gives a body of the same line the full engine runs."""
    cw = np.where(model.element_roles == "contact_wire")[0]
    if not len(cw):
        return sp.csr_matrix((asm.n, asm.n))
    return _exact_bending(model, asm, u, N, cw)[1].tocsr()


def bending_change_at(model: Model, asm, static) -> sp.csr_matrix:
    """:func:`contact_wire_bending` at the equilibrium ``static`` (a StaticResult): what
    turns the model's tangent into the interaction's, for checks of a body reduced with
    the exact bending against the line it is a body of."""
    from solvers.assembly import internal_force

    u = static.final.reshape(-1)
    N, _, _ = internal_force(asm, u, asm.unstressed)
    return contact_wire_bending(model, asm, u, N)


def _exact_bending(model, asm, u, N, elements):
    """The exact tensioned-beam stiffness of ``elements`` in their vertical bending plane,
    as the change to the assembly's (cubic bending + string) stiffness, and the element
    data the contact needs."""

    x = asm.X + u.reshape(-1, 6)[:, :3]
    ends = asm.ends[elements]
    d = x[ends[:, 1]] - x[ends[:, 0]]
    h = np.linalg.norm(d, axis=1)
    EI = model.element_property("bending_stiffness")[elements]
    Ne = N[elements]
    A, k = tb.coefficients(h, EI, Ne)
    use = k * h >= tb.KH_MIN
    dk = np.where(use[:, None, None], tb.stiffness(h, EI, Ne) - tb.cubic_stiffness(h, EI, Ne),
                  0.0)
    R = element_frames(d)
    e2, e3 = R[:, 1], R[:, 2]
    # local (w_a, phi_a, w_b, phi_b) from the 12 end DOF: w = e3 . u, phi = -e2 . r
    T = np.zeros((len(elements), 4, 12))
    T[:, 0, 0:3] = e3
    T[:, 1, 3:6] = -e2
    T[:, 2, 6:9] = e3
    T[:, 3, 9:12] = -e2
    mats = np.einsum("mai,mab,mbj->mij", T, dk, T)
    dK = scatter(element_dofs(ends), mats, asm.n)
    where = np.full(len(model.elements), -1)
    where[elements] = np.arange(len(elements))
    g = tb.green(h, EI, Ne)
    g[~use] = 0.0
    return {"A": A, "k": np.where(use, k, 0.0), "h": h, "g": g, "where": where}, dK


@dataclass(frozen=True)
class Integrator:
    """HHT-alpha constants (``alpha`` in [-1/3, 0]; 0 is Newmark's average acceleration)."""

    dt: float
    alpha: float = -0.05

    def __post_init__(self):
        if not self.dt > 0:
            raise InputError(f"time step must be positive, got {self.dt}")
        if not -1 / 3 <= self.alpha <= 0:
            raise InputError(f"HHT alpha must lie in [-1/3, 0], got {self.alpha}")

    @property
    def beta(self) -> float:
        return (1 - self.alpha) ** 2 / 4

    @property
    def gamma(self) -> float:
        return (1 - 2 * self.alpha) / 2

    @property
    def a0(self) -> float:
        return 1 / (self.beta * self.dt**2)

    @property
    def a1(self) -> float:
        return self.gamma / (self.beta * self.dt)


def _unit_columns(solve, n: int, pos: np.ndarray) -> np.ndarray:
    """``A^-1 [e_pos]`` for a factorised ``A`` of size ``n``."""
    E = np.zeros((n, len(pos)))
    E[pos, np.arange(len(pos))] = 1.0
    return solve(E)


def _banded_cholesky(A: sp.spmatrix, what: str):
    """``(perm, inverse perm, U, half-bandwidth)``: the upper banded Cholesky factor of
    ``A`` after a reverse Cuthill-McKee ordering (LAPACK band storage)."""
    p, B, bw = rcm_band(A)
    inv = np.empty_like(p)
    inv[p] = np.arange(len(p))
    upper = B.row <= B.col
    ab = np.zeros((bw + 1, B.shape[0]))
    ab[bw + B.row[upper] - B.col[upper], B.col[upper]] = B.data[upper]
    try:
        cb = la.cholesky_banded(ab, lower=False, check_finite=False)
    except la.LinAlgError:
        raise SolverError(f"{what} is not positive definite (an unrestrained or unstable "
                          "line?)") from None
    return p, inv, cb, bw


def _band_solve(cb, r):
    x, info = dpbtrs(cb, r, lower=0)
    if info:
        raise SolverError(f"banded solve failed (LAPACK info {info})")
    return x


class FullEngine:
    """Every free DOF; ``K_eff = a0 M + (1 + alpha)(a1 C + K)`` factored once.
    ``z``: the free DOF after the reverse Cuthill-McKee permutation ``perm``."""

    kind = "full"
    f_cut = None

    def __init__(self, line: LinearLine, integ: Integrator):
        t0 = time.perf_counter()
        self.line, self.integ = line, integ
        a, b = line.rayleigh
        al = integ.alpha
        K, M = line.K, line.M
        keff = (integ.a0 + (1 + al) * integ.a1 * a) * M + (1 + al) * (1 + integ.a1 * b) * K
        keff = keff.tocsr()
        p, inv, self.cb, bw = _banded_cholesky(
            keff, "the effective stiffness of the time integrator")
        self.perm, self.inv = p, inv
        self.bandwidth = bw
        # the factor in Fortran band storage, and dpbtrs' integer arguments (+ 'U')
        self.cbT = np.ascontiguousarray(self.cb.T)
        n = len(p)
        self.lapack_ints = np.array([n, bw, 1, bw + 1, n, 0, ord("U")], np.int32)
        # the right-hand side in one product: [M | K] @ [x_M; x_K] (permuted)
        self.MK = sp.hstack([M[p][:, p], K[p][:, p]]).tocsr()
        self.n = len(p)
        self.Dt = line.D[p].T.tocsr()  # (n_d, n) elongations of permuted vectors
        self.Dp = line.D[p].tocsc()
        # influence of the droppers: Z_D = K_eff^-1 D, and D^T Z_D
        ZD = self.solve(self.Dp.toarray()) if line.D.shape[1] else np.zeros((self.n, 0))
        self.Gdd = self.Dt @ ZD
        self._ZD = ZD
        self.ZDT = np.ascontiguousarray(ZD.T)
        self.setup_seconds = time.perf_counter() - t0
        log.info("full engine: %d DOF, half-bandwidth %d, %d droppers (%.2f s)", self.n, bw,
                 line.D.shape[1], self.setup_seconds)

    @property
    def modes(self) -> None:
        return None

    def solve(self, r):
        return _band_solve(self.cb, r)

    def to_z(self, dofs: np.ndarray) -> np.ndarray:
        """Positions in the engine's vector of free-DOF indices (-1 stays -1)."""
        d = np.asarray(dofs)
        return np.where(d >= 0, self.inv[np.maximum(d, 0)], -1)

    def contact_op(self, dofs, w):
        """A contact observation: (positions, weights) with constrained DOF dropped."""
        z = self.to_z(dofs)
        ok = z >= 0
        return z[ok], w[ok]

    def observe(self, z, op):
        return float(z[op[0]] @ op[1])

    def inject(self, ops, lam, mu):
        """Engine-space force of contact forces ``lam`` and dropper corrections ``mu``."""
        f = self.Dp @ mu if len(mu) else np.zeros(self.n)
        for (pos, w), value in zip(ops, lam, strict=True):
            f[pos] += w * value
        return f

    def contact_tables(self, pos: np.ndarray, pairs: np.ndarray) -> ContactTables:
        """For contact positions ``pos (k,)`` (engine order, unique): ``R (k, k)`` the
        entries of ``K_eff^-1`` among them, ``G (k, n_d)`` = ``K_eff^-1 D`` there, and
        ``CT (k, n)`` the ``K_eff^-1`` columns at them (``pairs``: unused, every pair
        comes with the columns)."""
        CT = np.ascontiguousarray(_unit_columns(self.solve, self.n, np.asarray(pos)).T)
        return ContactTables(np.ascontiguousarray(CT[:, pos]),
                             np.ascontiguousarray(self._ZD[pos]), CT)

    def compiled_operators(self, supports: np.ndarray) -> tuple:
        """:func:`solvers.time_loop.run_full`'s ``operators``."""
        from solvers.time_loop import DPBTRS

        MK, Dt = self.MK, self.Dt
        return (DPBTRS, MK.indptr, MK.indices, MK.data, self.cbT, self.lapack_ints.copy(),
                Dt.indptr, Dt.indices, Dt.data, self.ZDT, np.asarray(self.Gdd), self.line.N0,
                self.line.k_dropper, np.asarray(supports, np.int64))

    def run_block(self, loop: LoopState, first: int, last: int, slots, tables) -> int:
        """:func:`solvers.time_loop.run_full` over steps ``first .. last - 1``."""
        from solvers.time_loop import run_full

        return run_full((first, last, loop.iterations), loop.consts, loop.operators,
                        tuple(slots), tuple(tables), loop.pans, loop.state, loop.records)

    def static_solve(self, f):
        """``K z = f`` (a sparse LU of the permuted stiffness, made at the first call)."""
        if not hasattr(self, "_klu"):
            p = self.perm
            self._klu = sla.splu(self.line.K[p][:, p].tocsc())
        return self._klu.solve(f)

    def values(self, z, positions):
        """``z`` at the engine positions ``positions``."""
        return z[positions]


class ModalEngine:
    """Modal superposition on the prestressed normal modes below ``f_cut`` [Hz].

    ``residual``: add the static residual flexibility of the truncated modes at the
    contact and the droppers (``K^-1 - Phi Lambda^-1 Phi^T``; the modal-acceleration
    correction), so the local compliance the contact and a slackening dropper see stays
    right with far fewer modes. It acts quasi-statically, within the step.
    """

    kind = "modal"

    def __init__(self, line: LinearLine, integ: Integrator, f_cut: float,
                 residual: bool = True):
        t0 = time.perf_counter()
        self.line, self.integ = line, integ
        K, M = line.K.tocsc(), line.M.tocsc()
        hi = (2 * math.pi * f_cut) ** 2
        lam, phi = modes_below(K, M, hi)
        if np.any(lam <= 0):
            raise SolverError("the prestressed line has a non-positive eigenvalue: unstable "
                              "or unrestrained")
        self.lam, self.phi = lam, phi
        self.f_cut = f_cut
        self.n = len(lam)
        a, b = line.rayleigh
        al = integ.alpha
        self.c1 = 1 + al
        self.keff = integ.a0 + (1 + al) * (integ.a1 * (a + b * lam) + lam)
        self.PhiD = (line.D.T @ phi) if line.D.shape[1] else np.zeros((0, self.n))
        self.Dt = self.PhiD
        self.Gdd = (self.PhiD / self.keff) @ self.PhiD.T
        self.residual = residual
        if residual:
            # K^-1 inside its band (Takahashi) and K^-1 D, from one banded factor
            from solvers.time_loop import banded_inverse

            self._perm, self._iperm, self._kcb, self._kbw = _banded_cholesky(
                K, "the prestressed line's stiffness")
            self._kinv_band = banded_inverse(self._kcb)
            D = line.D.toarray()
            self._KinvD = (_band_solve(self._kcb, D[self._perm])[self._iperm] if D.shape[1]
                           else np.zeros((K.shape[0], 0)))
            Rdd = D.T @ self._KinvD - (self.PhiD / lam) @ self.PhiD.T
            self.Gdd = self.Gdd + Rdd / self.c1
        # dropper elongations per unit modal force at the new time, less the residual's
        # modal part: G = phi_c (1 / K_eff - 1 / ((1 + alpha) Lambda)) Phi_D^T + ...
        scale = 1.0 / self.keff - (1.0 / (self.c1 * lam) if residual else 0.0)
        self._dropper_weights = np.ascontiguousarray((self.PhiD * scale).T)
        self.setup_seconds = time.perf_counter() - t0
        log.info("modal engine: %d modes below %.4g Hz of %d DOF%s (%.2f s)", self.n, f_cut,
                 K.shape[0], " + residual flexibility" if residual else "",
                 self.setup_seconds)

    @property
    def modes(self) -> int:
        return int(self.n)

    def to_z(self, dofs):
        """The DOF themselves: the loop reads the rows of ``phi`` at them."""
        return np.asarray(dofs)

    def contact_op(self, dofs, w):
        """``(phi_c (n,), dofs, w)``: the contact point's modal row ``w^T phi[dofs]``."""
        ok = dofs >= 0
        d, wt = dofs[ok], w[ok]
        return (wt @ self.phi[d], d, wt)

    def observe(self, z, op):
        return float(op[0] @ z)

    def inject(self, ops, lam, mu):
        """Modal force of contact forces ``lam`` and dropper corrections ``mu``."""
        f = self.PhiD.T @ mu if len(mu) else np.zeros(self.n)
        for op, value in zip(ops, lam, strict=True):
            f = f + op[0] * value
        return f

    def kinv(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Entries ``K^-1[a, b]`` for free-DOF index arrays ``a``, ``b`` (residual engine):
        from the band where the ordering puts them inside it, else by banded solves."""
        pa, pb = self._iperm[a], self._iperm[b]
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        out = np.empty(len(a))
        inside = hi - lo <= self._kbw
        out[inside] = self._kinv_band[self._kbw + lo[inside] - hi[inside], hi[inside]]
        if not inside.all():
            cols, where = np.unique(pb[~inside], return_inverse=True)
            E = np.zeros((self.line.n, len(cols)))
            E[cols, np.arange(len(cols))] = 1.0
            X = _band_solve(self._kcb, E)
            out[~inside] = X[pa[~inside], where]
        return out

    def static_solve(self, f):
        """``Lambda z = f``: the modes are mass-normalised."""
        return f / self.lam

    def contact_tables(self, pos: np.ndarray, pairs: np.ndarray) -> ContactTables:
        """For contact-wire track DOF ``pos (k,)`` (unique): ``R (k, k)`` the residual
        static flexibility over ``1 + alpha`` (what the truncated modes leave of ``K^-1``)
        at the row pairs ``pairs (p, 2)`` (zero elsewhere, and everywhere without the
        residual), ``G (k, n_d)`` the elongation of each dropper per unit force at each DOF
        at the new time (modes through ``K_eff``, plus the residual), ``CT`` None."""
        from solvers.time_loop import pair_dots

        dofs = np.asarray(pos, int)
        G = self.phi[dofs] @ self._dropper_weights
        R = np.zeros((len(dofs), len(dofs)))
        if not self.residual:
            return ContactTables(R, G, None)
        a, b = np.asarray(pairs, int).T
        modal = pair_dots(self.phi, dofs[a], dofs[b], 1.0 / self.lam)
        R[a, b] = R[b, a] = (self.kinv(dofs[a], dofs[b]) - modal) / self.c1
        G += self._KinvD[dofs] / self.c1
        return ContactTables(R, G, None)

    def compiled_operators(self, supports: np.ndarray) -> tuple:
        """:func:`solvers.time_loop.run_modal`'s ``operators``."""
        return (self.lam, self.keff, self.phi, self.PhiD, self.Gdd, self.line.N0,
                self.line.k_dropper, np.ascontiguousarray(self.phi[supports]))

    def run_block(self, loop: LoopState, first: int, last: int, slots, tables) -> int:
        """:func:`solvers.time_loop.run_modal` over steps ``first .. last - 1``."""
        from solvers.time_loop import run_modal

        return run_modal((first, last, loop.iterations), loop.consts, loop.operators,
                         tuple(slots), (tables.R, tables.G), loop.pans, loop.state,
                         loop.records)

    def values(self, z, positions):
        """The line's displacement ``phi[positions] z`` at the track DOF ``positions``."""
        return self.phi[positions] @ z
