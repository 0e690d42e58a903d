"""Result types shared by the reference solver, the OP2 reader and the results file.

Comparing the built-in solver with Nastran is then a subtraction, not a translation.
Arrays are entity-major with node ids alongside: displacements ``(n_steps, n_nodes, 6)``
over (ux, uy, uz, rx, ry, rz) [m, rad]; mode shapes ``(n_modes, n_nodes, 6)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from catenary_io.errors import InputError, Problem
from catenary_io.model import id_positions


def node_positions(node_ids: np.ndarray, wanted) -> np.ndarray:
    """Positions of ``wanted`` node ids in ``node_ids``; names the missing ones."""
    wanted = np.atleast_1d(np.asarray(wanted, dtype=np.int64))
    pos = id_positions(node_ids, wanted)
    if np.any(pos < 0):
        missing = wanted[pos < 0]
        raise InputError(Problem(f"{len(missing)} node(s) are not in this result (first: "
                                 f"{', '.join(str(n) for n in missing[:5])})",
                                 entity="node ids"))
    return pos


def check_matches(result, model) -> None:
    """Raise when a result does not belong to ``model`` (node ids it does not have)."""
    extra = np.setdiff1d(result.node_ids, model.nodes.ids)
    if len(extra) and len(extra) == len(result.node_ids):
        raise InputError(Problem("the result shares no node ids with the model: it is not a "
                                 "result of this model", entity=f"model {model.name}"))
    if len(extra) and not np.all(np.isin(model.nodes.ids, result.node_ids)):
        raise InputError(Problem(f"the result has {len(extra)} node(s) the model does not "
                                 f"have (first: {extra[0]}) and misses some of the model's",
                                 entity=f"model {model.name}"))


@dataclass(frozen=True)
class Increment:
    """One load increment of a nonlinear solve: its load factor and residual history."""

    load_factor: float
    iterations: int
    converged: bool
    residual: tuple[float, ...]  # relative load error per iteration
    displacement_error: tuple[float, ...] = ()
    bisections: int = 0


@dataclass(frozen=True)
class StaticResult:
    """Static displacements per stored load step, axial forces, and the solve history."""

    node_ids: np.ndarray
    displacements: np.ndarray  # (n_steps, n_nodes, 6) [m, rad]
    load_factors: np.ndarray  # (n_steps,)
    element_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    axial_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (n_steps, m) [N]
    history: tuple[Increment, ...] = ()
    axial_stress: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (n_steps, m) [Pa]
    title: str = ""

    @property
    def final(self) -> np.ndarray:
        """Displacements of the last stored step ``(n_nodes, 6)``."""
        return self.displacements[-1]

    def positions(self, reference_xyz: np.ndarray) -> np.ndarray:
        """Deformed node coordinates ``(n_nodes, 3)`` [m] of the last step."""
        return reference_xyz + self.final[:, :3]

    def at(self, node_ids) -> np.ndarray:
        """Last-step displacements ``(k, 6)`` of a subset of nodes, by id."""
        return self.final[node_positions(self.node_ids, node_ids)]


@dataclass(frozen=True)
class ModesResult:
    """Normal modes: eigenvalues [rad^2/s^2], frequencies [Hz], mass-normalised shapes."""

    node_ids: np.ndarray
    eigenvalues: np.ndarray  # (k,)
    shapes: np.ndarray  # (k, n_nodes, 6)
    generalized_mass: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (k,)
    participation: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # (k, 6)
    effective_mass: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # (k, 6) [kg]
    title: str = ""

    @property
    def frequencies(self) -> np.ndarray:
        """Natural frequencies [Hz] (negative eigenvalues give negative values)."""
        lam = np.asarray(self.eigenvalues, dtype=float)
        return np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)

    def __len__(self) -> int:
        return len(self.eigenvalues)

    def at(self, node_ids) -> np.ndarray:
        """Mode shapes ``(k_modes, k_nodes, 6)`` at a subset of nodes, by id."""
        return self.shapes[:, node_positions(self.node_ids, node_ids)]


@dataclass(frozen=True)
class FormFindingReport:
    """What the seed's Annex G reported, after form-finding (SI units)."""

    max_deviation: float  # [m] largest |z - z_target| over the targets
    rms_deviation: float  # [m]
    initial_max_deviation: float  # [m] before form-finding (stress-free droppers)
    untargeted_max_deviation: float  # [m] other survey points (messenger at droppers ...)
    dropper_force: np.ndarray  # (n_d,) [N]
    dropper_length: np.ndarray  # (n_d,) unstressed [m]
    dropper_inclination: np.ndarray  # (n_d,) [m] horizontal offset top - bottom
    dropper_names: tuple[str, ...]
    # wire -> {"tension_N", "min_N", "max_N", "T_over_A_MPa", "max_dev"}; max_dev is the
    # largest |N - N_design| / T (N_design: T, or T - T_stitch between stitch clamps)
    wire_stress: dict
    iterations: tuple[float, ...] = field(default_factory=tuple)  # max deviation per step

    def lines(self) -> list[str]:
        """A short text report."""
        out = [
            f"max deviation from target  {self.max_deviation * 1e3:.3f} mm "
            f"(rms {self.rms_deviation * 1e3:.3f} mm; before form-finding "
            f"{self.initial_max_deviation * 1e3:.1f} mm)",
            f"untargeted survey points   max deviation {self.untargeted_max_deviation * 1e3:.1f}"
            " mm",
            f"dropper forces             {self.dropper_force.min():.1f} to "
            f"{self.dropper_force.max():.1f} N over {len(self.dropper_force)} droppers",
        ]
        if len(self.dropper_inclination):
            k = int(np.argmax(np.abs(self.dropper_inclination)))
            worst = abs(self.dropper_inclination[k]) * 1e3
            out.append(f"dropper inclination        max {worst:.1f} mm ({self.dropper_names[k]})")
        for name, w in self.wire_stress.items():
            out.append(f"wire {name:<10} N {w['min_N'] / 1e3:8.3f} to {w['max_N'] / 1e3:8.3f} kN "
                       f"(T {w['tension_N'] / 1e3:.2f} kN, T/A {w['T_over_A_MPa']:.1f} MPa, "
                       f"max |N - N_design| / T {w['max_dev']:.1e})")
        return out


@dataclass(frozen=True)
class ResultMesh:
    """What a results file keeps of its model: node ids and positions [m], element ids,
    end nodes and roles, and the unstressed lengths [m] where the model had its own."""

    node_ids: np.ndarray
    xyz: np.ndarray  # (n, 3)
    element_ids: np.ndarray
    element_nodes: np.ndarray  # (e, 2) node ids
    element_roles: tuple[str, ...]
    unstressed_length: np.ndarray | None = None

    @classmethod
    def of(cls, model) -> ResultMesh:
        """The mesh of a :class:`catenary_io.model.Model`."""
        return cls(model.nodes.ids, model.nodes.xyz, model.elements.ids, model.elements.nodes,
                   tuple(str(r) for r in model.element_roles), model.unstressed_length)

    def positions(self) -> dict[int, np.ndarray]:
        """Node id -> position [m]."""
        return dict(zip(self.node_ids.tolist(), self.xyz, strict=True))


@dataclass(frozen=True)
class Results:
    """What a results file holds (:func:`catenary_io.results_file.write_results` writes one and
    ``read_results`` reads it back): a title, the mesh, and the static solution, the modes
    and the form-finding report where the run made them."""

    title: str = ""
    mesh: ResultMesh | None = None
    static: StaticResult | None = None
    modes: ModesResult | None = None
    formfinding: FormFindingReport | None = None
