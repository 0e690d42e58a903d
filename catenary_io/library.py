"""Conductor and component library: data with a source for every number.

The built-in library is ``catenary_io/data/library.csv`` (multi-table CSV, see
:mod:`catenary_io.tables`). A user library file in the same format adds entries or
replaces built-in ones by name. Values are converted to SI on reading.

Every number is checked for its type, finiteness and sign, and against a plausible range
(``CONDUCTOR_RANGES``, ``COMPONENT_RANGES``, in SI) wide enough for any overhead line
conductor or fitting; a value outside is refused unless the quantity (its column name) is
listed in the survey's ``[line] allow_out_of_range`` (see :mod:`catenary_io.survey`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

from catenary_io.errors import InputError, Problem
from catenary_io.tables import FieldReader, Plausible, Table, parse_tables, read_tables

CONDUCTOR_COLUMNS = ["name", "kind", "material", "area_mm2", "mass_kg_per_m", "E_GPa",
                     "alpha_1e-6_per_K", "EI_Nm2", "source"]
COMPONENT_COLUMNS = ["name", "kind", "mass_kg", "kx_N_per_m", "ky_N_per_m", "kz_N_per_m",
                     "source"]
COMPONENT_KINDS = ("dropper_clamp", "clamp", "steady_arm", "support", "insulator", "connector")

# plausible ranges in SI, by column: wider than any catenary conductor or fitting made
_STIFFNESS = Plausible(0.0, 1e10, "N/m", "stiffer than any support; 'inf' means rigid")
CONDUCTOR_RANGES = {
    "area_mm2": Plausible(1e-6, 1e-3, "m^2", "overhead line conductors are 1-1000 mm2"),
    "mass_kg_per_m": Plausible(0.01, 20.0, "kg/m", "overhead line conductors weigh "
                               "0.01-20 kg/m"),
    "E_GPa": Plausible(1e9, 1e12, "Pa", "conductor moduli are 1-1000 GPa"),
    "alpha_1e-6_per_K": Plausible(0.0, 1e-4, "1/K", "metals expand 0-100e-6 per K"),
    "EI_Nm2": Plausible(0.0, 1e5, "N m^2", "a 1000 mm2 solid steel rod has EI ~ 1.6e4 N m2"),
}
COMPONENT_RANGES = {
    "mass_kg": Plausible(0.0, 1000.0, "kg", "line fittings weigh up to a few hundred kg"),
    "kx_N_per_m": _STIFFNESS, "ky_N_per_m": _STIFFNESS, "kz_N_per_m": _STIFFNESS,
}


@dataclass(frozen=True)
class Conductor:
    """A wire type.

    Attributes: ``area`` [m^2], ``mass_per_length`` [kg/m], ``youngs_modulus`` [Pa],
    ``thermal_expansion`` [1/K], ``bending_stiffness`` EI [N m^2], ``source`` text.
    """

    name: str
    kind: str
    material: str
    area: float
    mass_per_length: float
    youngs_modulus: float
    thermal_expansion: float
    bending_stiffness: float
    source: str

    @property
    def axial_stiffness(self) -> float:
        """EA [N]."""
        return self.youngs_modulus * self.area

    @property
    def second_moment(self) -> float:
        """I = EI / E [m^4], the value a beam card needs."""
        return self.bending_stiffness / self.youngs_modulus

    def row(self) -> list:
        return [self.name, self.kind, self.material, self.area * 1e6, self.mass_per_length,
                self.youngs_modulus / 1e9, self.thermal_expansion * 1e6,
                self.bending_stiffness, self.source]


@dataclass(frozen=True)
class Component:
    """A line component: point mass [kg] and/or grounded stiffness (kx, ky, kz) [N/m].

    A stiffness of ``inf`` means rigid (a constraint), 0 means free in that direction.
    """

    name: str
    kind: str
    mass: float
    stiffness: tuple[float, float, float]
    source: str

    def row(self) -> list:
        return [self.name, self.kind, self.mass, *self.stiffness, self.source]


@dataclass(frozen=True)
class Library:
    """Conductors and components by name."""

    conductors: dict[str, Conductor] = field(default_factory=dict)
    components: dict[str, Component] = field(default_factory=dict)

    def merged(self, other: Library) -> Library:
        """A new library: ``other``'s entries added to or replacing these."""
        return Library({**self.conductors, **other.conductors},
                       {**self.components, **other.components})


def parse_library(tables: dict[str, Table], source: str,
                  problems: list[Problem] | None = None,
                  allow: frozenset[str] = frozenset()) -> Library:
    """Read the [conductors] and [components] tables (either may be absent).

    ``allow``: quantities whose plausible range is not enforced (see the module docstring).
    """
    own = problems is None
    problems = [] if own else problems

    def reader(table: Table) -> FieldReader:
        return FieldReader(source, table, problems, allow)

    conductors = _entries(tables.get("conductors"), reader, "conductor", _conductor,
                          (CONDUCTOR_COLUMNS[:8], ["source"]))
    components = _entries(tables.get("components"), reader, "component", _component,
                          (COMPONENT_COLUMNS[:3], COMPONENT_COLUMNS[3:]))
    if own and problems:
        raise InputError(problems)
    return Library(conductors, components)


def _entries(table: Table | None, reader, what: str, build, columns) -> dict:
    """One library table's entries by name, each row built by ``build(f, row, name)``
    with the field reader ``f = reader(table)``; ``columns``: (required, optional)."""
    entries: dict = {}
    if table is None:
        return entries
    f = reader(table)
    if not f.check_columns(*columns):
        return entries
    for row in table.rows:
        name = f.text(row, "name")
        if name in entries:
            f.problem(row, "name", f"{what} '{name}' defined twice")
        entry = build(f, row, name)
        if name:
            entries[name] = entry
    return entries


def _conductor(f: FieldReader, row, name: str) -> Conductor:
    def number(column, scale=1.0, positive=True):
        return f.number(row, column, positive=positive, nonnegative=True, scale=scale,
                        plausible=CONDUCTOR_RANGES[column])

    return Conductor(
        name=name,
        kind=f.text(row, "kind"),
        material=f.text(row, "material", required=False),
        area=number("area_mm2", 1e-6),
        mass_per_length=number("mass_kg_per_m"),
        youngs_modulus=number("E_GPa", 1e9),
        thermal_expansion=number("alpha_1e-6_per_K", 1e-6, positive=False),
        bending_stiffness=number("EI_Nm2", positive=False),
        source=f.text(row, "source", required=False),
    )


def _component(f: FieldReader, row, name: str) -> Component:
    stiff = tuple(
        0.0 if not row.get(c) else f.number(row, c, nonnegative=True, allow_inf=True,
                                            plausible=COMPONENT_RANGES[c])
        for c in ("kx_N_per_m", "ky_N_per_m", "kz_N_per_m"))
    return Component(name, f.text(row, "kind", choices=COMPONENT_KINDS),
                     f.number(row, "mass_kg", nonnegative=True,
                              plausible=COMPONENT_RANGES["mass_kg"]),
                     stiff, f.text(row, "source", required=False))


@lru_cache(maxsize=1)
def builtin_library() -> Library:
    """The library shipped with the toolkit."""
    text = resources.files("catenary_io.data").joinpath("library.csv").read_text("utf-8")
    return parse_library(parse_tables(text, "catenary_io/data/library.csv"), "library.csv")


def load_library(path: str | Path, allow: frozenset[str] = frozenset()) -> Library:
    """The built-in library extended (or overridden) by a user file."""
    user = parse_library(read_tables(path), str(path), allow=allow)
    return builtin_library().merged(user)


def is_rigid(k: float) -> bool:
    return math.isinf(k)
