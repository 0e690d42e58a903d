"""Assembly of the catenary's sparse stiffness, mass and load vectors (vectorised).

Element model
-------------
Wires (contact wire, messenger, stitch wire) are two-node elements that combine

* a geometrically exact axial (string) part: with current chord ``d = x_b - x_a``,
  length ``l`` and direction ``e = d / l``, the axial force is ``N = EA (l - L0) / L0``
  and the tangent on the translations is ``EA/L0 e e^T + N/l (I - e e^T)`` (material
  plus geometric stiffness), so tension, sag and cable stiffening are exact for any
  displacement; and
* Euler-Bernoulli bending (EI) and torsion (GJ) linear in the element's reference frame
  (Przemieniecki's frame element without its axial terms). Bending of a tensioned wire is a
  small correction (EI / (T L^2) ~ 1e-6 per span) and the element rotations stay below a
  few percent of a radian, where the linear bending part is accurate (its error for a
  rigid rotation phi is of order phi^3).

Droppers are tension-only bars: ``N = k (l - L0)`` for ``l > L0`` (``k = EA / L0`` or the
dropper's given stiffness), no force and no stiffness when slack. Supports and steady
arms are grounded springs ``F = -k (u - offset)``. Mass: the translations are
interpolated linearly (the cable element's consistent mass), lumped, or ``mixed``: the
average of the two, whose opposite dispersion errors cancel, so a taut string's
frequencies converge as h^4 instead of h^2 (Krieg and Key). Point masses are added; the
wires' own rotary inertia keeps the consistent and mixed mass matrices positive definite
(the lumped one has none: its rotations are massless, as in Nastran's lumped mass).

DOF: six per node ``(ux, uy, uz, rx, ry, rz)`` at ``6 * position + k``. In planar mode
(all nodes at y = 0) the out-of-plane DOF ``uy, rx, rz`` are removed, leaving the x-z
problem.

Unstressed lengths: the model's ``unstressed_length`` when set (form-finding), else
``L_ref / (1 + N / EA)`` with the design force N of each element: its wire's tension (the
stitch-wire pretension is this initial strain), less the stitch wire's pretension on the
messenger between a stitch wire's clamps, and zero for droppers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from catenary_io.model import Model, default_unstressed_lengths

POISSON = 0.3  # [U] for GJ = E / (2 (1 + nu)) * 2 I of a round wire; torsion barely matters
OUT_OF_PLANE = (1, 3, 5)


@dataclass(frozen=True)
class DofMap:
    """Which global DOF are free. ``free`` indexes the 6n vector."""

    n_nodes: int
    fixed: np.ndarray  # (6n,) bool
    planar: bool

    @property
    def free(self) -> np.ndarray:
        return np.where(~self.fixed)[0]

    @property
    def n_free(self) -> int:
        return int((~self.fixed).sum())


@dataclass(frozen=True)
class Assembly:
    """Everything about a model the numerics need, precomputed once.

    Constant parts: bending/torsion stiffness ``K_bend``, spring stiffness ``K_spring``,
    mass ``M``, gravity and tension load vectors. The axial part depends on the
    displacements and is evaluated by :func:`axial_state`.
    """

    model: Model
    dof: DofMap
    ends: np.ndarray  # (m, 2) node positions of element ends
    X: np.ndarray  # (n, 3) reference coordinates
    length_ref: np.ndarray  # (m,)
    unstressed: np.ndarray  # (m,) unstressed lengths at full load
    axial_rigidity: np.ndarray  # (m,) EA [N]
    dropper_stiffness: np.ndarray  # (m,) given k [N/m] or NaN
    tension_only: np.ndarray  # (m,) bool
    K_bend: sp.csr_matrix
    K_spring: sp.csr_matrix
    spring_force0: np.ndarray  # (6n,) K_spring @ offset (the springs' preload)
    M: sp.csr_matrix
    F_gravity: np.ndarray  # (6n,)
    F_tension: np.ndarray  # (6n,)
    _rows: np.ndarray
    _cols: np.ndarray

    @property
    def n(self) -> int:
        return 6 * len(self.X)

    def unstressed_at(self, load_factor: float) -> np.ndarray:
        """Unstressed lengths ramped with the load factor (1: the real ones)."""
        return self.length_ref + load_factor * (self.unstressed - self.length_ref)


def element_frames(d: np.ndarray) -> np.ndarray:
    """Element frames ``(m, 3, 3)`` of chords ``d`` ``(m, 3)``: rows e1 (chord), e2
    (lateral), e3 (up-ish)."""
    e1 = d / np.linalg.norm(d, axis=1)[:, None]
    ref = np.tile([0.0, 0.0, 1.0], (len(d), 1))
    steep = np.abs(e1[:, 2]) > 0.99
    ref[steep] = [1.0, 0.0, 0.0]
    e2 = np.cross(ref, e1)
    e2 /= np.linalg.norm(e2, axis=1)[:, None]
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=1)


def _rotate(local: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``T^T k T`` for element matrices ``(m, 12, 12)`` with T = blockdiag(R, R, R, R)."""
    m = len(R)
    T = np.zeros((m, 12, 12))
    for b in range(4):
        T[:, 3 * b:3 * b + 3, 3 * b:3 * b + 3] = R
    return np.einsum("mji,mjk,mkl->mil", T, local, T, optimize=True)


def _beam_local(L, EI, GJ) -> np.ndarray:
    """Bending + torsion stiffness of a frame element in local axes, no axial terms."""
    k = np.zeros((len(L), 12, 12))
    t = GJ / L
    k[:, 3, 3] = k[:, 9, 9] = t
    k[:, 3, 9] = k[:, 9, 3] = -t
    c = EI / L**3
    # bending in the local x-y plane: v (1, 7) and theta_z (5, 11)
    # bending in the local x-z plane: w (2, 8) and theta_y (4, 10), opposite coupling sign
    for v, r, sign in ((1, 5, 1.0), (2, 4, -1.0)):
        v2, r2 = v + 6, r + 6
        entries = {(v, v): 12, (v2, v2): 12, (v, v2): -12,
                   (v, r): 6 * sign * L, (v, r2): 6 * sign * L,
                   (v2, r): -6 * sign * L, (v2, r2): -6 * sign * L,
                   (r, r): 4 * L**2, (r2, r2): 4 * L**2, (r, r2): 2 * L**2}
        for (i, j), val in entries.items():
            k[:, i, j] = c * val
            k[:, j, i] = c * val
    return k


def element_dofs(ends: np.ndarray) -> np.ndarray:
    """Global DOF of each element's 12 local DOF ``(m, 12)``, ``ends`` ``(m, 2)`` node
    positions."""
    base = 6 * ends
    return np.concatenate([base[:, :1] + np.arange(6), base[:, 1:] + np.arange(6)], axis=1)


def scatter(dofs: np.ndarray, mats: np.ndarray, n: int) -> sp.csr_matrix:
    """The ``n x n`` sum of element matrices ``mats`` ``(m, k, k)`` on their global DOF
    ``dofs`` ``(m, k)``."""
    k = dofs.shape[1]
    rows = np.repeat(dofs, k, axis=1).reshape(-1)
    cols = np.tile(dofs, (1, k)).reshape(-1)
    return sp.coo_matrix((mats.reshape(-1), (rows, cols)), shape=(n, n)).tocsr()


# the old private names, imported by solvers/dynamics.py until it uses the public ones
_frames, _element_dofs, _scatter = element_frames, element_dofs, scatter


def _translation_pattern(ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of two-node blocks ``(m, 6, 6)`` on the end translations."""
    tdofs = np.concatenate([6 * ends[:, :1] + np.arange(3), 6 * ends[:, 1:] + np.arange(3)],
                           axis=1)
    return np.repeat(tdofs, 6, axis=1).reshape(-1), np.tile(tdofs, (1, 6)).reshape(-1)


def _nodal(n: int, pos: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A ``(n,)`` DOF vector with ``values`` ``(k, 3)`` added on the translations of the
    node positions ``pos`` ``(k,)``."""
    out = np.zeros(n)
    for k in range(3):
        np.add.at(out, 6 * pos + k, values[:, k])
    return out


MASS_WEIGHTS = {"consistent": (2 / 6, 1 / 6), "lumped": (1 / 2, 0.0), "mixed": (5 / 12, 1 / 12)}


def _mass(model: Model, ends: np.ndarray, L: np.ndarray, beam: np.ndarray, I2: np.ndarray,
          mass: str) -> sp.csr_matrix:
    """The mass matrix ``(6n, 6n)``: the wires' (``mass`` weighting, see the module
    docstring) plus the point masses."""
    n = 6 * len(model.nodes.xyz)
    # translations by linear interpolation (the cable element's mass), lumped, consistent
    # or their average ('mixed', whose dispersion errors cancel to 4th order); rotations by
    # the wires' own rotary inertia (tiny: it keeps M positive definite)
    own, other = MASS_WEIGHTS[mass]
    m_el = model.element_property("mass_per_length") * L
    area = model.element_property("area")
    rows, cols, vals = [], [], []
    for k in range(3):
        a_, b_ = 6 * ends[:, 0] + k, 6 * ends[:, 1] + k
        rows += [a_, b_, a_, b_]
        cols += [a_, b_, b_, a_]
        vals += [own * m_el, own * m_el, other * m_el, other * m_el]
    # (none for a lumped mass, as Nastran's lumped mass has none: on the EN 50318 line it
    # is 6e-6 of the mass diagonal and moves the frequencies below 30 Hz by 1.3e-5 at most,
    # below 80 Hz by 7e-5)
    rot = 0.5 * m_el[beam] * I2 / area[beam] * (mass != "lumped")
    for k, factor in ((3, 2.0), (4, 1.0), (5, 1.0)):
        for end in (0, 1):
            idx = 6 * ends[beam, end] + k
            rows.append(idx)
            cols.append(idx)
            vals.append(factor * rot)
    M = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n)).tocsr()
    pm = np.zeros(n)
    pos = model.nodes.index(model.masses.node)
    for k in range(3):
        np.add.at(pm, 6 * pos + k, model.masses.mass)
    return (M + sp.diags(pm)).tocsr()


def _gravity(model: Model, M: sp.csr_matrix) -> np.ndarray:
    """Gravity loads ``(6n,)`` from the translational mass (exact for a uniform field)."""
    n = M.shape[0]
    accel = np.zeros(n)
    trans = np.zeros(n, bool)
    for k in range(3):
        accel[k::6] = model.gravity[k]
        trans[k::6] = True
    return np.where(trans, M @ np.where(trans, accel, 0.0), 0.0)


def _fixed(model: Model, planar: bool) -> np.ndarray:
    """The constrained DOF ``(6n,)`` bool; in planar mode also the out-of-plane ones."""
    n = 6 * len(model.nodes.xyz)
    fixed = np.zeros(n, bool)
    cpos = model.nodes.index(model.constraints.node)
    for k in range(6):
        fixed[6 * cpos[model.constraints.dofs[:, k]] + k] = True
    if planar:
        for k in OUT_OF_PLANE:
            fixed[k::6] = True
    return fixed


def prepare(model: Model, *, mass: str = "mixed", planar: bool | None = None) -> Assembly:
    """Precompute the constant parts of a model's matrices.

    ``mass``: ``'mixed'`` (default), ``'consistent'`` or ``'lumped'``; ``planar``: None
    decides from the model.
    """
    if mass not in MASS_WEIGHTS:
        raise ValueError(f"mass must be 'mixed', 'consistent' or 'lumped', not {mass!r}")
    X = model.nodes.xyz
    n = 6 * len(X)
    ends = model.nodes.index(model.elements.nodes)
    d = X[ends[:, 1]] - X[ends[:, 0]]
    L = np.linalg.norm(d, axis=1)
    dropper = model.element_roles == "dropper"
    beam = ~dropper
    E = model.element_property("youngs_modulus")
    EI = model.element_property("bending_stiffness")
    unstressed = (model.unstressed_length if model.unstressed_length is not None
                  else default_unstressed_lengths(model))
    # bending and torsion of wires: constant
    I2 = EI[beam] / E[beam]  # second moment I [m^4]
    GJ = E[beam] / (2 * (1 + POISSON)) * 2 * I2
    K_bend = scatter(element_dofs(ends)[beam],
                     _rotate(_beam_local(L[beam], EI[beam], GJ), element_frames(d)[beam]), n)
    M = _mass(model, ends, L, beam, I2, mass)
    spos = model.nodes.index(model.springs.node)
    kdiag = _nodal(n, spos, model.springs.stiffness)
    offset = _nodal(n, spos, model.springs.offset)
    is_planar = model.is_planar if planar is None else planar
    rows, cols = _translation_pattern(ends)
    return Assembly(
        model=model, dof=DofMap(len(X), _fixed(model, is_planar), bool(is_planar)),
        ends=ends, X=X, length_ref=L, unstressed=unstressed,
        axial_rigidity=model.element_property("axial_stiffness"),
        dropper_stiffness=np.array([w.stiffness for w in model.wires])[model.elements.wire],
        tension_only=dropper, K_bend=K_bend, K_spring=sp.diags(kdiag).tocsr(),
        spring_force0=kdiag * offset, M=M, F_gravity=_gravity(model, M),
        F_tension=_nodal(n, model.nodes.index(model.forces.node), model.forces.vector),
        _rows=rows, _cols=cols)


def axial_state(asm: Assembly, u: np.ndarray, unstressed: np.ndarray,
                tangent: bool = True):
    """Axial forces, internal force vector and (optionally) tangent of the axial part.

    Returns ``(N (m,), f (6n,), K (6n x 6n) or None)``.
    """
    x = asm.X + u.reshape(-1, 6)[:, :3]
    d = x[asm.ends[:, 1]] - x[asm.ends[:, 0]]
    l = np.linalg.norm(d, axis=1)
    e = d / l[:, None]
    L0 = unstressed
    k_axial = axial_spring_constant(asm, L0)
    N = k_axial * (l - L0)
    # a dropper exactly at its unstressed length counts as taut (its stiffness is what
    # the first Newton step needs); slack only when really shorter
    slack = asm.tension_only & (l - L0 < -1e-12 * L0)
    N = np.where(slack, 0.0, N)
    fe = N[:, None] * e
    f = np.zeros(asm.n)
    for k in range(3):
        np.add.at(f, 6 * asm.ends[:, 0] + k, -fe[:, k])
        np.add.at(f, 6 * asm.ends[:, 1] + k, fe[:, k])
    if not tangent:
        return N, f, None
    ee = e[:, :, None] * e[:, None, :]
    kt = (np.where(slack, 0.0, k_axial)[:, None, None] * ee
          + (N / l)[:, None, None] * (np.eye(3)[None] - ee))
    return N, f, _two_node_matrix(asm, kt)


def _two_node_matrix(asm: Assembly, kt: np.ndarray, elements: np.ndarray | None = None):
    """Global matrix of element blocks ``[[k, -k], [-k, k]]`` on the end translations,
    ``kt`` ``(m, 3, 3)`` for every element (or for ``elements``)."""
    block = np.zeros((len(kt), 6, 6))
    block[:, :3, :3] = kt
    block[:, 3:, 3:] = kt
    block[:, :3, 3:] = -kt
    block[:, 3:, :3] = -kt
    if elements is None:
        rows, cols = asm._rows, asm._cols
    else:
        rows, cols = _translation_pattern(asm.ends[elements])
    return sp.coo_matrix((block.reshape(-1), (rows, cols)), shape=(asm.n, asm.n)).tocsr()


def geometric_stiffness(asm: Assembly, u: np.ndarray, elements: np.ndarray,
                        N: np.ndarray | None = None) -> sp.csr_matrix:
    """The geometric (string) stiffness ``N/l (I - e e^T)`` of some elements at ``u``
    (``N``: the axial forces at ``u`` when already known)."""
    x = asm.X + u.reshape(-1, 6)[:, :3]
    ends = asm.ends[elements]
    d = x[ends[:, 1]] - x[ends[:, 0]]
    l = np.linalg.norm(d, axis=1)
    e = d / l[:, None]
    if N is None:
        N, _, _ = axial_state(asm, u, asm.unstressed, tangent=False)
    kg = (N[elements] / l)[:, None, None] * (np.eye(3)[None] - e[:, :, None] * e[:, None, :])
    return _two_node_matrix(asm, kg, elements)


def elastic_geometry_update(asm: Assembly, u: np.ndarray) -> sp.csr_matrix:
    """What turns an elastic axial stiffness assembled at the reference geometry into the
    one at the displaced state ``u``: ``sum_e k_e (e e^T at X + u - e e^T at X)`` on the
    end translations, ``k_e`` the element's axial stiffness at its reference length
    (``EA / L``; a dropper's given k). Nastran assembles KGG before any load, at the GRID
    geometry; with LGDISP its tangent at a SOL 106 equilibrium has the element matrices in
    the updated geometry. A messenger's EA / L is about 800 times its N / l, so a chord
    turned by 2e-3 rad couples its axial stiffness into the transverse directions by more
    than the string stiffness itself; the added matrix removes that."""
    x = asm.X + u.reshape(-1, 6)[:, :3]
    d0 = asm.X[asm.ends[:, 1]] - asm.X[asm.ends[:, 0]]
    d1 = x[asm.ends[:, 1]] - x[asm.ends[:, 0]]
    L = np.linalg.norm(d0, axis=1)
    e0, e1 = d0 / L[:, None], d1 / np.linalg.norm(d1, axis=1)[:, None]
    k = np.where(np.isnan(asm.dropper_stiffness), asm.axial_rigidity / L, asm.dropper_stiffness)
    return _two_node_matrix(asm, k[:, None, None] * (e1[:, :, None] * e1[:, None, :]
                                                      - e0[:, :, None] * e0[:, None, :]))


def with_state(asm: Assembly, unstressed: np.ndarray, spring_offsets: np.ndarray) -> Assembly:
    """The same assembly with other unstressed lengths and spring offsets ``(k, 3)``: the
    only things form-finding changes, so nothing else is rebuilt."""
    offset = _nodal(asm.n, asm.model.nodes.index(asm.model.springs.node), spring_offsets)
    return replace(asm, unstressed=np.asarray(unstressed, float),
                   spring_force0=asm.K_spring.diagonal() * offset)


def axial_spring_constant(asm: Assembly, unstressed: np.ndarray) -> np.ndarray:
    """Axial stiffness of every element [N/m]: a dropper's given k, else ``EA / L0``."""
    return np.where(np.isnan(asm.dropper_stiffness), asm.axial_rigidity / unstressed,
                    asm.dropper_stiffness)


def internal_force(asm: Assembly, u: np.ndarray, unstressed: np.ndarray, tangent: bool = True):
    """Total internal force (axial + bending + springs) and tangent stiffness.

    Returns ``(N, f, K)``; ``K`` is None when ``tangent`` is False.
    """
    N, f, K = axial_state(asm, u, unstressed, tangent)
    f = f + asm.K_bend @ u + asm.K_spring @ u - asm.spring_force0
    if tangent:
        K = (K + asm.K_bend + asm.K_spring).tocsr()
    return N, f, K
