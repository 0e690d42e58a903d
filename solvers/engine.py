"""The contract between the interaction's time loop (:mod:`solvers.interaction`) and the
engines that integrate a line under it, written down.

Two protocols, checked by ``tests/test_engine_contract.py``:

* :class:`InteractionLine`: what the loop reads of a line. Two implement it: the
  linearised line (:class:`solvers.dynamics.LinearLine`, free DOF) and a reduced body or
  chain with its track (:class:`solvers.body_engine.BodyLine`, reduced coordinates);
* :class:`InteractionEngine`: the line's equations of motion in the engine's own vector
  ``z`` (``n`` entries), integrated by HHT-alpha with ``K_eff`` factored once. Three
  implement it: :class:`solvers.dynamics.FullEngine` (``z``: every free DOF, reordered
  for a narrow band), :class:`solvers.dynamics.ModalEngine` and
  :class:`solvers.body_engine.BodyEngine` (``z``: modal coordinates).

The loop never asks which engine it holds: ``kind`` is a label for the result and its
info. Units SI throughout: positions [m], forces [N], compliances [m/N].

Vocabulary. A *track DOF* is what a line's ``wires[i].dofs`` and ``support_dofs`` index
(a free DOF of the linearised line, a row of a body's observation ``O``), -1 where the
motion is held. A *contact observation* (``contact_op``) is the engine's handle on one
contact point, opaque to the loop. *Slots*: every (pantograph, strip, contact wire) at
every step of a block, used where the wire lies under the strip (:class:`ContactSlots`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np


class ContactSlots(NamedTuple):
    """Every contact slot at ``k`` steps (``c`` slots: pantograph x strip x contact wire,
    pantograph-major), as :meth:`solvers.interaction.ContactGeometry.slots` gives them."""

    valid: np.ndarray  # (k, c) bool: the wire lies under the strip
    dof: np.ndarray  # (k, c, 4) int: track DOF of the element's (uz, ry) x 2 ends, 0 if held
    w: np.ndarray  # (k, c, 4): their shape-function weights (0 where held)
    zs: np.ndarray  # (k, c) [m]: the wire's static height at the contact point
    kc: np.ndarray  # (k, c) [N/m]: contact stiffness in series with the local compliance
    owner: np.ndarray  # (k, c) int: the pantograph of each slot


class BlockContacts(NamedTuple):
    """:class:`ContactSlots` of one block as a compiled loop reads them: ``dof`` in the
    engine's order (:meth:`InteractionEngine.to_z`) and ``row (k, c, 4)``, the row of
    each DOF in the block's :class:`ContactTables`."""

    valid: np.ndarray
    dof: np.ndarray
    w: np.ndarray
    row: np.ndarray
    zs: np.ndarray
    kc: np.ndarray
    owner: np.ndarray


class ContactTables(NamedTuple):
    """A block's influence tables at its ``k`` unique contact DOF (engine order).

    ``R (k, k)``: what the contact forces do to each other within the step beyond what the
    loop computes itself (the full engine: ``K_eff^-1`` among them; a modal engine: the
    truncated modes' static flexibility over ``1 + alpha``, zero with every mode);
    ``G (k, n_d)``: each contact DOF's influence on every dropper's elongation at the new
    time; ``CT (k, n)``: the ``K_eff^-1`` columns at them (the full engine, which updates
    its state from them), None for the modal engines (their update is diagonal)."""

    R: np.ndarray
    G: np.ndarray
    CT: np.ndarray | None


class StaticContact(NamedTuple):
    """The line at rest under the pantographs' static forces
    (:func:`solvers.interaction.static_start`)."""

    z: np.ndarray  # (n,) the engine's state [m, or modal]
    heads: np.ndarray  # (n_p,) [m] head heights, from the static state
    forces: np.ndarray  # (c,) [N] contact forces, in the order of ContactGeometry.at
    dropper_corrections: np.ndarray  # (n_d,) [N] slack droppers' force corrections


@dataclass
class LoopState:
    """What a compiled loop reads and advances, as the tuples of arrays it takes (numba's
    nopython functions take arrays and tuples of them, not objects). Built once per run by
    :func:`solvers.interaction.simulate` from the static start; ``state`` and ``records``
    are advanced in place, block by block.

    ``consts (8,)``: ``dt, beta, gamma, a0, a1, alpha`` of the integrator and the
    Rayleigh ``a, b``; ``pans``: ``(Mp, Cp, Kp, Pinv (n_p, m, m), totals (n_p,) [N],
    H (n_p,) [m])``, the pantographs' matrices padded to the largest ``m``, the inverse
    of their effective matrices, static plus aerodynamic force and static head height;
    ``state``: ``(z, zv, za, fprev (n,), q, qv, qa (n_p, m), Lprev (n_p,), slack (n_d,)
    bool)``; ``records``: ``(force, head, contacts (int8), wire_uplift (n_p, n_t),
    support_uplift (n_t, n_s))``; ``operators``: the engine's own constant arrays
    (:meth:`InteractionEngine.compiled_operators`); ``iterations``: the active sets'
    limit per step."""

    consts: np.ndarray
    pans: tuple
    state: tuple
    records: tuple
    operators: tuple
    iterations: int


@runtime_checkable
class InteractionLine(Protocol):
    """A line a pantograph runs on, as the interaction reads it.

    Attributes
    ----------
    n : int
        Size of the line's coordinates (free DOF, or a body's reduced coordinates).
    rayleigh : (float, float)
        Damping ``C = a M + b K`` [1/s, s].
    N0, k_dropper : (n_d,) arrays
        The droppers' static forces [N] and stiffnesses [N/m].
    wires : tuple of :class:`solvers.dynamics.ContactWire`
        The contact wires along x; their ``dofs`` are track DOF.
    support_dofs : (n_s,) int array
        Track DOF of the contact wire's uz at the steady arms (its uplift is recorded).
    support_x : (n_s,) array [m]; support_names : tuple of n_s str
    """

    rayleigh: tuple[float, float]
    N0: np.ndarray
    k_dropper: np.ndarray
    wires: tuple  # of solvers.dynamics.ContactWire (this module is below it)
    support_dofs: np.ndarray
    support_x: np.ndarray
    support_names: tuple[str, ...]

    @property
    def n(self) -> int: ...

    def spans(self) -> np.ndarray:
        """Support abscissae along the track, sorted and unique [m]."""

    def check_run(self, dt: float, start: float | None, end: float | None,
                  analysis: tuple[float, float] | None) -> None:
        """Refuse (InputError) a run this line cannot represent: time step ``dt`` [s],
        ``start``/``end`` and the ``analysis`` section [m] as in
        :class:`catenary_io.contact.InteractionSettings`."""

    def in_modes(self, engine: str) -> bool:
        """Whether the engine named ``engine`` ('full' or 'modal') integrates this line
        in its modes: its set-up (an eigensolve) then costs more than a run, so a sweep
        builds it once for all its speeds."""

    def make_engine(self, integrator: Any, engine: str, f_cut: float) -> InteractionEngine:
        """The engine named ``engine`` ('full' or 'modal', with the cut-off ``f_cut``
        [Hz]) on this line with the HHT constants ``integrator``
        (:class:`solvers.dynamics.Integrator`)."""


@runtime_checkable
class InteractionEngine(Protocol):
    """A line's equations of motion in the engine's vector ``z (n,)``, with everything the
    static start and the time loop ask of them.

    Attributes
    ----------
    kind : str
        A label for the result ('full', 'modal', 'body'); no caller branches on it.
    n : int
        Size of ``z``: DOF, or modes.
    modes : int or None
        The number of modes integrated, None where ``z`` holds DOF (for the result's info).
    f_cut : float or None
        The modes' cut-off [Hz], None where ``z`` holds DOF.
    Dt : (n_d, n) array or sparse matrix
        Dropper elongations [m] of a state ``z``: ``delta = Dt @ z``.
    """

    kind: str
    n: int
    f_cut: float | None
    Dt: Any

    @property
    def modes(self) -> int | None: ...

    def to_z(self, dofs: np.ndarray) -> np.ndarray:
        """Track DOF ``dofs`` (any shape, -1 held) as indices into what the engine's
        compiled loop and :meth:`contact_tables` index (-1 stays -1): positions in ``z``
        for the full engine, the DOF themselves (rows of ``phi``) for a modal one."""

    def contact_op(self, dofs: np.ndarray, w: np.ndarray) -> Any:
        """The observation of one contact point: the element's track DOF ``dofs (4,)``
        (-1 held) with their shape-function weights ``w (4,)``. Opaque to the caller; it
        goes to :meth:`observe` and :meth:`inject`."""

    def observe(self, z: np.ndarray, op: Any) -> float:
        """The wire's dynamic deflection [m] at the contact point ``op`` in state ``z``."""

    def inject(self, ops: list, lam, mu: np.ndarray) -> np.ndarray:
        """The force vector ``(n,)`` of contact forces ``lam (c,)`` [N] at the contact
        points ``ops`` and the slack droppers' corrections ``mu (n_d,)`` [N] (``mu``
        empty: none)."""

    def static_solve(self, f: np.ndarray) -> np.ndarray:
        """The static state ``z (n,)`` under the force ``f (n,)`` (``K z = f``)."""

    def values(self, z: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """The line's displacement [m] at ``positions`` (from :meth:`to_z`) in state ``z``."""

    def contact_tables(self, pos: np.ndarray, pairs: np.ndarray) -> ContactTables:
        """The influence tables of a block at its unique contact positions ``pos (k,)``
        (from :meth:`to_z`); ``pairs (p, 2)``: the pairs of rows of ``pos`` that meet at
        one step (the full engine's columns cover every pair and it ignores them)."""

    def compiled_operators(self, supports: np.ndarray) -> tuple:
        """The engine's constant arrays for its compiled loop (:attr:`LoopState.operators`),
        with the observation of the support uplift at ``supports`` (from :meth:`to_z`)."""

    def run_block(self, loop: LoopState, first: int, last: int, slots: BlockContacts,
                  tables: ContactTables) -> int:
        """Advance ``loop`` over the steps ``first .. last - 1`` (``slots`` indexed by
        ``step - first``). Returns -1 when every step is done, else the step whose active
        sets did not settle (``loop`` then holds the step before), or -2 when a linear
        solve failed."""
