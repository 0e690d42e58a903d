"""The reduced bodies: a Craig-Bampton body, the droppers of a regulated one, a chain.

These are the data types the reduction (:mod:`solvers.reduction`, :mod:`solvers.chain`)
builds and the body files (:mod:`catenary_io.flexbody`, :mod:`catenary_io.chain_file`)
read and write. Their methods are the arithmetic a consumer of a body needs: the
stiffness and mass at other tensions, the frequencies, Rayleigh damping, a chain's
assembled matrices. The bodies are frozen, their checks (:class:`Checks`) read-only: new
checks make a new body (``body.with_checks(new)``).

Samples of a line regulated at other tensions, and their interpolation. A body
*regulated* over a tension range (``craig_bampton(..., regulated=True)``) carries the
reduced matrices of the line form-found again at sample tension scales ``s``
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

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from catenary_io.errors import InputError

SAMPLE_POINTS = 4  # samples interpolated between (a cubic in 1 / scale)


class Checks(Mapping):
    """The checks of a body or a chain: a read-only ``{name: value}`` (numbers, text,
    read-only arrays) in the order they were made. New checks make new ones:
    ``checks | new`` (``new`` wins), or a body's ``with_checks(new)``."""

    def __init__(self, items: Mapping | None = None):
        self.__setstate__(dict(items or {}))

    def __getstate__(self) -> dict:
        return self._items

    def __setstate__(self, items: dict) -> None:  # also what unpickling a copy runs
        self._items = {k: _read_only(v) for k, v in items.items()}

    def __getitem__(self, name: str):
        return self._items[name]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __or__(self, other: Mapping) -> Checks:
        return Checks({**self._items, **other})

    def __repr__(self) -> str:
        return f"Checks({self._items!r})"


def _read_only(value):
    """An array as a read-only view (the checks are not changed in place); else as is."""
    if isinstance(value, np.ndarray) and value.flags.writeable:
        value = value.view()
        value.flags.writeable = False
    return value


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


@dataclass(frozen=True)
class Droppers:
    """The droppers of a regulated body: reduced end-translation differences ``C``
    ``(d, 3, r)`` (second end less first), ``EA`` and given stiffness ``k_given`` (NaN:
    ``EA / L0`` applies) ``(d,)``, and per sample ``(s, d)`` their ``L0``, ``length``,
    ``N`` and ``(s, d, 3)`` ``axis`` (built by :func:`solvers.regulated.build_droppers`)."""

    C: np.ndarray
    EA: np.ndarray
    k_given: np.ndarray
    L0: np.ndarray
    length: np.ndarray
    N: np.ndarray
    axis: np.ndarray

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


@dataclass(frozen=True)
class ReducedBody:
    """A Craig-Bampton body (:func:`solvers.reduction.craig_bampton`). Reduced
    coordinates: the interface DOF, then modal ones.

    ``basis`` ``(n_free, r)`` maps reduced to free-DOF displacements; ``free_dofs`` gives
    the global DOF (6 * node position + component) of each free row.
    """

    node_ids: np.ndarray
    free_dofs: np.ndarray
    interface_dofs: np.ndarray  # global DOF of the interface coordinates
    basis: np.ndarray
    M: np.ndarray
    K: np.ndarray  # at the reduction tensions
    K_E: np.ndarray  # elastic part
    K_G: np.ndarray  # (g, r, r) per unit tension of each group
    tensions: np.ndarray  # (g,) [N] the reduction tensions
    groups: tuple[str, ...]
    fixed_interface_hz: np.ndarray
    checks: Checks = field(default_factory=Checks)  # any mapping; kept as Checks
    xyz: np.ndarray | None = None  # (n, 3) equilibrium node positions [m]
    node_mass: np.ndarray | None = None  # (n,) lumped translational mass per node [kg]
    # the line regulated at other tensions (see craig_bampton's ``regulated``): tension
    # scales (s,), ascending with 1 among them, the reduced K less the droppers' tangent
    # and the reduced M there (s, r, r), and the droppers (:class:`Droppers`)
    sample_scales: np.ndarray | None = None
    K_samples: np.ndarray | None = None
    M_samples: np.ndarray | None = None
    droppers: Droppers | None = None

    def __post_init__(self):
        object.__setattr__(self, "checks", Checks(self.checks))

    def with_checks(self, new: Mapping) -> ReducedBody:
        """The same body with ``new`` checks added (and those of the same name replaced)."""
        return dataclasses.replace(self, checks=self.checks | new)

    @property
    def size(self) -> int:
        return self.M.shape[0]

    def tension_scale(self, tensions) -> float:
        """The overall scale of group ``tensions`` [N] against the reduction tensions (their
        sums' ratio; all ratios are equal for a uniform rescaling)."""
        return float(np.sum(tensions) / np.sum(self.tensions))

    def _sampled_K(self, scale: float, use=None) -> np.ndarray:
        """The regulated stiffness at tension ``scale`` from the samples ``use`` (indices;
        default all): see the module docstring."""
        K = np.tensordot(weights(self.sample_scales, scale, use), self.K_samples, axes=1)
        if self.droppers is not None:
            K = K + self.droppers.interpolated(self.sample_scales, scale, use)
        return K

    def _sampled_M(self, scale: float, use=None) -> np.ndarray:
        return np.tensordot(weights(self.sample_scales, scale, use), self.M_samples, axes=1)

    def _sample_K(self, i: int) -> np.ndarray:
        K = self.K_samples[i]
        return K if self.droppers is None else K + self.droppers.at_sample(i)

    def interpolation_check(self, f_max: float) -> float:
        """Leave-one-out estimate of the tension interpolation's error: each inner sample
        predicted from the others (twice the spacing there) against its own reduced
        matrices; the largest relative error of the free-interface frequencies in
        (0, ``f_max``] Hz. The body itself interpolates between all samples, so its error
        is smaller (a cubic's error goes as the spacing to the fourth power)."""
        import scipy.linalg as la

        def band(K, M):
            lam = la.eigh(K, M, eigvals_only=True)
            f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
            return f[(f > 0) & (f <= f_max)]

        worst = 0.0
        for i in range(1, len(self.sample_scales) - 1):
            s = self.sample_scales[i]
            rest = np.delete(np.arange(len(self.sample_scales)), i)
            want = band(self._sample_K(i), self.M_samples[i])
            got = band(self._sampled_K(s, rest), self._sampled_M(s, rest))
            n = min(len(want), len(got))
            if n:
                worst = max(worst, float(np.max(np.abs(got[:n] / want[:n] - 1))))
        return worst

    def stiffness(self, tensions=None) -> np.ndarray:
        """Reduced stiffness at group ``tensions`` [N] (default: as reduced).

        ``K_E + sum_g T_g K_G,g`` (the equilibrium's geometry kept); a body with regulated
        samples interpolates them at the overall scale, and the groups' deviations from
        that scale enter through ``K_G``."""
        if tensions is None:
            return self.K
        t = np.asarray(tensions, float)
        if self.sample_scales is None:
            return self.K_E + np.tensordot(t, self.K_G, axes=1)
        s = self.tension_scale(t)
        return self._sampled_K(s) + np.tensordot(t - s * self.tensions, self.K_G, axes=1)

    def mass(self, tensions=None) -> np.ndarray:
        """Reduced mass at group ``tensions`` [N]: ``M``, or for a body with regulated
        samples their interpolation (the droppers' lengths, so their mass, change)."""
        if tensions is None or self.sample_scales is None:
            return self.M
        return self._sampled_M(self.tension_scale(tensions))

    def frequencies(self, tensions=None, fixed: np.ndarray | None = None) -> np.ndarray:
        """Free-interface natural frequencies [Hz] of the reduced body; ``fixed``: reduced
        coordinates to hold (e.g. the interface)."""
        import scipy.linalg as la

        K, M = self.stiffness(tensions), self.mass(tensions)
        keep = np.ones(self.size, bool)
        if fixed is not None:
            keep[fixed] = False
        lam = la.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
        return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)

    def rayleigh_damping(self, ratio: float = 0.02, f1: float | None = None,
                         f2: float | None = None) -> np.ndarray:
        """Rayleigh damping ``a M + b K`` with ``ratio`` of critical at f1 and f2 [Hz]
        (default: the first and last free-interface frequency); between them the ratio is
        lower (:func:`rayleigh_ratio`)."""
        f = self.frequencies()
        f = f[f > 0]
        a, b = rayleigh_coefficients(ratio, f1 or f[0], f2 or f[-1])
        return a * self.M + b * self.K


def rayleigh_coefficients(ratio: float, f1: float, f2: float) -> tuple[float, float]:
    """``(a, b)`` of ``C = a M + b K`` with ``ratio`` of critical damping at f1, f2 [Hz]."""
    w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
    return 2 * ratio * w1 * w2 / (w1 + w2), 2 * ratio / (w1 + w2)


def rayleigh_ratio(a: float, b: float, f) -> np.ndarray:
    """Damping ratio of ``a M + b K`` at frequencies ``f`` [Hz]: ``a / 2w + b w / 2``
    (lowest, ``sqrt(a b)``, at ``w = sqrt(a / b)``)."""
    w = 2 * np.pi * np.asarray(f, float)
    return a / (2 * w) + b * w / 2


@dataclass(frozen=True)
class Piece:
    """One substructure: element positions, node positions (of the whole model), the
    positions of its cut nodes, the bound on its size, and its extent along the line."""

    elements: np.ndarray
    nodes: np.ndarray
    cut_nodes: np.ndarray
    size_bound: int
    extent: tuple[float, float]
    section: str


@dataclass(frozen=True)
class Chain:
    """Reduced bodies joined at shared DOF (:func:`solvers.chain.reduce_chain`):
    coordinate ``k`` of a body with interface DOF ``d`` is the DOF ``(node id,
    component)`` it names, shared with every other body that names it."""

    bodies: tuple[ReducedBody, ...]
    extents: np.ndarray  # (k, 2) x range of each body [m]
    sections: tuple[str, ...]  # the tension section of each body
    checks: Checks = field(default_factory=Checks)  # any mapping; kept as Checks

    def __post_init__(self):
        object.__setattr__(self, "checks", Checks(self.checks))

    def with_checks(self, new: Mapping) -> Chain:
        """The same chain with ``new`` checks added (and those of the same name replaced)."""
        return dataclasses.replace(self, checks=self.checks | new)

    def interface_keys(self, k: int) -> np.ndarray:
        """``(n_b, 2)`` (node id, component 0-5) of body ``k``'s interface coordinates."""
        b = self.bodies[k]
        d = np.asarray(b.interface_dofs)
        return np.column_stack([b.node_ids[d // 6], d % 6])

    def coordinate_map(self) -> tuple[list[np.ndarray], int, np.ndarray]:
        """Each body's coordinates in the assembled vector, its size, and the keys of the
        assembled interface coordinates (shared ones once), which come first."""
        keys = [self.interface_keys(k) for k in range(len(self.bodies))]
        allkeys = np.unique(np.vstack(keys), axis=0)
        n_i = len(allkeys)
        maps, offset = [], n_i
        for k, b in enumerate(self.bodies):
            kk = keys[k]
            idx = np.searchsorted(allkeys[:, 0] * 6 + allkeys[:, 1], kk[:, 0] * 6 + kk[:, 1])
            n_q = b.size - len(kk)
            maps.append(np.concatenate([idx, offset + np.arange(n_q)]))
            offset += n_q
        return maps, offset, allkeys

    def assemble(self, scale: float | None = None) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """The joined chain's stiffness and mass (sparse); ``scale``: every tension group
        of every body scaled by it (``K_E + s sum_g T_g K_G,g``)."""
        maps, n, _ = self.coordinate_map()
        rows, cols, kv, mv = [], [], [], []
        for body, idx in zip(self.bodies, maps, strict=True):
            K = body.K if scale is None else body.stiffness(scale * body.tensions)
            r, c = np.meshgrid(idx, idx, indexing="ij")
            # the Craig-Bampton blocks are sparse (K block-diagonal, M with identity modal
            # block): keep entries above round-off only
            keep = (np.abs(K) > 1e-13 * np.abs(np.diag(K)).max()) | (
                np.abs(body.M) > 1e-13 * np.abs(np.diag(body.M)).max())
            rows.append(r[keep])
            cols.append(c[keep])
            kv.append(K[keep])
            mv.append(body.M[keep])
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        K = sp.coo_matrix((np.concatenate(kv), (rows, cols)), shape=(n, n)).tocsr()
        M = sp.coo_matrix((np.concatenate(mv), (rows, cols)), shape=(n, n)).tocsr()
        return K, M

    @property
    def size(self) -> int:
        return self.coordinate_map()[1]

    def joints(self) -> list[dict]:
        """Which bodies share which nodes: ``[{bodies: (a, b), nodes: ids}]``."""
        out = []
        nodesets = [set(self.interface_keys(k)[:, 0].tolist()) for k in range(len(self.bodies))]
        for a in range(len(self.bodies)):
            for b in range(a + 1, len(self.bodies)):
                common = sorted(nodesets[a] & nodesets[b])
                if common:
                    out.append({"bodies": (a, b), "nodes": np.array(common, np.int64)})
        return out

