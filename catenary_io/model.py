"""The catenary model: the one validated data type every stage reads.

Conventions
-----------
* SI units: m, kg, s, N, Pa. Coordinates: x along the track, y lateral (stagger),
  z vertical, up. Gravity acts along ``gravity`` (default ``(0, 0, -9.80665)``).
* Arrays are entity-major: ``nodes.xyz`` is ``(n_nodes, 3)``, ``elements.nodes`` is
  ``(n_elements, 2)`` node ids.
* Every element belongs to one :class:`Wire` (a contact wire, messenger, stitch wire or a
  dropper of one tension section); its behaviour follows the wire's role (droppers carry
  tension only) and conductor.
* Each contact wire and messenger is tensioned at its OWN anchor node
  (:class:`Forces`); stitch wires carry a pretension (``Wire.tension``) the solver imposes
  as an initial strain (Nastran: a temperature drop ``dT = -T / (E A alpha)``).
* ``points`` are the surveyed or designed positions (the *target geometry*) with their
  roles; the equilibrium must reproduce them (form-finding).
* The node coordinates are the reference geometry. ``unstressed_length`` (optional, one
  per element) gives each element's stress-free length; form-finding sets it. Without
  it a wire element is stress-free at ``L_ref / (1 + T / EA)`` (its wire's tension at
  the reference geometry) and a dropper at its reference length.

Checks run on construction and name the offending entity; edits return new models
(``dataclasses.replace`` re-runs the checks). Every array a model and its tables hold is
read-only (``numpy``: "assignment destination is read-only"), so no stage can change a
model behind another's back: build a new array and ``model.replace(...)`` it in.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from catenary_io.errors import ModelError, Problem
from catenary_io.library import Component, Conductor

WIRE_ROLES = ("contact_wire", "messenger_wire", "stitch_wire", "dropper")
POINT_ROLES = ("point", "anchor", "tension", "support", "steady_arm", "dropper", "clamp",
               "insulator", "connector", "stitch_end")
SPRING_ROLES = ("support", "steady_arm")
DEFAULT_GRAVITY = (0.0, 0.0, -9.80665)


def _writable(a) -> bool:
    """Whether ``a`` or an array it views can still be written."""
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return True
        a = a.base
    return False


def read_only(a, dtype, shape=(-1,)) -> np.ndarray:
    """``a`` as a read-only ``dtype`` array of ``shape`` that only the model holds.

    Converted without a copy when the conversion makes a new array (a list, another dtype)
    or ``a`` is read-only already (another model's array); copied when it would share
    memory with an array its caller can still write, so the caller's array stays writable
    and a write to it cannot change the model.
    """
    out = np.asarray(a, dtype=dtype).reshape(shape)
    if isinstance(a, np.ndarray) and np.may_share_memory(out, a) and _writable(a):
        out = out.copy()
    return _freeze(out)


def _freeze(out: np.ndarray) -> np.ndarray:
    """``out`` and the temporaries it views (all the model's own) made read-only."""
    view = out
    while isinstance(view, np.ndarray):
        view.setflags(write=False)
        view = view.base
    return out


class _ReadOnlyArrays:
    """Arrays read-only again after unpickling or ``copy.deepcopy`` (a worker process's
    model), which restore the fields without ``__post_init__``."""

    def __setstate__(self, state: dict):
        for name, value in state.items():
            object.__setattr__(self, name,
                               _freeze(value) if isinstance(value, np.ndarray) else value)


def _ints(a) -> np.ndarray:
    return read_only(a, np.int64)


def _floats(a, shape) -> np.ndarray:
    return read_only(a, float, shape)


def _strs(a) -> np.ndarray:
    return read_only(list(a), object)


def id_positions(ids: np.ndarray, wanted) -> np.ndarray:
    """Positions of the ``wanted`` ids in ``ids``; -1 where one is not there."""
    wanted = np.asarray(wanted, dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    pos = np.searchsorted(sorted_ids, wanted)
    pos = np.clip(pos, 0, max(len(sorted_ids) - 1, 0))
    found = (sorted_ids[pos] == wanted) if len(sorted_ids) else np.zeros(wanted.shape, bool)
    return np.where(found, order[pos] if len(order) else -1, -1)


@dataclass(frozen=True)
class DropperSpec:
    """How a dropper hangs: joint labels of its ends and clamp data (survey level).

    ``top_mass``/``bottom_mass`` [kg] override the clamp components when finite.
    """

    top: str
    bottom: str
    top_clamp: str = "clamp-dropper-mw"
    bottom_clamp: str = "clamp-dropper-cw"
    top_mass: float = math.nan
    bottom_mass: float = math.nan


@dataclass(frozen=True)
class Wire:
    """A continuous conductor run of one tension section.

    ``tension`` [N]: the anchored tension of a contact wire or messenger, the pretension
    of a stitch wire, 0 for a dropper. ``element_length`` [m]: the mesh size it was built
    with. ``stiffness`` [N/m]: a dropper's axial stiffness when given instead of EA/L.
    """

    name: str
    role: str
    section: str
    conductor: str
    tension: float
    element_length: float = math.nan
    stiffness: float = math.nan
    dropper: DropperSpec | None = None


@dataclass(frozen=True)
class Nodes(_ReadOnlyArrays):
    """Node ids ``(n,)`` and coordinates ``xyz`` ``(n, 3)`` [m]."""

    ids: np.ndarray
    xyz: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "ids", _ints(self.ids))
        object.__setattr__(self, "xyz", _floats(self.xyz, (-1, 3)))

    def __len__(self) -> int:
        return len(self.ids)

    def index(self, ids) -> np.ndarray:
        """Row positions of node ``ids``; -1 where an id is unknown."""
        return id_positions(self.ids, ids)


@dataclass(frozen=True)
class Elements(_ReadOnlyArrays):
    """Two-node line elements: ids ``(m,)``, node ids ``(m, 2)``, wire index ``(m,)``."""

    ids: np.ndarray
    nodes: np.ndarray
    wire: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "ids", _ints(self.ids))
        object.__setattr__(self, "nodes", read_only(self.nodes, np.int64, (-1, 2)))
        object.__setattr__(self, "wire", _ints(self.wire))

    def __len__(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class SurveyPoints(_ReadOnlyArrays):
    """The target geometry: surveyed/designed points, the node each became, and roles.

    ``xyz`` ``(p, 3)`` [m]; ``mass`` ``(p,)`` [kg], NaN where the component's mass applies.
    """

    node: np.ndarray
    wire: np.ndarray
    xyz: np.ndarray
    role: np.ndarray
    joint: np.ndarray
    component: np.ndarray
    mass: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "node", _ints(self.node))
        object.__setattr__(self, "wire", _ints(self.wire))
        object.__setattr__(self, "xyz", _floats(self.xyz, (-1, 3)))
        for name in ("role", "joint", "component"):
            object.__setattr__(self, name, _strs(getattr(self, name)))
        object.__setattr__(self, "mass", _floats(self.mass, (-1,)))

    def __len__(self) -> int:
        return len(self.node)


@dataclass(frozen=True)
class PointMasses(_ReadOnlyArrays):
    """Lumped masses [kg] at nodes, with their kind and a label naming what they are."""

    node: np.ndarray
    mass: np.ndarray
    kind: np.ndarray
    label: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "node", _ints(self.node))
        object.__setattr__(self, "mass", _floats(self.mass, (-1,)))
        object.__setattr__(self, "kind", _strs(self.kind))
        object.__setattr__(self, "label", _strs(self.label))

    def __len__(self) -> int:
        return len(self.node)


@dataclass(frozen=True)
class Springs(_ReadOnlyArrays):
    """Grounded translational springs: node ``(k,)``, stiffness ``(k, 3)`` [N/m] (x, y, z)."""

    node: np.ndarray
    stiffness: np.ndarray
    role: np.ndarray
    label: np.ndarray
    offset: np.ndarray | None = None  # (k, 3) [m]: unloaded spring position - node position

    def __post_init__(self):
        object.__setattr__(self, "node", _ints(self.node))
        object.__setattr__(self, "stiffness", _floats(self.stiffness, (-1, 3)))
        object.__setattr__(self, "role", _strs(self.role))
        object.__setattr__(self, "label", _strs(self.label))
        offset = np.zeros((len(self.node), 3)) if self.offset is None else self.offset
        object.__setattr__(self, "offset", _floats(offset, (-1, 3)))

    def __len__(self) -> int:
        return len(self.node)


@dataclass(frozen=True)
class Constraints(_ReadOnlyArrays):
    """Fixed DOF: node ``(c,)`` and mask ``(c, 6)`` over (ux, uy, uz, rx, ry, rz)."""

    node: np.ndarray
    dofs: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "node", _ints(self.node))
        object.__setattr__(self, "dofs", read_only(self.dofs, bool, (-1, 6)))

    def __len__(self) -> int:
        return len(self.node)


@dataclass(frozen=True)
class Forces(_ReadOnlyArrays):
    """Anchor tension forces: node ``(t,)``, force ``(t, 3)`` [N], the wire each tensions."""

    node: np.ndarray
    vector: np.ndarray
    wire: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "node", _ints(self.node))
        object.__setattr__(self, "vector", _floats(self.vector, (-1, 3)))
        object.__setattr__(self, "wire", _ints(self.wire))

    def __len__(self) -> int:
        return len(self.node)


def _empty_points() -> SurveyPoints:
    return SurveyPoints([], [], np.zeros((0, 3)), [], [], [], [])


@dataclass(frozen=True)
class Model(_ReadOnlyArrays):
    """A validated catenary model (see the module docstring for conventions)."""

    name: str
    nodes: Nodes
    elements: Elements
    wires: tuple[Wire, ...]
    conductors: dict[str, Conductor]
    constraints: Constraints
    forces: Forces
    masses: PointMasses = field(default_factory=lambda: PointMasses([], [], [], []))
    springs: Springs = field(default_factory=lambda: Springs([], np.zeros((0, 3)), [], []))
    points: SurveyPoints = field(default_factory=_empty_points)
    components: dict[str, Component] = field(default_factory=dict)
    gravity: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_GRAVITY))
    meta: dict = field(default_factory=dict)
    unstressed_length: np.ndarray | None = None  # (m,) [m]; None: from tensions (see solvers)

    def __post_init__(self):
        object.__setattr__(self, "wires", tuple(self.wires))
        object.__setattr__(self, "gravity", _floats(self.gravity, (3,)))
        if self.unstressed_length is not None:
            object.__setattr__(self, "unstressed_length",
                               _floats(self.unstressed_length, (-1,)))
        problems = check_model(self)
        if problems:
            raise ModelError(problems)

    # -- derived quantities (cheap, computed on demand) --------------------------------
    @property
    def element_roles(self) -> np.ndarray:
        """Role of each element ``(m,)`` (its wire's role)."""
        roles = np.array([w.role for w in self.wires], dtype=object)
        return roles[self.elements.wire]

    def element_xyz(self) -> np.ndarray:
        """End coordinates of every element ``(m, 2, 3)`` [m]."""
        return self.nodes.xyz[self.nodes.index(self.elements.nodes)]

    def element_lengths(self) -> np.ndarray:
        """Element lengths ``(m,)`` [m] in the reference geometry."""
        ends = self.element_xyz()
        return np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)

    def element_property(self, name: str) -> np.ndarray:
        """A conductor attribute (e.g. ``'area'``) per element ``(m,)``."""
        per_wire = np.array([getattr(self.conductors[w.conductor], name) for w in self.wires])
        return per_wire[self.elements.wire]

    @property
    def is_planar(self) -> bool:
        """True when every node lies in the x-z plane (y = 0): a 2D survey."""
        return bool(np.all(np.abs(self.nodes.xyz[:, 1]) < 1e-9))

    @property
    def sections(self) -> list[str]:
        """Tension section names in order of first appearance."""
        return list(dict.fromkeys(w.section for w in self.wires))

    def wire_mass(self) -> float:
        """Mass of all wire elements [kg]."""
        return float(np.sum(self.element_lengths() * self.element_property("mass_per_length")))

    def total_mass(self) -> float:
        """Wires plus point masses [kg]."""
        return self.wire_mass() + float(np.sum(self.masses.mass))

    def wire_index(self, name: str) -> int:
        for i, w in enumerate(self.wires):
            if w.name == name:
                return i
        raise KeyError(name)

    def wire_nodes(self, index: int) -> np.ndarray:
        """Node ids of one wire in order along it (the wire's elements are a chain)."""
        sel = self.elements.nodes[self.elements.wire == index]
        if len(sel) == 0:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([sel[:, 0], sel[-1:, 1]])

    def replace(self, **changes) -> Model:
        """A new model with ``changes`` applied (checks run again)."""
        return dataclasses.replace(self, **changes)


def _entity(model: Model, element_pos: int) -> str:
    wire = model.elements.wire[element_pos]
    name = model.wires[wire].name if 0 <= wire < len(model.wires) else "?"
    return f"element {model.elements.ids[element_pos]} (wire {name})"


def check_model(model: Model) -> list[Problem]:
    """Consistency checks; returns every problem found (empty when the model is sound).

    Ids and coordinates, wires, conductors, elements, references to nodes and the values
    of the other entities first; only a model that passes them all is checked for parts
    that nothing holds (:func:`_check_connected`).
    """
    els = model.elements
    node_pos = model.nodes.index(els.nodes) if len(els) else np.zeros((0, 2), dtype=int)
    problems = (_check_ids(model) + _check_wires(model) + _check_conductors(model)
                + _check_elements(model, node_pos) + _check_references(model)
                + _check_values(model))
    return problems or _check_connected(model, node_pos)


def _repeated(ids: np.ndarray, what: str) -> list[Problem]:
    """Ids used more than once (the first five)."""
    uniq, counts = np.unique(ids, return_counts=True)
    return [Problem(f"{what} id {i} is used more than once", entity=f"{what} {i}")
            for i in uniq[counts > 1][:5]]


def _check_ids(model: Model) -> list[Problem]:
    """Node and element ids unique, node ids positive, coordinates finite."""
    nodes = model.nodes
    p = _repeated(nodes.ids, "node") + _repeated(model.elements.ids, "element")
    bad = np.where(~np.isfinite(nodes.xyz).all(axis=1))[0]
    p += [Problem("coordinates are not finite (NaN or inf)", entity=f"node {nodes.ids[i]}")
          for i in bad[:5]]
    if np.any(nodes.ids <= 0):
        first = nodes.ids[nodes.ids <= 0][0]
        p.append(Problem("node ids must be positive", entity=f"node {first}"))
    return p


def _check_wires(model: Model) -> list[Problem]:
    """Wire names unique; each wire's role, conductor and tension."""
    names = [w.name for w in model.wires]
    p = [Problem("wire name used more than once", entity=f"wire {n}")
         for n in dict.fromkeys(n for n in names if names.count(n) > 1)]
    for w in model.wires:
        entity = f"wire {w.name}"
        if w.role not in WIRE_ROLES:
            p.append(Problem(f"unknown role '{w.role}' (expected {', '.join(WIRE_ROLES)})",
                             entity=entity))
        if w.conductor not in model.conductors:
            p.append(Problem(f"conductor '{w.conductor}' is not defined", entity=entity))
        if not math.isfinite(w.tension) or w.tension < 0:
            p.append(Problem(f"tension {w.tension} N must be finite and not negative",
                             entity=entity))
        elif (w.role in ("contact_wire", "messenger_wire") and w.tension <= 0
              and model.unstressed_length is None):  # its tension sets its pre-strain
            p.append(Problem("a contact wire or messenger needs a positive tension",
                             entity=entity))
    return p


def _check_conductors(model: Model) -> list[Problem]:
    """Area, mass per length and Young's modulus of every conductor positive."""
    return [Problem(f"{attr} must be positive", entity=f"conductor {c.name}")
            for c in model.conductors.values()
            for attr in ("area", "mass_per_length", "youngs_modulus")
            if not getattr(c, attr) > 0]


def _check_elements(model: Model, node_pos: np.ndarray) -> list[Problem]:
    """Elements on existing nodes and wires, of non-zero length; every wire has elements,
    a dropper exactly one. ``node_pos``: ``(m, 2)`` positions of the end nodes (-1: none)."""
    nodes, els = model.nodes, model.elements
    p = [Problem("refers to a node that does not exist", entity=_entity(model, i))
         for i in np.where((node_pos < 0).any(axis=1))[0][:5]]
    bad_wire = (els.wire < 0) | (els.wire >= len(model.wires))
    p += [Problem(f"refers to wire index {els.wire[i]} that does not exist",
                  entity=f"element {els.ids[i]}") for i in np.where(bad_wire)[0][:5]]
    ok = ~(node_pos < 0).any(axis=1) & ~bad_wire
    if not (len(els) and ok.any()):
        return p
    ends = nodes.xyz[node_pos[ok]]
    length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    scale = max(float(np.ptp(nodes.xyz, axis=0).max()) if len(nodes) else 1.0, 1.0)
    p += [Problem("has zero length (both ends at the same point)", entity=_entity(model, i))
          for i in np.where(ok)[0][length < 1e-9 * scale][:5]]
    counts = np.bincount(els.wire[ok], minlength=len(model.wires))
    for w, wire in enumerate(model.wires):
        if counts[w] == 0:
            p.append(Problem("has no elements", entity=f"wire {wire.name}"))
        elif wire.role == "dropper" and counts[w] != 1:
            p.append(Problem(f"a dropper is one element, found {counts[w]}",
                             entity=f"wire {wire.name}"))
    return p


def _check_references(model: Model) -> list[Problem]:
    """Point masses, springs, constraints, forces and survey points on existing nodes."""
    p = []
    for ids, what in ((model.masses.node, "point mass"), (model.springs.node, "spring"),
                      (model.constraints.node, "constraint"), (model.forces.node, "force"),
                      (model.points.node, "survey point")):
        pos = model.nodes.index(ids)
        p += [Problem(f"refers to node {ids[i]} that does not exist", entity=what)
              for i in np.where(pos < 0)[0][:5]]
    return p


def _check_values(model: Model) -> list[Problem]:
    """Masses, spring stiffnesses and offsets, forces, unstressed lengths and gravity
    finite and in range."""
    masses, springs = model.masses, model.springs
    ul = model.unstressed_length
    checks = [
        (np.all(np.isfinite(masses.mass)) and not np.any(masses.mass < 0), "point mass",
         "point masses must be finite and not negative"),
        (np.all(np.isfinite(springs.stiffness)) and not np.any(springs.stiffness < 0),
         "spring", "spring stiffness must be finite and not negative (rigid supports are "
         "constraints)"),
        (np.all(np.isfinite(model.forces.vector)), "force", "force vectors must be finite"),
        (springs.offset.shape == springs.stiffness.shape
         and np.all(np.isfinite(springs.offset)), "spring",
         "spring offsets must be finite, one (x, y, z) per spring"),
        (ul is None or (ul.shape == (len(model.elements),) and np.all(np.isfinite(ul))
                        and not np.any(ul <= 0)), "unstressed_length",
         "unstressed lengths must be positive, one per element"),
        (np.all(np.isfinite(model.gravity)), "gravity", "gravity must be finite"),
    ]
    return [Problem(message, entity=entity) for ok, entity, message in checks if not ok]


def _check_connected(model: Model, node_pos: np.ndarray) -> list[Problem]:
    """Every connected part must be held by a constraint or a spring."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(model.nodes)
    if n == 0:
        return [Problem("the model has no nodes")]
    graph = coo_matrix((np.ones(len(node_pos)), (node_pos[:, 0], node_pos[:, 1])), shape=(n, n))
    n_parts, label = connected_components(graph, directed=False)
    held = np.zeros(n_parts, dtype=bool)
    for ids in (model.constraints.node, model.springs.node):
        pos = model.nodes.index(ids)
        held[label[pos[pos >= 0]]] = True
    problems = []
    used = np.zeros(n, dtype=bool)
    used[node_pos.reshape(-1)] = True
    for i in np.where(~used)[0][:5]:
        problems.append(Problem("is not connected to any element",
                                entity=f"node {model.nodes.ids[i]}"))
    for part in np.where(~held)[0][:5]:
        first = int(np.where(label == part)[0][0])
        if not used[first]:
            continue
        el = int(np.where((node_pos == first).any(axis=1))[0][0])
        problems.append(Problem("belongs to a part that is not connected to any support, "
                                "anchor or spring", entity=f"node {model.nodes.ids[first]} "
                                f"({_entity(model, el)})"))
    return problems


def element_tension(model: Model) -> np.ndarray:
    """Design axial force of every element [N] in the assembled state.

    A wire's elements carry its tension; a messenger between the two clamps of a
    pretensioned stitch wire carries its tension less the stitch wire's (the stitch wire
    pulls its clamps together); droppers carry nothing by default (form-finding sets them).
    """
    tension = np.array([w.tension if w.role != "dropper" else 0.0 for w in model.wires])
    per_element = tension[model.elements.wire].astype(float)
    messengers = [i for i, w in enumerate(model.wires) if w.role == "messenger_wire"]
    chains = {i: model.wire_nodes(i) for i in messengers}
    for s_idx, w in enumerate(model.wires):
        if w.role != "stitch_wire" or w.tension <= 0:
            continue
        a, b = model.wire_nodes(s_idx)[[0, -1]]
        for i, chain in chains.items():
            ia, ib = np.where(chain == a)[0], np.where(chain == b)[0]
            if len(ia) and len(ib):
                lo, hi = sorted((int(ia[0]), int(ib[0])))
                elements = np.where(model.elements.wire == i)[0]  # in chain order
                per_element[elements[lo:hi]] -= w.tension
                break
    return per_element


def default_unstressed_lengths(model: Model) -> np.ndarray:
    """Unstressed lengths ``L_ref / (1 + N / EA)`` with the design forces of
    :func:`element_tension` (what a model without ``unstressed_length`` means)."""
    return model.element_lengths() / (1.0 + element_tension(model)
                                      / model.element_property("axial_stiffness"))
