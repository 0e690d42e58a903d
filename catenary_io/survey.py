"""The survey format: a surveyed or designed line as human-editable CSV tables.

One text file of named CSV tables (:mod:`catenary_io.tables`); see the README for a
complete example. Tables:

``[line]`` (``key,value``)
    ``format`` (``catenary-survey-1``), ``name``, ``description``, ``source``,
    ``length_unit`` (m, mm, cm, km), ``force_unit`` (N, kN, daN), ``mass_unit``
    (kg, g, t), ``gravity`` (m/s^2, acting along -z), ``element_length`` (mesh size, in
    the length unit), ``library`` (a user library file, relative to this file),
    ``damping_ratio``, ``notes``.
``[wires]`` (``wire,section,role,conductor,tension[,element_length]``)
    One row per contact wire, messenger or stitch wire of a tension section. ``tension``
    is the anchored tension (contact wire, messenger) or the pretension (stitch wire).
``[points]`` (``wire,x,y,z,role,joint,component,mass``)
    The surveyed points of each wire in increasing x. Roles: ``anchor`` (fixed end),
    ``tension`` (end with a balance weight: the wire's tension acts there), ``support``
    (messenger on a cantilever), ``steady_arm`` (contact-wire registration), ``dropper``
    (a dropper end), ``clamp``, ``insulator``, ``connector``, ``stitch_end``, ``point``.
    Points of different wires with the same ``joint`` label become one node (stitch
    wires on the messenger); droppers refer to joints. ``component`` names a library
    component (mass, stiffness); ``mass`` overrides its mass. ``y`` may be omitted in
    2D (x-z) surveys.
``[droppers]`` (``dropper,top,bottom,conductor`` and optionally ``section,stiffness,
    top_clamp,bottom_clamp,top_mass,bottom_mass``)
    A dropper hangs from the point labelled ``top`` (messenger or stitch wire) to the
    one labelled ``bottom`` (contact wire). ``stiffness`` replaces EA/L when given.
``[conductors]``, ``[components]``
    Optional inline library entries, as in ``catenary_io/data/library.csv``.

Checks
------
Every number must be plain decimal text, finite, of the right sign, and within a
plausible range (``RANGES`` here, ``CONDUCTOR_RANGES``/``COMPONENT_RANGES`` in
:mod:`catenary_io.library`; bounds in SI, after unit conversion), e.g. a tension of at
most 100 kN, a point mass of at most 1000 kg, gravity 9.7-9.9 m/s^2. An expert who means
a value outside lists the quantity in ``[line]``::

    allow_out_of_range,tension gravity        <- names as in the error message, or 'all'

Coordinates are held to |x|, |y|, |z| <= 1e7 m without an override (a bigger number is a
unit or typing mistake). The size of the mesh is budgeted by :mod:`catenary_io.mesh`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io import atomic
from catenary_io.errors import InputError, Problem
from catenary_io.library import (
    COMPONENT_COLUMNS,
    COMPONENT_RANGES,
    CONDUCTOR_COLUMNS,
    CONDUCTOR_RANGES,
    Library,
    builtin_library,
    load_library,
    parse_library,
)
from catenary_io.tables import FieldReader, Plausible, Row, Table, dump_tables, read_tables
from catenary_io.units import FORCE, LENGTH, MASS

FORMAT = "catenary-survey-1"
LINE_KEYS = ("format", "name", "description", "source", "length_unit", "force_unit",
             "mass_unit", "gravity", "element_length", "library", "damping_ratio", "notes",
             "allow_out_of_range")
SURVEY_WIRE_ROLES = ("contact_wire", "messenger_wire", "stitch_wire")
WIRE_COLUMNS = (["wire", "section", "role", "conductor", "tension"], ["element_length"])
POINT_COLUMNS = (["wire", "x", "z"], ["y", "role", "joint", "component", "mass"])
DROPPER_COLUMNS = (["dropper", "top", "bottom", "conductor"],
                   ["section", "stiffness", "top_clamp", "bottom_clamp", "top_mass",
                    "bottom_mass"])
KNOWN_TABLES = ("line", "wires", "points", "droppers", "conductors", "components")
DEFAULT_ELEMENT_LENGTH = 0.5  # m

_POINT_MASS = Plausible(0.0, 1000.0, "kg", "line fittings weigh up to a few hundred kg")
_ELEMENT_LENGTH = Plausible(1e-3, 1e3, "m", "a mesh size between 1 mm and 1 km")
# plausible ranges in SI by quantity (the [line] key or the column name)
RANGES = {
    "tension": Plausible(0.0, 1e5, "N", "above any contact or messenger wire's breaking load; "
                         "lines run at 1-40 kN"),
    "element_length": _ELEMENT_LENGTH,
    "mass": _POINT_MASS, "top_mass": _POINT_MASS, "bottom_mass": _POINT_MASS,
    "stiffness": Plausible(0.0, 1e9, "N/m", "a 10 cm long 100 mm2 steel rod is 2e8 N/m"),
    "gravity": Plausible(9.7, 9.9, "m/s^2", "gravity on the Earth's surface is 9.76-9.84"),
    "damping_ratio": Plausible(0.0, 0.2, "", "a line's structural damping is 0.1-5 %"),
}
COORDINATE = Plausible(-1e7, 1e7, "m", "no line spans 10 000 km: a unit or typing mistake",
                       expert=False)
OVERRIDABLE = ("all", *RANGES, *CONDUCTOR_RANGES, *COMPONENT_RANGES)


@dataclass(frozen=True)
class WireRow:
    name: str
    section: str
    role: str
    conductor: str
    tension: float  # N
    element_length: float = math.nan  # m
    line: int | None = None


@dataclass(frozen=True)
class PointRow:
    wire: str
    x: float
    y: float
    z: float
    role: str = "point"
    joint: str = ""
    component: str = ""
    mass: float = math.nan  # kg
    line: int | None = None


@dataclass(frozen=True)
class DropperRow:
    name: str
    top: str
    bottom: str
    conductor: str
    section: str = ""
    stiffness: float = math.nan  # N/m
    top_clamp: str = ""
    bottom_clamp: str = ""
    top_mass: float = math.nan  # kg
    bottom_mass: float = math.nan  # kg
    line: int | None = None


@dataclass
class Survey:
    """A line as surveyed or designed, in SI, before meshing.

    ``library`` holds every conductor and component the rows may name (built-in plus
    user/inline); ``inline`` is the part defined by this survey, which a writer emits.
    """

    name: str
    wires: list[WireRow]
    points: list[PointRow]
    droppers: list[DropperRow] = field(default_factory=list)
    library: Library = field(default_factory=builtin_library)
    inline: Library = field(default_factory=Library)
    element_length: float = DEFAULT_ELEMENT_LENGTH
    gravity: float = 9.80665
    meta: dict = field(default_factory=dict)
    source: str = "<survey>"


def read_survey(path: str | Path) -> Survey:
    """Read a survey file; every problem found is reported together (file, line, field)."""
    path = Path(path)
    src = str(path)
    tables = read_tables(path)
    problems: list[Problem] = []
    for name, table in tables.items():
        if name not in KNOWN_TABLES:
            problems.append(Problem(f"unknown table [{name}] (known: {', '.join(KNOWN_TABLES)})",
                                    src, table.line))
    for required in ("wires", "points"):
        if required not in tables:
            problems.append(Problem(f"missing table [{required}]", src, 1))
    if problems:
        raise InputError(problems)

    head = _read_line_table(tables.get("line"), src, problems)
    lu = LENGTH.get(head.text.get("length_unit", "m"), math.nan)
    fu = FORCE.get(head.text.get("force_unit", "N"), math.nan)
    mu = MASS.get(head.text.get("mass_unit", "kg"), math.nan)
    library = _user_library(path, head, problems)
    inline = parse_library(tables, src, problems, head.allow)
    library = library.merged(inline)

    def reader(name: str) -> FieldReader | None:
        return FieldReader(src, tables[name], problems, head.allow) if name in tables else None

    wires = _read_wires(reader("wires"), lu, fu)
    points = _read_points(reader("points"), lu, mu)
    droppers = _read_droppers(reader("droppers"), lu, fu, mu)
    if problems:
        raise InputError(problems)
    meta = {k: head.text[k] for k in ("description", "source", "notes") if head.text.get(k)}
    if "damping_ratio" in head.numbers:
        meta["damping_ratio"] = head.numbers["damping_ratio"]
    if head.allow:
        meta["allow_out_of_range"] = " ".join(sorted(head.allow))
    meta["survey_file"] = src
    return Survey(
        name=head.text.get("name") or path.stem,
        wires=wires, points=points, droppers=droppers, library=library, inline=inline,
        element_length=head.numbers.get("element_length", DEFAULT_ELEMENT_LENGTH),
        gravity=head.numbers.get("gravity", 9.80665), meta=meta, source=src,
    )


@dataclass
class _LineTable:
    """The [line] table read: texts and SI numbers by key, each key's row, the overrides."""

    text: dict[str, str] = field(default_factory=dict)
    numbers: dict[str, float] = field(default_factory=dict)
    rows: dict[str, Row] = field(default_factory=dict)
    allow: frozenset[str] = frozenset()


def _read_line_table(table: Table | None, src: str, problems: list[Problem]) -> _LineTable:
    head = _LineTable()
    if table is None:
        return head
    f = FieldReader(src, table, problems)
    if not f.check_columns(["key", "value"], []):
        return head
    for row in table.rows:
        key = row.get("key")
        if key not in LINE_KEYS:
            f.problem(row, "key", f"unknown key '{key}' (known: {', '.join(LINE_KEYS)})")
            continue
        if key in head.text:
            f.problem(row, "key", f"key '{key}' given twice")
        head.text[key] = row.get("value")
        head.rows[key] = row
    if "format" in head.text and head.text["format"] != FORMAT:
        f.problem(head.rows["format"], "value", f"format '{head.text['format']}' is not {FORMAT}")
    for key, table_ in (("length_unit", LENGTH), ("force_unit", FORCE), ("mass_unit", MASS)):
        if key in head.text and head.text[key] not in table_:
            f.problem(head.rows[key], "value",
                      f"unknown {key.replace('_', ' ')} '{head.text[key]}' (expected one of "
                      f"{', '.join(table_)})")
    head.allow = f.allow = _allowed(f, head)
    lu = LENGTH.get(head.text.get("length_unit", "m"), math.nan)
    for key, scale in (("gravity", 1.0), ("element_length", lu), ("damping_ratio", 1.0)):
        if key in head.text:
            value = f.number(head.rows[key], "value", positive=key != "damping_ratio",
                             nonnegative=True, scale=scale, plausible=RANGES[key], quantity=key)
            if not math.isnan(value):
                head.numbers[key] = value
    return head


def _allowed(f: FieldReader, head: _LineTable) -> frozenset[str]:
    """The quantities named in ``allow_out_of_range`` (unknown names are problems)."""
    names = frozenset(n for n in re.split(r"[\s,;]+", head.text.get("allow_out_of_range", ""))
                      if n)
    for name in sorted(names - set(OVERRIDABLE)):
        f.problem(head.rows["allow_out_of_range"], "value",
                  f"unknown quantity '{name}' in allow_out_of_range (known: "
                  f"{', '.join(OVERRIDABLE)})")
    return names & frozenset(OVERRIDABLE)


def _user_library(path: Path, head: _LineTable, problems: list[Problem]) -> Library:
    """The built-in library, extended by the file ``[line] library`` names. Problems of a
    file that cannot be read are placed at that line; those inside it name the survey."""
    if not head.text.get("library"):
        return builtin_library()
    row = head.rows["library"]
    lib_path = (path.parent / head.text["library"]).resolve()
    try:
        return load_library(lib_path, head.allow)
    except InputError as exc:
        problems.extend(
            Problem(f"library file '{lib_path}': {p.message}", str(path), row.line,
                    "[line] value") if p.line is None
            else dataclasses.replace(p, entity=f"library named at {path}:{row.line}")
            for p in exc.problems)
    return builtin_library()


def _read_wires(f: FieldReader, lu: float, fu: float) -> list[WireRow]:
    if not f.check_columns(*WIRE_COLUMNS):
        return []
    out = []
    for row in f.table.rows:
        out.append(WireRow(
            name=f.text(row, "wire"), section=f.text(row, "section"),
            role=f.text(row, "role", choices=SURVEY_WIRE_ROLES),
            conductor=f.text(row, "conductor"),
            tension=f.number(row, "tension", nonnegative=True, scale=fu,
                             plausible=RANGES["tension"]),
            element_length=f.number(row, "element_length", required=False, positive=True,
                                    scale=lu, plausible=RANGES["element_length"]),
            line=row.line))
    return out


def _read_points(f: FieldReader, lu: float, mu: float) -> list[PointRow]:
    from catenary_io.model import POINT_ROLES

    if not f.check_columns(*POINT_COLUMNS):
        return []
    out = []
    for row in f.table.rows:
        x, y, z = (f.number(row, c, required=c != "y", scale=lu, plausible=COORDINATE)
                   for c in "xyz")
        out.append(PointRow(
            wire=f.text(row, "wire"),
            x=x, y=0.0 if math.isnan(y) and not row.get("y") else y, z=z,
            role=f.text(row, "role", required=False, choices=POINT_ROLES) or "point",
            joint=f.text(row, "joint", required=False),
            component=f.text(row, "component", required=False),
            mass=f.number(row, "mass", required=False, nonnegative=True, scale=mu,
                          plausible=RANGES["mass"]),
            line=row.line))
    return out


def _read_droppers(f: FieldReader | None, lu: float, fu: float, mu: float) -> list[DropperRow]:
    if f is None or not f.check_columns(*DROPPER_COLUMNS):
        return []

    def mass(row, column):
        return f.number(row, column, required=False, nonnegative=True, scale=mu,
                        plausible=RANGES[column])

    out = []
    for row in f.table.rows:
        out.append(DropperRow(
            name=f.text(row, "dropper"), top=f.text(row, "top"), bottom=f.text(row, "bottom"),
            conductor=f.text(row, "conductor"), section=f.text(row, "section", required=False),
            stiffness=f.number(row, "stiffness", required=False, positive=True, scale=fu / lu,
                               plausible=RANGES["stiffness"]),
            top_clamp=f.text(row, "top_clamp", required=False),
            bottom_clamp=f.text(row, "bottom_clamp", required=False),
            top_mass=mass(row, "top_mass"), bottom_mass=mass(row, "bottom_mass"),
            line=row.line))
    return out


def survey_text(survey: Survey) -> str:
    """The survey as text in the canonical form (SI units: m, N, kg)."""
    planar = all(abs(p.y) < 1e-12 for p in survey.points)
    line_rows = [["format", FORMAT], ["name", survey.name]]
    for key in ("description", "source", "notes"):
        if survey.meta.get(key):
            line_rows.append([key, survey.meta[key]])
    line_rows += [["length_unit", "m"], ["force_unit", "N"], ["mass_unit", "kg"],
                  ["gravity", survey.gravity], ["element_length", survey.element_length]]
    if "damping_ratio" in survey.meta:
        line_rows.append(["damping_ratio", float(survey.meta["damping_ratio"])])
    if survey.meta.get("allow_out_of_range"):
        line_rows.append(["allow_out_of_range", survey.meta["allow_out_of_range"]])
    tables = [("line", ["key", "value"], line_rows)]
    if survey.inline.conductors:
        tables.append(("conductors", CONDUCTOR_COLUMNS,
                       [c.row() for c in survey.inline.conductors.values()]))
    if survey.inline.components:
        tables.append(("components", COMPONENT_COLUMNS,
                       [c.row() for c in survey.inline.components.values()]))
    tables.append(("wires", WIRE_COLUMNS[0] + WIRE_COLUMNS[1],
                   [[w.name, w.section, w.role, w.conductor, w.tension, w.element_length]
                    for w in survey.wires]))
    pcols = ["wire", "x"] + ([] if planar else ["y"]) + ["z", "role", "joint", "component",
                                                         "mass"]
    prow = []
    for p in survey.points:
        coords = [p.x] + ([] if planar else [p.y]) + [p.z]
        prow.append([p.wire, *coords, p.role, p.joint, p.component, p.mass])
    tables.append(("points", pcols, prow))
    if survey.droppers:
        tables.append(("droppers", ["dropper", "section", "top", "bottom", "conductor",
                                    "stiffness", "top_clamp", "bottom_clamp", "top_mass",
                                    "bottom_mass"],
                       [[d.name, d.section, d.top, d.bottom, d.conductor, d.stiffness,
                         d.top_clamp, d.bottom_clamp, d.top_mass, d.bottom_mass]
                        for d in survey.droppers]))
    header = (f"catenary survey file ({FORMAT}); units: m, N, kg (SI)\n"
              f"line: {survey.name}")
    return dump_tables(tables, header)


def write_survey(survey: Survey, path: str | Path) -> Path:
    """Write ``survey`` to ``path`` atomically (temporary file, then rename)."""
    return atomic.write_text(path, survey_text(survey))


def point_array(points: list[PointRow]) -> np.ndarray:
    """Coordinates of survey rows ``(p, 3)`` [m]."""
    return np.array([[p.x, p.y, p.z] for p in points], dtype=float).reshape(-1, 3)
