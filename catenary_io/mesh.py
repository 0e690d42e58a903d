"""Survey -> model: semantic checks and meshing; model -> survey for the way back.

Meshing puts a node at every survey point and splits each segment between two points
into equal elements no longer than the wire's element length (so no slivers appear
between attachment points). Points sharing a ``joint`` label become one node. Each
dropper is one tension-only element between its top and bottom nodes.

Boundary conditions follow the point roles:

* ``anchor``: ux, uy, uz and the torsion rx fixed (fixed termination);
* ``tension``: uy, uz, rx fixed, and the wire's tension acts along the track axis,
  pointing away from the wire (a balance weight on a pulley);
* ``support`` / ``steady_arm``: the component's stiffness per direction; ``inf``
  becomes a constraint, a finite value a grounded spring, 0 nothing.

Size budget
-----------
The node count is worked out from the survey before anything is allocated, and a mesh
over the budget is refused with its size, the budget and the wire and segment that need
the most nodes (a coordinate typed in mm in a file in m makes a wire 1000 times longer).
The budget is ``DEFAULT_MAX_NODES`` (1 000 000 nodes; the 2.2 km example line has about
13 000, the presets about 3 000). One mechanism raises it everywhere, the CLI included:
the environment variable ``CATENARY_MAX_NODES`` (``CATENARY_MAX_NODES=5000000 catenary
...``); code may pass ``build_model(survey, max_nodes=...)``, which wins over it.

Every problem names the survey file and line. The model's own checks
(:func:`catenary_io.model.check_model`) run last; should one of them still fail, its
problem is placed at the survey line of the node, element or wire it names.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections import defaultdict

import numpy as np

from catenary_io.errors import InputError, ModelError, Problem
from catenary_io.library import Library, builtin_library
from catenary_io.model import (
    Constraints,
    DropperSpec,
    Elements,
    Forces,
    Model,
    Nodes,
    PointMasses,
    Springs,
    SurveyPoints,
    Wire,
)
from catenary_io.survey import DropperRow, PointRow, Survey, WireRow

JOINT_TOLERANCE = 0.005  # m: points of one joint must agree to this
DUPLICATE_TOLERANCE = 0.001  # m: consecutive points closer than this are duplicates
DEFAULT_MAX_NODES = 1_000_000  # the size budget (module docstring)
MAX_NODES_VARIABLE = "CATENARY_MAX_NODES"

DEFAULT_COMPONENT = {
    "steady_arm": "steady-arm-generic",
    "support": "support-rigid",
    "clamp": "clamp-generic",
    "insulator": "insulator-generic",
    "connector": "connector-generic",
}
COMPONENT_ROLE_KIND = {"steady_arm": ("steady_arm",), "support": ("support",),
                       "clamp": ("clamp", "dropper_clamp"), "insulator": ("insulator",),
                       "connector": ("connector",), "dropper": ("dropper_clamp", "clamp"),
                       "stitch_end": ("clamp",), "point": ("clamp", "insulator", "connector")}
ANCHOR_DOFS = (True, True, True, True, False, False)
TENSION_DOFS = (False, True, True, True, False, False)


class _Collector:
    def __init__(self, source: str):
        self.source = source
        self.problems: list[Problem] = []

    def add(self, message: str, line: int | None = None, field: str | None = None,
            entity: str | None = None):
        self.problems.append(Problem(message, self.source, line, field, entity))


def build_model(survey: Survey, *, max_nodes: int | None = None) -> Model:
    """Check a survey's cross-references and mesh it into a validated :class:`Model`.

    ``max_nodes``: the size budget (default: ``CATENARY_MAX_NODES`` or
    ``DEFAULT_MAX_NODES``); a bigger mesh is refused before it is built.
    """
    budget = node_budget(max_nodes)
    c = _Collector(survey.source)
    lib = survey.library
    wires = _check_wires(survey, lib, c)
    by_wire = _group_points(survey, wires, c)
    joints = _check_joints(survey, c)
    _check_droppers(survey, wires, joints, lib, c)
    _check_point_components(survey, lib, c)
    if c.problems:
        raise InputError(c.problems)
    divisions = {name: _divisions(by_wire[name], _element_length(survey, w))
                 for name, w in wires.items()}
    _check_size(survey, wires, by_wire, divisions, budget, c)
    if c.problems:
        raise InputError(c.problems)
    return _mesh(survey, wires, by_wire, divisions, lib)


def node_budget(max_nodes: int | None = None) -> int:
    """The node budget: ``max_nodes``, else ``$CATENARY_MAX_NODES``, else the default."""
    if max_nodes is None:
        text = os.environ.get(MAX_NODES_VARIABLE, "").strip()
        if not text:
            return DEFAULT_MAX_NODES
        if not text.isdigit() or int(text) < 1:
            raise InputError(Problem(f"{MAX_NODES_VARIABLE}='{text}' is not a positive whole "
                                     "number of nodes", entity="environment"))
        return int(text)
    if isinstance(max_nodes, bool) or not isinstance(max_nodes, int) or max_nodes < 1:
        raise InputError(Problem(f"max_nodes={max_nodes!r} is not a positive whole number"))
    return max_nodes


def _element_length(survey: Survey, w: WireRow) -> float:
    return w.element_length if w.element_length > 0 else survey.element_length


def _xyz(points: list[PointRow]) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points], dtype=float).reshape(-1, 3)


def _divisions(points: list[PointRow], h: float) -> np.ndarray:
    """Elements per segment between consecutive points ``(len(points) - 1,)``, as floats
    (a huge or infinite count stays countable)."""
    length = np.linalg.norm(np.diff(_xyz(points), axis=0), axis=1)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        n = np.ceil(length / h - 1e-9)
    return np.where(np.isnan(n), np.inf, np.maximum(n, 1.0))


def _check_size(survey: Survey, wires: dict[str, WireRow], by_wire, divisions,
                budget: int, c: _Collector) -> None:
    """Refuse, before allocating, a mesh with more nodes than ``budget``."""
    interior = {name: float(np.sum(n - 1.0)) for name, n in divisions.items()}
    joints = {p.joint for p in survey.points if p.joint and p.wire in wires}
    at_points = sum(1 for p in survey.points if p.wire in wires and not p.joint) + len(joints)
    total = sum(interior.values()) + at_points
    if total <= budget:
        return
    name = max(interior, key=interior.get)
    w, pts, n = wires[name], by_wire[name], divisions[name]
    k = int(np.argmax(n))
    a, b = pts[k], pts[k + 1]
    step = np.diff(_xyz([a, b]), axis=0)[0]
    between = f" between lines {a.line} and {b.line}" if a.line else ""
    c.add(f"the mesh would have {_count(total)} nodes, over the budget of {budget} "
          f"(wire '{name}' alone needs {_count(interior[name])} at "
          f"{_element_length(survey, w):g} m elements, {_count(n[k])} of them{between}: "
          f"{np.linalg.norm(step):.6g} m apart); check the coordinates and element_length, "
          f"or raise the budget with the environment variable {MAX_NODES_VARIABLE} "
          f"(or build_model(..., max_nodes=...))",
          b.line, f"[points] {'xyz'[int(np.argmax(np.abs(step)))]}", f"wire {name}")


def _check_wires(survey: Survey, lib: Library, c: _Collector) -> dict[str, WireRow]:
    wires: dict[str, WireRow] = {}
    for w in survey.wires:
        if w.name in wires:
            c.add(f"wire '{w.name}' is defined twice (first at line {wires[w.name].line})",
                  w.line, "[wires] wire")
            continue
        wires[w.name] = w
        if w.conductor not in lib.conductors:
            c.add(f"unknown wire type '{w.conductor}' (not in the conductor library)",
                  w.line, "[wires] conductor")
        if w.role in ("contact_wire", "messenger_wire", "stitch_wire") and not w.tension > 0:
            c.add(f"a {w.role.replace('_', ' ')} needs a positive tension", w.line,
                  "[wires] tension")
    return wires


def _group_points(survey: Survey, wires: dict[str, WireRow], c: _Collector):
    by_wire: dict[str, list[PointRow]] = defaultdict(list)
    for p in survey.points:
        if p.wire not in wires:
            c.add(f"wire '{p.wire}' is not defined in [wires]", p.line, "[points] wire")
            continue
        by_wire[p.wire].append(p)
    for name, w in wires.items():
        pts = by_wire.get(name, [])
        if len(pts) < 2:
            c.add(f"wire '{name}' has {len(pts)} point(s); at least 2 are needed", w.line,
                  "[wires] wire")
            continue
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            d = math.dist((a.x, a.y, a.z), (b.x, b.y, b.z))
            if d < DUPLICATE_TOLERANCE:
                c.add(f"duplicated point: same position as line {a.line} on wire '{name}'",
                      b.line, "[points] x")
            elif b.x <= a.x:
                c.add(f"points of wire '{name}' must be in increasing x (x = {b.x:g} m after "
                      f"{a.x:g} m at line {a.line})", b.line, "[points] x")
        ends = (pts[0], pts[-1])
        for p in pts[1:-1]:
            if p.role in ("anchor", "tension"):
                c.add(f"role '{p.role}' is only allowed at the first or last point of a wire",
                      p.line, "[points] role")
        if w.role in ("contact_wire", "messenger_wire"):
            roles = [p.role for p in ends]
            if any(r not in ("anchor", "tension") for r in roles) or "anchor" not in roles:
                c.add(f"section '{w.section}': wire '{name}' has no anchor; its first and last "
                      "points must be 'anchor' or 'tension', at least one 'anchor'",
                      ends[1].line if roles[0] in ("anchor", "tension") and roles[1] not in
                      ("anchor", "tension") else ends[0].line,
                      "[points] role")
        elif w.role == "stitch_wire":
            for p in ends:
                if not p.joint:
                    c.add(f"stitch wire '{name}' must end on a joint shared with its messenger",
                          p.line, "[points] joint")
    return by_wire


def _check_joints(survey: Survey, c: _Collector) -> dict[str, list[PointRow]]:
    joints: dict[str, list[PointRow]] = defaultdict(list)
    for p in survey.points:
        if p.joint:
            joints[p.joint].append(p)
    for label, pts in joints.items():
        seen = {}
        for p in pts:
            if p.wire in seen:
                c.add(f"joint '{label}' appears twice on wire '{p.wire}' (also line "
                      f"{seen[p.wire]})", p.line, "[points] joint")
            seen[p.wire] = p.line
            d = math.dist((p.x, p.y, p.z), (pts[0].x, pts[0].y, pts[0].z))
            if d > JOINT_TOLERANCE:
                c.add(f"joint '{label}' is {d * 1000:.1f} mm away from its point at line "
                      f"{pts[0].line} (tolerance {JOINT_TOLERANCE * 1000:g} mm)", p.line,
                      "[points] joint")
    return joints


def _check_droppers(survey, wires, joints, lib, c: _Collector) -> None:
    used: set[str] = set()
    names: dict[str, int | None] = {}
    for d in survey.droppers:
        if d.name in names:
            c.add(f"dropper '{d.name}' is defined twice (first at line {names[d.name]})",
                  d.line, "[droppers] dropper")
        elif d.name in wires:
            c.add(f"dropper '{d.name}' has the name of a wire (line {wires[d.name].line})",
                  d.line, "[droppers] dropper")
        names[d.name] = d.line
        if d.conductor not in lib.conductors:
            c.add(f"unknown wire type '{d.conductor}' (not in the conductor library)", d.line,
                  "[droppers] conductor")
        for clamp, col in ((d.top_clamp, "top_clamp"), (d.bottom_clamp, "bottom_clamp")):
            if clamp and clamp not in lib.components:
                c.add(f"unknown component '{clamp}'", d.line, f"[droppers] {col}")
        ends = {}
        for label, col, allowed in ((d.top, "top", ("messenger_wire", "stitch_wire")),
                                    (d.bottom, "bottom", ("contact_wire",))):
            if not label:
                continue
            pts = joints.get(label)
            if not pts:
                c.add(f"dropper '{d.name}' {col} joint '{label}' matches no point (dropper "
                      "missing an end)", d.line, f"[droppers] {col}")
                continue
            used.add(label)
            onto = [p for p in pts if p.wire in wires and wires[p.wire].role in allowed]
            if not onto:
                c.add(f"dropper '{d.name}' {col} joint '{label}' is not on a "
                      f"{' or '.join(a.replace('_', ' ') for a in allowed)}", d.line,
                      f"[droppers] {col}")
                continue
            ends[col] = onto[0]
        if len(ends) == 2:
            _check_dropper_ends(d, ends["top"], ends["bottom"], c)
    for label, pts in joints.items():
        for p in pts:
            if p.role == "dropper" and label not in used:
                c.add(f"dropper point '{label}' is not used by any dropper in [droppers] "
                      "(dropper missing an end)", p.line, "[points] joint")
        if len(pts) == 1 and label not in used and pts[0].role != "dropper":
            c.add(f"joint '{label}' is used by only one point and no dropper", pts[0].line,
                  "[points] joint")
    for d in survey.droppers:
        if d.top and d.top == d.bottom:
            c.add("top and bottom are the same joint", d.line, "[droppers] bottom")


def _check_dropper_ends(d: DropperRow, top: PointRow, bottom: PointRow, c: _Collector) -> None:
    if top.z <= bottom.z:
        c.add(f"dropper '{d.name}': top (line {top.line}) is not above bottom "
              f"(line {bottom.line})", d.line, "[droppers] top")
    elif math.dist((top.x, top.y, top.z), (bottom.x, bottom.y, bottom.z)) < DUPLICATE_TOLERANCE:
        c.add(f"dropper '{d.name}' is shorter than {DUPLICATE_TOLERANCE * 1000:g} mm (top at "
              f"line {top.line}, bottom at line {bottom.line})", d.line, "[droppers] top")


def _check_point_components(survey: Survey, lib: Library, c: _Collector) -> None:
    for p in survey.points:
        name = p.component or DEFAULT_COMPONENT.get(p.role, "")
        if not name:
            continue
        comp = lib.components.get(name)
        if comp is None:
            c.add(f"unknown component '{name}'", p.line, "[points] component")
        elif comp.kind not in COMPONENT_ROLE_KIND.get(p.role, ()):
            c.add(f"component '{name}' is a {comp.kind}, not usable at a '{p.role}' point",
                  p.line, "[points] component")


def _count(n: float) -> str:
    """A node or element count for a message: exact while it is a sensible integer."""
    return f"{int(n)}" if n < 1e15 else f"{n:.3g}"


def _segment(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """Interior points splitting a-b into ``n`` equal parts (:func:`_divisions`)."""
    t = np.arange(1, n)[:, None] / n
    return a + t * (b - a)


def _mesh(survey: Survey, wires: dict[str, WireRow], by_wire, divisions,
          lib: Library) -> Model:
    """The model of a checked survey: the wires' nodes and elements, then the droppers,
    then what the points carry (constraints, tensions, masses, springs)."""
    mesh = _Mesh(lib)
    for index, (name, w) in enumerate(wires.items()):
        mesh.add_wire(index, w, by_wire[name], divisions[name], _element_length(survey, w))
    for d in survey.droppers:
        mesh.add_dropper(d, survey, wires)
    wire_index = {name: i for i, name in enumerate(wires)}
    for node, p in zip(mesh.pt_node, mesh.pt_rows, strict=True):
        w = wires[p.wire]
        mesh.hold(node, p, w.tension, p is by_wire[p.wire][0], wire_index[p.wire])
        mesh.add_component(node, p)
    try:
        return mesh.model(survey)
    except ModelError as exc:  # a check the survey checks missed
        lines = _entity_lines(survey, wires, mesh.pt_node, mesh.pt_rows,
                              np.vstack(mesh.el_nodes), np.concatenate(mesh.el_wire))
        raise ModelError([dataclasses.replace(q, file=survey.source, line=lines(q.entity))
                          for q in exc.problems]) from None


class _Mesh:
    """The model's entities as :func:`_mesh` collects them (nodes numbered from 1 in the
    order they are made, elements likewise)."""

    def __init__(self, lib: Library):
        self.lib = lib
        self.xyz: list[np.ndarray] = []
        self.n_nodes = 0
        self.joint_node: dict[str, int] = {}
        self.el_nodes: list[np.ndarray] = []
        self.el_wire: list[np.ndarray] = []
        self.wires: list[Wire] = []
        self.pt_node: list[int] = []
        self.pt_wire: list[int] = []
        self.pt_xyz: list[np.ndarray] = []
        self.pt_rows: list[PointRow] = []
        self.masses: list[tuple[int, float, str, str]] = []
        self.fixed: dict[int, np.ndarray] = {}
        self.springs: list[tuple[int, tuple, str, str]] = []
        self.forces: list[tuple[int, np.ndarray, int]] = []

    def new_nodes(self, coords: np.ndarray) -> np.ndarray:
        """Ids of new nodes at ``coords`` ``(k, 3)`` [m]."""
        ids = np.arange(self.n_nodes + 1, self.n_nodes + 1 + len(coords))
        self.xyz.append(coords)
        self.n_nodes += len(coords)
        return ids

    def add_wire(self, index: int, w: WireRow, pts: list[PointRow], divisions: np.ndarray,
                 element_length: float) -> None:
        """Wire ``index``: a node at each point (one per joint), ``divisions`` elements
        between consecutive points, the elements a chain along the points."""
        self.wires.append(Wire(w.name, w.role, w.section, w.conductor, w.tension,
                               element_length=element_length))
        chain: list[int] = []
        for k, p in enumerate(pts):
            here = np.array([p.x, p.y, p.z])
            if k > 0:
                prev = np.array([pts[k - 1].x, pts[k - 1].y, pts[k - 1].z])
                chain.extend(self.new_nodes(_segment(prev, here, int(divisions[k - 1]))))
            if p.joint and p.joint in self.joint_node:
                node = self.joint_node[p.joint]
            else:
                node = int(self.new_nodes(here[None])[0])
                if p.joint:
                    self.joint_node[p.joint] = node
            chain.append(node)
            self.pt_node.append(node)
            self.pt_wire.append(index)
            self.pt_xyz.append(here)
            self.pt_rows.append(p)
        chain_arr = np.asarray(chain)
        self.el_nodes.append(np.column_stack([chain_arr[:-1], chain_arr[1:]]))
        self.el_wire.append(np.full(len(chain_arr) - 1, index))

    def add_dropper(self, d: DropperRow, survey: Survey, wires: dict[str, WireRow]) -> None:
        """One element between the dropper's joints, and its clamps' masses."""
        index = len(self.wires)
        top, bottom = self.joint_node[d.top], self.joint_node[d.bottom]
        section = d.section or next(p.wire for p in survey.points if p.joint == d.bottom)
        if not d.section:
            section = wires[section].section
        spec = DropperSpec(d.top, d.bottom, d.top_clamp or "clamp-dropper-mw",
                           d.bottom_clamp or "clamp-dropper-cw", d.top_mass, d.bottom_mass)
        self.wires.append(Wire(d.name, "dropper", section, d.conductor, 0.0,
                               stiffness=d.stiffness, dropper=spec))
        self.el_nodes.append(np.array([[top, bottom]]))
        self.el_wire.append(np.array([index]))
        for node, clamp, mass, end in ((top, spec.top_clamp, d.top_mass, "top"),
                                       (bottom, spec.bottom_clamp, d.bottom_mass, "bottom")):
            m = mass if math.isfinite(mass) else self.lib.components[clamp].mass
            if m > 0:
                self.masses.append((node, m, "dropper_clamp", f"{d.name}:{end}"))

    def fix(self, node: int, dofs) -> None:
        self.fixed[node] = self.fixed.get(node, np.zeros(6, bool)) | np.asarray(dofs, bool)

    def hold(self, node: int, p: PointRow, tension: float, first: bool, wire: int) -> None:
        """An anchor's constraint; a tension end's constraint and its wire's ``tension``
        [N] along x, outwards (``first``: the wire's first point)."""
        if p.role == "anchor":
            self.fix(node, ANCHOR_DOFS)
        elif p.role == "tension":
            self.fix(node, TENSION_DOFS)
            self.forces.append((node, np.array([-tension if first else tension, 0.0, 0.0]),
                                wire))

    def add_component(self, node: int, p: PointRow) -> None:
        """The point's mass (its own, else its component's) and a support's or steady
        arm's stiffness: rigid directions as constraints, the others as a spring."""
        name = p.component or DEFAULT_COMPONENT.get(p.role, "")
        if not name:
            if math.isfinite(p.mass) and p.mass > 0:
                self.masses.append((node, p.mass, p.role, f"{p.wire}:{p.role}@x={p.x:g}"))
            return
        comp = self.lib.components[name]
        m = p.mass if math.isfinite(p.mass) else comp.mass
        if m > 0:
            self.masses.append((node, m, comp.kind, f"{p.wire}:{name}@x={p.x:g}"))
        if comp.kind in ("support", "steady_arm"):
            k = np.array(comp.stiffness, dtype=float)
            rigid = np.isinf(k)
            if rigid.any():
                self.fix(node, np.concatenate([rigid, np.zeros(3, bool)]))
            finite = np.where(rigid, 0.0, k)
            if np.any(finite > 0):
                self.springs.append((node, tuple(finite), comp.kind,
                                     f"{p.wire}:{name}@x={p.x:g}"))

    def model(self, survey: Survey) -> Model:
        """The validated model of what was collected (raises ModelError)."""
        lib, masses, springs, forces = self.lib, self.masses, self.springs, self.forces
        used_conductors = {w.conductor for w in self.wires}
        used_components = {p.component or DEFAULT_COMPONENT.get(p.role, "")
                           for p in self.pt_rows}
        for w in self.wires:
            if w.dropper:
                used_components |= {w.dropper.top_clamp, w.dropper.bottom_clamp}
        used_components.discard("")
        cnode = sorted(self.fixed)
        meta = dict(survey.meta)
        meta.setdefault("element_length", survey.element_length)
        rows = self.pt_rows
        return Model(
            name=survey.name,
            nodes=Nodes(np.arange(1, self.n_nodes + 1), np.vstack(self.xyz)),
            elements=Elements(np.arange(1, sum(len(e) for e in self.el_nodes) + 1),
                              np.vstack(self.el_nodes), np.concatenate(self.el_wire)),
            wires=tuple(self.wires),
            conductors={n: lib.conductors[n] for n in sorted(used_conductors)},
            constraints=Constraints(cnode, np.array([self.fixed[n] for n in cnode])
                                    .reshape(-1, 6)),
            forces=Forces([f[0] for f in forces], np.array([f[1] for f in forces]).reshape(-1, 3),
                          [f[2] for f in forces]),
            masses=PointMasses([m[0] for m in masses], [m[1] for m in masses],
                               [m[2] for m in masses], [m[3] for m in masses]),
            springs=Springs([s[0] for s in springs],
                            np.array([s[1] for s in springs], dtype=float).reshape(-1, 3),
                            [s[2] for s in springs], [s[3] for s in springs]),
            points=SurveyPoints(self.pt_node, self.pt_wire, np.array(self.pt_xyz).reshape(-1, 3),
                                [p.role for p in rows], [p.joint for p in rows],
                                [p.component for p in rows], [p.mass for p in rows]),
            components={n: lib.components[n] for n in sorted(used_components)},
            gravity=np.array([0.0, 0.0, -survey.gravity]),
            meta=meta,
        )


_NODE = re.compile(r"node (\d+)")
_ELEMENT = re.compile(r"element (\d+)")
_WIRE = re.compile(r"wire ([^()]+)")


def _entity_lines(survey: Survey, wires: dict[str, WireRow], pt_node: list[int],
                  pt_rows: list[PointRow], el_nodes: np.ndarray, el_wire: np.ndarray):
    """A function giving the survey line of a model check's entity ('node 5 (element 3
    (wire CW))', 'element 3 (wire CW)', 'wire CW'): the point that made the node, else the
    row of the wire the node or element belongs to; None for other entities."""
    rows = [*wires.values(), *survey.droppers]
    by_name = {r.name: r.line for r in rows}
    point_line: dict[int, int | None] = {}
    for node, p in zip(pt_node, pt_rows, strict=True):
        point_line.setdefault(node, p.line)  # a joint's first point

    def line(entity: str | None) -> int | None:
        entity = entity or ""
        if m := _NODE.match(entity):
            node = int(m[1])
            if node in point_line:
                return point_line[node]
            on = np.nonzero((el_nodes == node).any(axis=1))[0]
            return rows[el_wire[on[0]]].line if len(on) else None
        if (m := _ELEMENT.match(entity)) and 0 < int(m[1]) <= len(el_wire):
            return rows[el_wire[int(m[1]) - 1]].line
        m = _WIRE.match(entity)
        return by_name.get(m[1].strip()) if m else None

    return line


def model_to_survey(model: Model) -> Survey:
    """The survey a model was built from, rebuilt from the model's own data."""
    builtin = builtin_library()
    wires, droppers, points = [], [], []
    for w in model.wires:
        if w.role == "dropper":
            d = w.dropper or DropperSpec("", "")
            droppers.append(DropperRow(
                w.name, d.top, d.bottom, w.conductor, w.section, w.stiffness,
                "" if d.top_clamp == "clamp-dropper-mw" else d.top_clamp,
                "" if d.bottom_clamp == "clamp-dropper-cw" else d.bottom_clamp,
                d.top_mass, d.bottom_mass))
        else:
            h = w.element_length
            default_h = float(model.meta.get("element_length", h))
            wires.append(WireRow(w.name, w.section, w.role, w.conductor, w.tension,
                                 math.nan if math.isclose(h, default_h) else h))
    pts = model.points
    for i in range(len(pts)):
        x, y, z = pts.xyz[i]
        points.append(PointRow(model.wires[pts.wire[i]].name, float(x), float(y), float(z),
                               pts.role[i], pts.joint[i], pts.component[i], float(pts.mass[i])))
    inline = Library(
        {n: c for n, c in model.conductors.items() if builtin.conductors.get(n) != c},
        {n: c for n, c in model.components.items() if builtin.components.get(n) != c})
    meta = {k: v for k, v in model.meta.items() if k not in ("survey_file", "element_length")}
    return Survey(
        name=model.name, wires=wires, points=points, droppers=droppers,
        library=builtin.merged(inline), inline=inline,
        element_length=float(model.meta.get("element_length", 0.5)),
        gravity=float(-model.gravity[2]), meta=meta, source=f"<model {model.name}>")
