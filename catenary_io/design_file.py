"""Design files: a line design as TOML, on top of a preset or from scratch.

Keys are the :class:`catenary_io.design.LineDesign` fields, in SI unless ``force_unit``
(N, kN, daN) or ``length_unit`` (m, mm, cm, km) say otherwise for tensions, lengths and
the dropper stiffness (force over length)::

    preset = "re200"            # start from a preset (optional)
    name = "My line"
    spans = "63,65x3,45"        # or a list of numbers
    n_sections = 2              # tension sections laid out evenly ...
    overlap_spans = 3           # ... overlapping by this many spans
    force_unit = "kN"
    contact_wire_tension = 10
    height_profile = [[0, 5.5], [800, 5.5], [900, 5.3], [960, 5.3], [1060, 5.5]]
    [stitch]
    length = 18
    conductor = "BzII-25"
    tension = 2.8
    [limits]                    # optional: an expert widens a stated bound (SI units)
    max_span = 200

Every value is checked for its type here and for its stated range by
:func:`catenary_io.design.check_design` (bounds in :class:`~catenary_io.design.DesignLimits`);
each problem names the file and the line of the key, and the design keeps that map
(its ``origin``) so that what :func:`~catenary_io.design.generate` finds later is placed
too. A value the file does not write (taken from the preset) is reported at the
``preset`` line.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from catenary_io.design import (
    COUNT_LIMITS,
    LIMIT_NAMES,
    DesignLimits,
    LineDesign,
    Origin,
    StitchDesign,
    check_design,
    finite,
    layout_sections,
    parse_spans,
    shown,
)
from catenary_io.errors import InputError, Problem
from catenary_io.toml_file import TomlFile, read_toml
from catenary_io.units import FORCE, LENGTH

FORCE_FIELDS = {"contact_wire_tension", "messenger_tension"}
LENGTH_FIELDS = {"system_height", "contact_wire_height", "presag", "first_dropper",
                 "max_dropper_spacing", "stagger", "overlap_lift", "overlap_offset",
                 "element_length"}
TEXT_FIELDS = {"name", "contact_wire", "messenger_wire", "dropper_conductor",
               "dropper_top_clamp", "dropper_bottom_clamp", "steady_arm", "support",
               "description", "source"}
FILE_KEYS = ("preset", "force_unit", "length_unit", "n_sections", "overlap_spans", "limits")
DESIGN_KEYS = tuple(f.name for f in dataclasses.fields(LineDesign)
                    if f.name not in ("limits", "origin"))
REQUIRED = ("name", "spans", "contact_wire", "contact_wire_tension", "messenger_wire",
            "messenger_tension")
STITCH_KEYS = ("length", "conductor", "tension")
MAX_SECTIONS = 1000  # n_sections: as many as the spans allow, at most max_spans
_LONG_DIGITS = re.compile(r"\d{4301,}")


def read_toml_located(path: str | Path, what: str) -> TomlFile:
    """:func:`catenary_io.toml_file.read_toml`, working around two gaps it leaves: a
    syntax error ``tomllib`` reports "at end of document" gets the last line, and an
    integer too long for Python (over 4300 digits, which escapes ``tomllib`` as a
    ValueError) is refused at its line."""
    try:
        return read_toml(path, what)
    except InputError as exc:
        if exc.line is not None or "end of document" not in exc.problems[0].message:
            raise
        text = Path(path).read_text("utf-8-sig", errors="replace")
        last = max(len(text.splitlines()), 1)
        raise InputError(dataclasses.replace(exc.problems[0], line=last)) from None
    except ValueError:
        text = Path(path).read_text("utf-8-sig", errors="replace")
        match = _LONG_DIGITS.search(text)
        line = text.count("\n", 0, match.start()) + 1 if match else None
        raise InputError(Problem("a number with over 4300 digits", str(path), line)) from None


class _Reader:
    """Typed values from a design file's table; problems collected, each at its line."""

    def __init__(self, toml: TomlFile):
        self.toml = toml
        self.problems: list[Problem] = []

    def bad(self, message: str, *key) -> None:
        self.problems.append(self.toml.problem(message, *key))

    def number(self, value, scale: float, unit: str, *key) -> float | None:
        if finite(value) and finite(float(value) * scale):
            return float(value) * scale
        self.bad(f"expected a finite number{f' [{unit}]' if unit else ''}, got "
                 f"{shown(value)}", *key)
        return None

    def whole(self, value, *key) -> int | None:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        self.bad(f"expected a whole number, got {shown(value)}", *key)
        return None

    def text(self, value, *key) -> str | None:
        if isinstance(value, str):
            return value
        self.bad(f"expected text (in quotes), got {shown(value)}", *key)
        return None

    def unit(self, key: str, table: dict) -> float:
        value = self.toml.data.get(key, "N" if table is FORCE else "m")
        if isinstance(value, str) and value in table:
            return table[value]
        self.bad(f"unknown unit {shown(value)} (expected one of {', '.join(table)})", key)
        return 1.0


def read_design(path: str | Path) -> LineDesign:
    """Read a TOML design file into a checked :class:`LineDesign` (which remembers the
    file and the line of every key); every problem found is raised at once."""
    toml = read_toml_located(path, "design file")
    r = _Reader(toml)
    data = toml.data
    fu, lu = r.unit("force_unit", FORCE), r.unit("length_unit", LENGTH)
    limits = _limits(r, data.get("limits", {}))
    base = _preset(r, data)
    values = {}
    for key, value in data.items():
        if key in FILE_KEYS:
            continue
        if key not in DESIGN_KEYS:
            r.bad(f"unknown key '{key}' (known: {', '.join(DESIGN_KEYS + FILE_KEYS)})", key)
            continue
        converted = _value(r, key, value, fu, lu, limits)
        if converted is not None:
            values[key] = converted
    if "preset" not in data:
        for key in REQUIRED:
            if key not in data:
                r.problems.append(Problem("required (no preset given)", toml.src,
                                          _first_line(toml), field=key))
    if r.problems:
        raise InputError(r.problems)
    design = base.with_changes(**values) if base else LineDesign(**values)
    design = dataclasses.replace(design, limits=limits, origin=_origin(toml))
    if "n_sections" in data or "overlap_spans" in data:
        design = _layout(r, design)
    problems = r.problems or check_design(design)
    if problems:
        raise InputError(problems)
    return design


def _first_line(toml: TomlFile) -> int:
    return min(toml.lines.values(), default=1)


def _origin(toml: TomlFile) -> Origin:
    lines = {".".join(str(k) for k in key): line for key, line in toml.lines.items()}
    return Origin(toml.src, lines, lines.get("preset", _first_line(toml)))


def _preset(r: _Reader, data: dict) -> LineDesign | None:
    from catenary_io.presets import line_names, named_design

    if "preset" not in data:
        return None
    name = data["preset"]
    design = named_design(name) if isinstance(name, str) else None
    if design is None:
        r.bad(f"unknown preset {shown(name)} (known: {', '.join(line_names())})", "preset")
    return design


def _limits(r: _Reader, table) -> DesignLimits:
    if not isinstance(table, dict):
        r.bad("expected a table of bounds, e.g. [limits] max_span = 200", "limits")
        return DesignLimits()
    changes = {}
    for name, value in table.items():
        if name not in LIMIT_NAMES:
            r.bad(f"unknown limit '{name}' (known: {', '.join(LIMIT_NAMES)})", "limits", name)
        elif name in COUNT_LIMITS:
            n = r.whole(value, "limits", name)
            if n is not None and n < 1:
                r.bad(f"expected a positive whole number, got {n}", "limits", name)
            elif n is not None:
                changes[name] = n
        else:
            x = r.number(value, 1.0, "SI", "limits", name)
            if x is not None and x <= 0:
                r.bad(f"expected a positive number, got {x:g}", "limits", name)
            elif x is not None:
                changes[name] = x
    return DesignLimits(**changes)


def _value(r: _Reader, key: str, value, fu: float, lu: float, limits: DesignLimits):
    """The field ``key``'s value in SI, or None (a problem recorded) when mistyped."""
    if key == "spans":
        return _spans(r, value, lu, limits)
    if key == "stitch":
        return _stitch(r, value, fu, lu)
    if key in ("height_profile", "sections"):
        return _pairs(r, key, value, lu)
    if key in FORCE_FIELDS:
        return r.number(value, fu, "force", key)
    if key in LENGTH_FIELDS:
        return r.number(value, lu, "length", key)
    if key == "dropper_stiffness":
        return r.number(value, fu / lu, "force per length", key)
    if key == "damping_ratio":
        return r.number(value, 1.0, "", key)
    if key == "droppers_per_span":
        return r.whole(value, key)
    if key in TEXT_FIELDS:
        return r.text(value, key)
    if key == "provenance":
        if isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
            return dict(value)
        r.bad("expected a table of texts (field = \"source\")", key)
    return None


def _spans(r: _Reader, value, lu: float, limits: DesignLimits):
    if isinstance(value, str):
        try:
            return tuple(s * lu for s in parse_spans(value, limits.max_spans))
        except InputError as exc:
            r.bad(exc.problems[0].message, "spans")
            return None
    if isinstance(value, list) and value:
        if len(value) > limits.max_spans:
            r.bad(f"{len(value)} spans: expected at most {limits.max_spans} (max_spans)",
                  "spans")
            return None
        spans = [r.number(v, lu, "length", "spans") for v in value]
        return None if None in spans else tuple(spans)
    r.bad(f"expected a list of span lengths or text like '60x10', got {shown(value)}",
          "spans")
    return None


def _stitch(r: _Reader, value, fu: float, lu: float) -> StitchDesign | None:
    if not isinstance(value, dict):
        r.bad("expected a table [stitch] with length, conductor and tension", "stitch")
        return None
    ok = True
    for key in value:
        if key not in STITCH_KEYS:
            r.bad(f"unknown key '{key}' (known: {', '.join(STITCH_KEYS)})", "stitch", key)
            ok = False
    for key in STITCH_KEYS:
        if key not in value:
            r.bad(f"missing key '{key}'", "stitch", key)
            ok = False
    if not ok:
        return None
    length = r.number(value["length"], lu, "length", "stitch", "length")
    conductor = r.text(value["conductor"], "stitch", "conductor")
    tension = r.number(value["tension"], fu, "force", "stitch", "tension")
    if None in (length, conductor, tension):
        return None
    return StitchDesign(length, conductor, tension)


def _pairs(r: _Reader, key: str, value, lu: float):
    """``height_profile`` ([x, height] in the length unit) or ``sections`` ([first,
    last] support indices) as a tuple of pairs."""
    what = "[x, height] pairs" if key == "height_profile" else "[first, last] support indices"
    if not isinstance(value, list) or not all(isinstance(v, list) and len(v) == 2
                                              for v in value):
        r.bad(f"expected a list of {what}, got {shown(value)}", key)
        return None
    if key == "sections":
        pairs = [tuple(r.whole(v, key) for v in pair) for pair in value]
    else:
        pairs = [tuple(r.number(v, lu, "length", key) for v in pair) for pair in value]
    return None if any(None in p for p in pairs) else tuple(pairs)


def _layout(r: _Reader, design: LineDesign) -> LineDesign:
    """Sections laid out evenly from ``n_sections`` and ``overlap_spans``."""
    data = r.toml.data
    if "sections" in data:
        r.bad("give either sections or n_sections, not both", "n_sections")
    if "n_sections" not in data:
        r.bad("overlap_spans needs n_sections", "overlap_spans")
        return design
    n = r.whole(data["n_sections"], "n_sections")
    overlap = r.whole(data.get("overlap_spans", 3), "overlap_spans")
    if n is None or overlap is None:
        return design
    spans = len(design.spans)
    if not 1 <= n <= min(spans, MAX_SECTIONS):
        r.bad(f"{n} sections: expected 1 to {min(spans, MAX_SECTIONS)} (one per span at most)",
              "n_sections")
    elif not 0 <= overlap < spans:
        r.bad(f"{overlap} overlap spans: expected 0 to {spans - 1}", "overlap_spans")
    else:
        try:
            return design.with_changes(sections=layout_sections(spans, n, overlap))
        except InputError as exc:
            r.bad(exc.problems[0].message, "n_sections")
    return design
