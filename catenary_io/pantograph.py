"""Pantograph parameter files and measured transfer functions.

A pantograph is a chain of N lumped masses from the head (1) down to the frame next to
the roof (N): ``stiffness[i]``/``damping[i]`` join mass i and i+1, the last ones join mass N
to the roof. A static uplift acts on one mass, an aerodynamic force ``F(v) = sum a_k v^k``
(v in km/h, as the literature gives it) on another. Files are TOML, one per pantograph
(see ``catenary_io/data/pantographs/``); a new pantograph is a new file.

A :class:`Pantograph` is always physically valid: finite masses above 0, finite stiffness
and damping not below 0, one of each per mass, mass numbers that name a mass, a
well-formed ``[strips]`` table. A parameter file must moreover lie in :data:`RANGES`
(what a lumped-mass pantograph plausibly holds, at most :data:`MAX_MASSES` masses); an
expert going past them writes ``allow_out_of_range = true`` in the file. Every problem
in a file names the file, the line and the key.

Measured transfer functions are CSV files with a header: ``frequency_hz`` and either
``real``/``imag`` or ``magnitude`` with ``phase_deg`` (or ``phase_rad``) of the contact
force per unit bar displacement [N/m]; where both forms are given they must agree.
Frequencies increase strictly within :data:`FREQUENCY_RANGE_HZ`; magnitudes lie within
:data:`MAGNITUDE_RANGE` (a zero cannot be fitted: the fit's error is relative).
"""

from __future__ import annotations

import csv
import logging
import math
import re
import sys
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from catenary_io import atomic
from catenary_io.errors import InputError, Problem
from catenary_io.toml_file import TomlFile, parse_toml, read_toml

log = logging.getLogger(__name__)

PRESET_FILES = {"en50318": "en50318.toml", "dsa380": "dsa380.toml",
                "benchmark": "benchmark.toml"}
KEYS = ("name", "source", "masses", "stiffness", "damping", "static_force",
        "static_force_mass", "aero_coefficients", "aero_mass", "strips", "allow_out_of_range")
STRIP_KEYS = ("spacing_m", "share")
UNITS = {"masses": "kg", "stiffness": "N/m", "damping": "N s/m", "static_force": "N",
         "aero_force": "N", "spacing_m": "m", "aero_coefficients": "N/(km/h)^k"}

#: (low, high) a parameter file may hold without ``allow_out_of_range = true``
RANGES = {
    "masses": (0.01, 1000.0),         # kg, each lumped mass
    "stiffness": (0.0, 1e8),          # N/m
    "damping": (0.0, 1e6),            # N s/m
    "static_force": (0.0, 1000.0),    # N, upward
    "aero_force": (-1000.0, 1000.0),  # N, at every speed up to AERO_SPEED_KMH
    "spacing_m": (0.0, 2.0),          # m, between the two contact strips
    "share": (0.01, 0.99),            # of the force on the front strip
}
MAX_MASSES = 10
MAX_AERO_TERMS = 6  # coefficients of v^0 .. v^5
AERO_SPEED_KMH = 500.0
MAX_NAME = 200  # characters
PAST_RANGE = " (allow_out_of_range = true in the file goes past the range)"


@dataclass(frozen=True)
class Pantograph:
    """A lumped-mass pantograph (SI units; see the module docstring)."""

    name: str
    masses: tuple[float, ...]
    stiffness: tuple[float, ...]
    damping: tuple[float, ...]
    static_force: float = 0.0
    static_force_mass: int = -1  # 0-based index; -1 = the lowest mass (stored as n - 1)
    aero_coefficients: tuple[float, ...] = ()
    aero_mass: int = 0
    source: str = ""
    strips: dict = field(default_factory=dict)  # optional: {"spacing_m": .., "share": ..}

    def __post_init__(self):
        problems = physical_problems(self)
        if problems:
            raise InputError([Problem(m, field=f, entity=f"pantograph {self.name}")
                              for f, m in problems])
        if self.static_force_mass < 0:  # counted from the lowest: kept as the index itself
            object.__setattr__(self, "static_force_mass", self.static_force_mass + self.n)

    @property
    def n(self) -> int:
        return len(self.masses)

    def strip_points(self) -> tuple[tuple[float, float], ...]:
        """Contact points on the head as (offset along the track [m], force share): one
        point, or the two strips of ``strips = {spacing_m, share}`` (share of the front)."""
        if not self.strips:
            return ((0.0, 1.0),)
        spacing = float(self.strips["spacing_m"])
        share = float(self.strips.get("share", 0.5))
        return ((spacing / 2, share), (-spacing / 2, 1.0 - share))

    def aero_force(self, speed_kmh: float) -> float:
        """Aerodynamic uplift [N] at ``speed_kmh`` (infinite where it overflows)."""
        if not self.aero_coefficients:
            return 0.0
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.polynomial.polynomial.polyval(float(speed_kmh),
                                                          self.aero_coefficients))

    def with_changes(self, **changes) -> Pantograph:
        return replace(self, **changes)


# ------------------------------------------------------------------ checks
def is_finite_number(value) -> bool:
    """An int or float (not a bool) that is finite (an int past float's range is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _show(value, width: int = 40) -> str:
    text = str(value).lower() if isinstance(value, bool) else repr(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def _first_bad(values, ok) -> tuple[int, object] | None:
    """(1-based position, value) of the first value ``ok`` refuses."""
    return next(((i, v) for i, v in enumerate(values, start=1) if not ok(v)), None)


def physical_problems(p: Pantograph) -> list[tuple[str, str]]:
    """``(field, message)`` for what makes ``p`` physically meaningless."""
    n = len(p.masses)
    out = [] if n else [("masses", "needs at least one mass [kg], the head first")]
    for key, above in (("masses", True), ("stiffness", False), ("damping", False)):
        values = tuple(getattr(p, key))
        if key != "masses" and len(values) != n:
            out.append((key, f"has {len(values)} value{'s' * (len(values) != 1)}: needs as "
                             f"many as masses ({n}), the last joining the lowest mass to the "
                             "roof"))
        bad = _first_bad(values, lambda v, a=above: is_finite_number(v)
                         and (v > 0 if a else v >= 0))
        if bad:
            out.append((key, f"value {bad[0]} is {_show(bad[1])}: must be finite and "
                             f"{'positive' if above else 'not negative'} [{UNITS[key]}]"))
    if not is_finite_number(p.static_force):
        out.append(("static_force", f"is {_show(p.static_force)}: must be a finite number [N]"))
    bad = _first_bad(p.aero_coefficients, is_finite_number)
    if bad:
        out.append(("aero_coefficients", f"value {bad[0]} is {_show(bad[1])}: must be a "
                                          "finite number"))
    for key, low in (("static_force_mass", -n), ("aero_mass", 0)):
        value = getattr(p, key)
        if not _integer(value) or not low <= value < n:
            out.append((key, f"is {_show(value)}: must be the 0-based index of one of the "
                             f"{n} masses ({low}..{n - 1})"))
    return out + _strip_problems(p.strips)


def _strip_problems(strips) -> list[tuple[str, str]]:
    if not isinstance(strips, dict):
        return [("strips", f"is {_show(strips)}: must be a table [strips] with spacing_m and "
                           "share")]
    if not strips:
        return []
    out = [(f"strips.{k}", f"unknown key (known: {', '.join(STRIP_KEYS)})")
           for k in strips if k not in STRIP_KEYS]
    spacing = strips.get("spacing_m")
    if spacing is None:
        out.append(("strips", "needs spacing_m, the distance between the two strips [m]"))
    elif not is_finite_number(spacing) or spacing < 0:
        out.append(("strips.spacing_m", f"is {_show(spacing)}: must be a finite number of "
                                         "metres, at least 0"))
    share = strips.get("share", 0.5)
    if not is_finite_number(share) or not 0 < share < 1:
        out.append(("strips.share", f"is {_show(share)}: the front strip's share of the force "
                                     "must lie strictly between 0 and 1 (leave [strips] out "
                                     "for one strip)"))
    return out


def range_problems(p: Pantograph) -> list[tuple[str, str]]:
    """``(field, message)`` for each value of a valid ``p`` outside :data:`RANGES`."""
    out = []
    if p.n > MAX_MASSES:
        out.append(("masses", f"{p.n} masses: a lumped-mass model here has at most "
                              f"{MAX_MASSES}"))
    for key in ("masses", "stiffness", "damping"):
        low, high = RANGES[key]
        bad = _first_bad(getattr(p, key), lambda v, lo=low, hi=high: lo <= v <= hi)
        if bad:
            out.append((key, f"value {bad[0]} is {bad[1]:g} {UNITS[key]}: outside "
                             f"{low:g}-{high:g} {UNITS[key]}"))
    low, high = RANGES["static_force"]
    if not low <= p.static_force <= high:
        out.append(("static_force", f"is {p.static_force:g} N: outside {low:g}-{high:g} N"))
    if len(p.aero_coefficients) > MAX_AERO_TERMS:
        out.append(("aero_coefficients", f"has {len(p.aero_coefficients)} terms: at most "
                                         f"{MAX_AERO_TERMS} (v^0 .. v^{MAX_AERO_TERMS - 1})"))
    else:
        low, high = RANGES["aero_force"]
        speeds = np.linspace(0.0, AERO_SPEED_KMH, 51)
        force = np.array([p.aero_force(v) for v in speeds])
        bad = np.flatnonzero(~((force >= low) & (force <= high)))
        if len(bad):
            out.append(("aero_coefficients", f"F({speeds[bad[0]]:g} km/h) = "
                                             f"{force[bad[0]]:g} N: outside {low:g}..{high:g} N "
                                             f"over 0-{AERO_SPEED_KMH:g} km/h"))
    if p.strips:
        for key, unit in (("spacing_m", " m"), ("share", "")):
            low, high = RANGES[key]
            value = p.strips.get(key, 0.5)
            if not low <= value <= high:
                out.append((f"strips.{key}", f"is {value:g}{unit}: outside "
                                             f"{low:g}-{high:g}{unit}"))
    return out


# ------------------------------------------------------------------ the TOML file
def _number_list(toml: TomlFile, key: str, problems: list) -> tuple[float, ...] | None:
    raw = toml.data.get(key, [] if key == "aero_coefficients" else None)
    if raw is None:
        return None  # missing: reported once
    unit = f" [{UNITS[key]}]"
    if not isinstance(raw, list):
        problems.append(toml.problem(f"must be a list of numbers{unit}, got {_show(raw)}", key))
        return None
    bad = _first_bad(raw, is_finite_number)
    if bad:
        problems.append(toml.problem(f"must be a list of finite numbers{unit}: value {bad[0]} "
                                     f"is {_show(bad[1])}", key))
        return None
    return tuple(float(v) for v in raw)


def _number(toml: TomlFile, key: str, default: float, problems: list) -> float | None:
    raw = toml.data.get(key, default)
    if not is_finite_number(raw):
        problems.append(toml.problem(f"is {_show(raw)}: must be a finite number "
                                     f"[{UNITS[key]}]", key))
        return None
    return float(raw)


def _mass_number(toml: TomlFile, key: str, default, n: int | None, problems: list):
    raw = toml.data.get(key, default)
    if raw is None:
        return None
    if not _integer(raw) or (n is not None and not 1 <= raw <= n):
        most = f"1..{n}" if n else "from 1"
        problems.append(toml.problem(f"is {_show(raw)}: must be a mass number, an integer "
                                     f"{most} (1 = the head)", key))
        return None
    return raw


def _text(toml: TomlFile, key: str, default: str, problems: list) -> str | None:
    raw = toml.data.get(key, default)
    if not isinstance(raw, str) or (key == "name" and not raw.strip()):
        problems.append(toml.problem(f"is {_show(raw)}: must be a{' non-empty' * (key == 'name')}"
                                     " string", key))
        return None
    if key == "name" and len(raw) > MAX_NAME:
        problems.append(toml.problem(f"has {len(raw)} characters: at most {MAX_NAME}", key))
        return None
    return raw


def _relocated(toml: TomlFile, problems: list[tuple[str, str]], suffix: str = "") -> InputError:
    return InputError([toml.problem(message + suffix, *key.split("."))
                       for key, message in problems])


def _parse(toml: TomlFile) -> Pantograph:
    data = toml.data
    problems = [toml.problem(f"unknown key (known: {', '.join(KEYS)})", k)
                for k in data if k not in KEYS]
    problems += [toml.problem(f"missing: a list of {UNITS[k]} values, one per mass (head "
                              "first)", k) for k in ("masses", "stiffness", "damping")
                 if k not in data]
    lists = {k: _number_list(toml, k, problems)
             for k in ("masses", "stiffness", "damping", "aero_coefficients")}
    if lists["masses"] == ():
        problems.append(toml.problem("needs at least one mass [kg], the head first", "masses"))
    n = len(lists["masses"]) if lists["masses"] else None
    values = dict(
        name=_text(toml, "name", Path(toml.src).stem, problems),
        source=_text(toml, "source", "", problems),
        static_force=_number(toml, "static_force", 0.0, problems),
        static_force_mass=_mass_number(toml, "static_force_mass", n, n, problems),
        aero_mass=_mass_number(toml, "aero_mass", 1, n, problems))
    allow = data.get("allow_out_of_range", False)
    if not isinstance(allow, bool):
        problems.append(toml.problem(f"is {_show(allow)}: must be true or false",
                                     "allow_out_of_range"))
    if problems:
        raise InputError(problems)
    values["static_force_mass"] -= 1  # the file counts from 1, the type from 0
    values["aero_mass"] -= 1
    try:
        p = Pantograph(**lists, **values, strips=data.get("strips", {}))
    except InputError as exc:
        raise _relocated(toml, [(q.field or "masses", q.message) for q in exc.problems]) \
            from None
    if not allow and range_problems(p):
        raise _relocated(toml, range_problems(p), PAST_RANGE)
    return p


def _long_integer_line(text: str) -> int | None:
    """The line of an integer longer than Python converts (tomllib raises ValueError)."""
    digits = sys.get_int_max_str_digits() or 4300
    match = re.search(rf"[0-9_]{{{digits},}}", text)
    return text.count("\n", 0, match.start()) + 1 if match else None


def _at_end(exc: InputError, text: str) -> InputError:
    """tomllib says 'at end of document' without a line: the last line is meant."""
    last = max(text.count("\n") + (not text.endswith("\n")), 1)
    return InputError([replace(p, line=last) if p.line is None else p for p in exc.problems])


def _load(path_or_name: str | Path) -> TomlFile:
    # two gaps of toml_file.parse_toml are closed here until it closes them: tomllib's
    # ValueError for an integer past Python's digit limit, and 'at end of document'
    # without a line
    name = str(path_or_name)
    path = Path(path_or_name)
    preset = name in PRESET_FILES and not path.exists()
    src = f"preset {name}" if preset else str(path)
    text = None
    try:
        if preset:
            text = resources.files("catenary_io.data").joinpath(
                "pantographs", PRESET_FILES[name]).read_text("utf-8")
            return parse_toml(text, src)
        return read_toml(path, "pantograph file")
    except InputError as exc:
        if not preset and not path.exists() and not path.is_symlink():
            raise InputError(Problem(f"pantograph file not found (and not a preset: "
                                     f"{', '.join(PRESET_FILES)})", src)) from None
        if any(p.line is None and "end of document" in p.message for p in exc.problems):
            raise _at_end(exc, text or path.read_bytes().decode("utf-8-sig", "replace")) \
                from None
        raise
    except ValueError as exc:  # an integer past Python's digit limit
        text = text or path.read_bytes().decode("utf-8-sig", "replace")
        raise InputError(Problem(f"not valid TOML: {exc}", src, _long_integer_line(text))) \
            from None


def read_pantograph(path_or_name: str | Path) -> Pantograph:
    """A pantograph from a TOML file, or a preset name (``en50318``, ``dsa380``, ``benchmark``).

    Raises :class:`InputError` naming the file (``preset NAME`` for a preset), the line
    and the key of every problem found."""
    return _parse(_load(path_or_name))


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string (control characters escaped as TOML has them)."""
    body = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + re.sub(r"[\x00-\x08\x0a-\x1f\x7f]", lambda m: f"\\u{ord(m.group()):04x}",
                        body) + '"'


def pantograph_text(p: Pantograph) -> str:
    """The TOML parameter file of a pantograph (``allow_out_of_range = true`` where a
    value lies outside :data:`RANGES`, so that the file reads back)."""
    def num(value) -> str:
        return repr(float(value))  # the shortest text that reads back to the same float

    def arr(values):
        return "[" + ", ".join(num(v) for v in values) + "]"

    lines = [f"name = {toml_string(p.name)}",
             f"source = {toml_string(p.source)}",
             f"masses = {arr(p.masses)}            # head first [kg]",
             f"stiffness = {arr(p.stiffness)}       # [N/m], the last to the roof",
             f"damping = {arr(p.damping)}           # [N s/m]",
             f"static_force = {num(p.static_force)}",
             f"static_force_mass = {p.static_force_mass % p.n + 1}",
             f"aero_coefficients = {arr(p.aero_coefficients)}",
             f"aero_mass = {p.aero_mass + 1}"]
    outside = range_problems(p)
    if outside:
        lines.append("allow_out_of_range = true  # " + "; ".join(f"{k} {m}" for k, m in outside)
                     .replace("\n", " "))
    if p.strips:
        # two contact strips on the head, e.g. spacing_m = 0.6, share = 0.5
        lines.append("[strips]")
        lines += [f"{k} = {num(v)}" for k, v in p.strips.items()]
    return "\n".join(lines) + "\n"


def write_pantograph(p: Pantograph, path: str | Path) -> Path:
    return atomic.write_text(path, pantograph_text(p))


# ------------------------------------------------------------------ transfer function CSV
#: Frequencies a measured transfer function may hold [Hz]
FREQUENCY_RANGE_HZ = (1e-3, 1e4)
#: Magnitudes it may hold [N/m]
MAGNITUDE_RANGE = (1e-6, 1e13)
MAX_PHASE_DEG = 3600.0  # an unwrapped phase of ten turns at most
MAX_CSV_BYTES = 20_000_000
MIN_POINTS = 3
AGREEMENT = 1e-6  # relative: magnitude/phase against real/imag where a file has both
CSV_COLUMNS = ("frequency_hz", "magnitude", "phase_deg", "phase_rad", "real", "imag")
_FLOAT = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)",
                    re.ASCII | re.IGNORECASE)


def _read_text(path: Path, what: str) -> str:
    from catenary_io.toml_file import read_text

    return read_text(path, what, MAX_CSV_BYTES)


def _csv_rows(text: str, src: str) -> list[tuple[int, list[str]]]:
    """(line number, stripped fields) of each line that is not blank or a comment."""
    rows, problems = [], []
    for number, line in enumerate(text.split("\n"), start=1):
        line = line.removesuffix("\r")
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            rows.append((number, [x.strip() for x in next(csv.reader([line]))]))
        except csv.Error as exc:
            problems.append(Problem(f"not CSV: {exc}", src, number))
    if problems:
        raise InputError(problems)
    if not rows:
        raise InputError(Problem("empty file: expected a header (frequency_hz, then real, imag "
                                 "or magnitude, phase_deg) and a line per frequency", src))
    return rows


def _columns(header: list[str], src: str, line: int) -> dict[str, int]:
    names = [h.lower() for h in header]
    problems = [Problem(f"header column {i} is {_show(h)}: not one of {', '.join(CSV_COLUMNS)} "
                        "(the first line that is not a comment is the header)", src, line)
                for i, h in enumerate(names, start=1) if h not in CSV_COLUMNS]
    problems += [Problem(f"column '{h}' appears {names.count(h)} times", src, line, h)
                 for h in sorted(set(names)) if h in CSV_COLUMNS and names.count(h) > 1]
    have = set(names)
    phase = have & {"phase_deg", "phase_rad"}
    wanted = [("frequency_hz" not in have, "missing column frequency_hz"),
              (len(have & {"real", "imag"}) == 1, "real and imag go together"),
              (len(phase) == 2, "give one phase column, phase_deg or phase_rad"),
              (("magnitude" in have) != bool(phase), "magnitude needs a phase column "
               "(phase_deg or phase_rad) and a phase needs magnitude"),
              (not have & {"real", "imag", "magnitude"}, "missing the value columns: real, "
               "imag or magnitude, phase_deg")]
    problems += [Problem(message, src, line) for bad, message in wanted if bad]
    if problems:
        raise InputError(problems)
    return {h: i for i, h in enumerate(names)}


def _table(rows, names: list[str], src: str) -> tuple[np.ndarray, np.ndarray]:
    """Line numbers ``(n,)`` and values ``(n, columns)`` of the data rows."""
    lines, values, problems = [], [], []
    for number, fields in rows:
        if len(fields) != len(names):
            problems.append(Problem(f"{len(fields)} fields: the header has {len(names)}", src,
                                    number))
            continue
        bad = [(name, x) for name, x in zip(names, fields, strict=True)
               if not _FLOAT.fullmatch(x)]
        if bad:
            problems.append(Problem(f"{_show(bad[0][1])} is not a number", src, number,
                                    bad[0][0]))
            continue
        lines.append(number)
        values.append([float(x) for x in fields])
    if problems:
        raise InputError(problems)
    return np.array(lines, dtype=int), np.array(values, dtype=float).reshape(-1, len(names))


def _value_problems(lines, table, columns, src) -> list[Problem]:
    """Non-finite values, frequencies out of range or not increasing, magnitudes out of
    range: one problem per offending line."""
    problems = []

    def each(mask, column, message):
        for i in np.flatnonzero(mask):
            problems.append(Problem(message(i), src, int(lines[i]), column))

    for column, j in columns.items():
        each(~np.isfinite(table[:, j]), column, lambda i, j=j: f"is {table[i, j]}: must be "
             "a finite number")
    f = table[:, columns["frequency_hz"]]
    low, high = FREQUENCY_RANGE_HZ
    with np.errstate(invalid="ignore"):
        each(np.isfinite(f) & ~((f >= low) & (f <= high)), "frequency_hz",
             lambda i: f"{f[i]:g} Hz: frequencies must be positive, within {low:g}-{high:g} "
                       "Hz")
        steps = np.flatnonzero(np.diff(f) <= 0) + 1
    for i in steps:
        problems.append(Problem(f"{f[i]:g} Hz is not above the previous frequency "
                                f"({f[i - 1]:g} Hz, line {lines[i - 1]}): frequencies must "
                                "increase, each given once", src, int(lines[i]), "frequency_hz"))
    if "magnitude" in columns:
        mag = table[:, columns["magnitude"]]
        with np.errstate(invalid="ignore"):
            each(mag <= 0, "magnitude", lambda i: f"is {mag[i]:g}: must be above 0 N/m")
    for name, limit in (("phase_deg", MAX_PHASE_DEG), ("phase_rad", math.radians(MAX_PHASE_DEG))):
        if name in columns:
            phase = table[:, columns[name]]
            with np.errstate(invalid="ignore"):
                each(np.abs(phase) > limit, name, lambda i, ph=phase, lim=limit, nm=name:
                     f"is {ph[i]:g}: beyond +-{lim:g} ({nm.split('_')[1]})")
    return problems


def _complex(table, columns, lines, src) -> tuple[np.ndarray, list[Problem]]:
    """The transfer function (real/imag where given, else magnitude/phase) and the lines
    where the two forms disagree or the magnitude is out of range."""
    problems = []
    polar = None
    if "magnitude" in columns:
        phase = (table[:, columns["phase_rad"]] if "phase_rad" in columns
                 else np.radians(table[:, columns["phase_deg"]]))
        polar = table[:, columns["magnitude"]] * np.exp(1j * phase)
    h = polar
    if "real" in columns:
        h = table[:, columns["real"]] + 1j * table[:, columns["imag"]]
        if polar is not None:
            off = np.abs(h - polar)
            for i in np.flatnonzero(~(off <= AGREEMENT * np.abs(h))):
                problems.append(Problem(f"real/imag ({h[i]:.6g}) and magnitude/phase "
                                        f"({polar[i]:.6g}) disagree", src, int(lines[i])))
    low, high = MAGNITUDE_RANGE
    mag = np.abs(h)
    for i in np.flatnonzero(~((mag >= low) & (mag <= high))):
        problems.append(Problem(f"|H| = {mag[i]:g} N/m is outside {low:g}-{high:g} N/m (the fit "
                                "compares relative errors: a zero cannot be fitted)", src,
                                int(lines[i])))
    return h, problems


def read_transfer_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies ``(n,)`` [Hz] and complex transfer function values ``(n,)`` [N/m]
    from a CSV file (see the module docstring for the columns and checks).

    Raises :class:`InputError` naming the file and the line of every problem."""
    path = Path(path)
    src = str(path)
    (head, header), *rows = _csv_rows(_read_text(path, "transfer function CSV"), src)
    columns = _columns(header, src, head)
    lines, table = _table(rows, list(columns), src)
    problems = _value_problems(lines, table, columns, src)
    if problems:
        raise InputError(problems)
    h, problems = _complex(table, columns, lines, src)
    if problems:
        raise InputError(problems)
    if len(lines) < MIN_POINTS:
        raise InputError(Problem(f"{len(lines)} frequencies: needs at least {MIN_POINTS}", src))
    if "phase_deg" in columns:
        phase = table[:, columns["phase_deg"]]
        if len(phase) >= 5 and np.ptp(phase) > 0.5 and np.abs(phase).max() <= math.pi:
            log.warning("%s: every phase_deg lies within +-pi: radians? (name the column "
                        "phase_rad)", src)
    return table[:, columns["frequency_hz"]].copy(), h


def write_transfer_csv(path: str | Path, f: np.ndarray, h: np.ndarray) -> Path:
    """Frequencies [Hz] and complex values [N/m] as a CSV with both forms (real/imag,
    magnitude/phase_deg); written atomically."""
    lines = ["frequency_hz,magnitude,phase_deg,real,imag"]
    lines += [f"{fi:.8g},{abs(hi):.10g},{np.degrees(np.angle(hi)):.8g},{hi.real:.10g},"
              f"{hi.imag:.10g}" for fi, hi in zip(f, h, strict=True)]
    return atomic.write_text(path, "\n".join(lines) + "\n")
