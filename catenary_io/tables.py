"""Multi-table CSV: several named CSV tables in one human-editable text file.

The survey format and the component library share this container::

    # a comment line
    [wires]                       <- a table starts with its name in brackets
    wire,section,role,conductor   <- the next non-comment line names the columns
    S1.CW,S1,contact_wire,AC-100-Cu
                                  <- blank lines and '#' lines are ignored

Every row remembers its line number so that later checks can name file, line and field.
Quoting follows the ``csv`` module (``"a, b"`` holds a comma). Lines end at ``\n``,
``\r\n`` or ``\r`` (what an editor counts); byte-order marks are ignored.

Limits: a header may name at most ``MAX_COLUMNS`` columns and a field may hold at most
the ``csv`` module's 131 072 characters; no table of ours comes near either, so a file
that does is refused as damaged rather than read slowly.

Numbers (:meth:`FieldReader.number`) are plain decimal ASCII (``12``, ``-0.5``,
``1.2e3``); ``nan`` and ``inf`` are recognised only to be refused by name. A quantity may
carry a plausible range (:class:`Plausible`, in SI after unit conversion): a value
outside it is refused with the range and the reason, unless the quantity is in the
reader's ``allow`` set (the survey's ``[line] allow_out_of_range`` key) or the range is a
hard one (``expert=False``).
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from catenary_io.errors import FormatError, InputError, Problem

_TABLE = re.compile(r"^\[\s*([A-Za-z_][A-Za-z0-9_]*)\s*\]$")
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", re.ASCII)
_NAN = ("nan", "+nan", "-nan")
_INF = ("inf", "+inf", "-inf", "infinity", "+infinity", "-infinity")
BOM = "\ufeff"
MAX_COLUMNS = 1000  # our widest table has 10 columns


@dataclass
class Row:
    """One data row: its 1-based line number and its values by column name."""

    line: int
    values: dict[str, str]

    def get(self, column: str) -> str:
        return self.values.get(column, "").strip()


@dataclass
class Table:
    """A named table: the line of its ``[name]`` header, its columns and rows."""

    name: str
    line: int
    columns: list[str] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)
    header_line: int | None = None


def parse_tables(text: str, source: str = "<string>") -> dict[str, Table]:
    """Parse multi-table CSV text into tables by name.

    Raises :class:`InputError` listing every structural problem (text before the first
    table, a repeated table, a row with more fields than the header, ...).
    """
    tables: dict[str, Table] = {}
    problems: list[Problem] = []
    current: Table | None = None
    for number, raw in enumerate(_LINE_BREAK.split(text), start=1):
        raw = raw.lstrip(BOM)
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        match = _TABLE.match(stripped)
        if match:
            name = match.group(1)
            if name in tables:
                problems.append(Problem(f"table [{name}] appears twice (first at line "
                                        f"{tables[name].line})", source, number))
            current = Table(name, number)
            tables[name] = current
            continue
        if stripped.startswith("["):
            problems.append(Problem(f"malformed table header '{_short(stripped)}' (expected "
                                    "[name])", source, number))
            current = None
            continue
        if current is None:
            problems.append(Problem("data before the first [table] header", source, number))
            continue
        fields = _split_fields(raw, source, number, problems)
        if fields is None:
            continue
        if not current.columns:
            problems.extend(_header_problems(fields, current.name, source, number))
            current.columns = fields[:MAX_COLUMNS]
            current.header_line = number
            continue
        # trailing empty fields beyond the header are harmless (spreadsheet exports)
        while len(fields) > len(current.columns) and fields[-1] == "":
            fields.pop()
        if len(fields) > len(current.columns):
            problems.append(Problem(f"{len(fields)} fields but the header of [{current.name}] "
                                    f"(line {current.line}) names {len(current.columns)}",
                                    source, number))
            continue
        values = dict(zip(current.columns, fields + [""] * (len(current.columns) - len(fields)),
                          strict=True))
        current.rows.append(Row(number, values))
    if problems:
        raise InputError(problems)
    return tables


def _split_fields(raw: str, source: str, number: int,
                  problems: list[Problem]) -> list[str] | None:
    """The stripped CSV fields of one line, or None (problem recorded) if csv refuses it."""
    try:
        return [f.strip() for f in next(csv.reader(io.StringIO(raw)))]
    except csv.Error as exc:  # a field over csv's 131 072-character limit
        problems.append(Problem(f"cannot split the line into CSV fields ({exc}; the line has "
                                f"{len(raw)} characters)", source, number))
        return None


def _header_problems(fields: list[str], table: str, source: str, number: int) -> list[Problem]:
    problems = []
    if len(fields) > MAX_COLUMNS:
        problems.append(Problem(f"the header of [{table}] names {len(fields)} columns, more "
                                f"than the {MAX_COLUMNS} a table may have", source, number))
    empty = [i + 1 for i, f in enumerate(fields) if not f]
    if empty:
        problems.append(Problem(f"empty column name at position {empty[0]} in the header "
                                f"of [{table}]", source, number))
    dup = sorted(name for name, n in Counter(fields).items() if n > 1 and name)
    if dup:
        problems.append(Problem(f"column '{dup[0]}' named twice in the header of [{table}]",
                                source, number))
    return problems


def _line_at(data: bytes, offset: int) -> int:
    """The 1-based line (as :func:`parse_tables` counts them) of byte ``offset``."""
    return len(_LINE_BREAK.split(data[:offset].decode("utf-8", "replace")))


def read_tables(path: str | Path) -> dict[str, Table]:
    """Read a multi-table CSV file. Missing, unreadable, binary, non-UTF-8 or empty files
    raise clear errors (with the line where one applies)."""
    path = Path(path)
    src = str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(Problem("file not found", src)) from None
    except IsADirectoryError:
        raise InputError(Problem("is a folder, expected a file", src)) from None
    except OSError as exc:
        raise InputError(Problem(f"cannot be read ({exc.strerror or exc})", src)) from None
    nul = data.find(b"\x00")
    if nul >= 0:
        raise FormatError(Problem(f"binary file (a NUL byte at offset {nul}), expected a text "
                                  "(CSV tables) file", src, _line_at(data, nul)))
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(Problem(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                                  f"{exc.start}); save the file as UTF-8", src,
                                  _line_at(data, exc.start))) from None
    tables = parse_tables(text, src)
    if not tables:
        raise FormatError(Problem("no [table] found (empty file or not a catenary table file; "
                                  "expected a [name] line)", src, 1))
    return tables


def format_value(value) -> str:
    """Canonical text for a value: floats with 10 significant digits, None as empty."""
    if value is None:
        return ""
    if isinstance(value, float):
        if value != value:  # NaN means 'not given'
            return ""
        text = f"{value:.10g}"
        return "0" if text == "-0" else text
    return str(value)


def dump_tables(tables: list[tuple[str, list[str], list[list]]], header: str = "") -> str:
    """Render tables ``(name, columns, rows)`` as multi-table CSV text."""
    out = io.StringIO()
    for line in header.splitlines():
        out.write(f"# {line}".rstrip() + "\n")
    for name, columns, rows in tables:
        out.write(f"\n[{name}]\n")
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([format_value(v) for v in row])
    return out.getvalue()


@dataclass(frozen=True)
class Plausible:
    """The plausible range ``lo <= value <= hi`` of a quantity, in SI ``unit``.

    ``why`` says where the bounds come from. A value outside is refused unless the
    quantity is allowed (an expert's override); ``expert=False`` makes the range hard
    (numbers beyond it are mistakes, not unusual lines).
    """

    lo: float
    hi: float
    unit: str
    why: str
    expert: bool = True

    def __contains__(self, value: float) -> bool:
        return self.lo <= value <= self.hi


OVERRIDE_HINT = "to use it anyway, list '{}' in allow_out_of_range in the survey's [line] table"


class FieldReader:
    """Convert the fields of one table's rows, collecting located problems.

    Every conversion failure is recorded (file, line, field, what was expected) and a
    neutral value returned, so a whole file is checked before one error is raised.
    ``allow``: quantities whose plausible range is not enforced (``"all"`` for every one).
    """

    def __init__(self, source: str, table: Table, problems: list[Problem],
                 allow: frozenset[str] = frozenset()):
        self.source = source
        self.table = table
        self.problems = problems
        self.allow = allow

    def problem(self, row: Row | None, column: str | None, message: str) -> None:
        line = row.line if row is not None else self.table.line
        self.problems.append(Problem(message, self.source, line,
                                     f"[{self.table.name}] {column}" if column else None))

    def check_columns(self, required: list[str], optional: list[str]) -> bool:
        """Record missing required and unknown columns; True when all required exist."""
        known = set(required) | set(optional)
        ok = True
        for col in required:
            if col not in self.table.columns:
                self.problems.append(Problem(
                    f"missing column '{col}' in [{self.table.name}] (required: "
                    f"{', '.join(required)})", self.source,
                    self.table.header_line or self.table.line,
                    f"[{self.table.name}] {col}"))
                ok = False
        for col in self.table.columns:
            if col not in known:
                self.problems.append(Problem(
                    f"unknown column '{col}' in [{self.table.name}] (known: "
                    f"{', '.join(required + optional)})", self.source,
                    self.table.header_line or self.table.line,
                    f"[{self.table.name}] {col}"))
        return ok

    def text(self, row: Row, column: str, *, required: bool = True,
             choices: tuple[str, ...] | None = None) -> str:
        value = row.get(column)
        if not value:
            if required:
                self.problem(row, column, "is empty (a value is required)")
            return ""
        if choices is not None and value not in choices:
            self.problem(row, column, f"'{value}' is not one of {', '.join(choices)}")
            return ""
        return value

    def number(self, row: Row, column: str, *, required: bool = True, scale: float = 1.0,
               positive: bool = False, nonnegative: bool = False, allow_inf: bool = False,
               plausible: Plausible | None = None, quantity: str | None = None) -> float:
        """Parse a float and convert it to SI (times ``scale``); NaN signals 'not given'
        (optional) or 'invalid' (recorded). ``plausible`` is checked on the SI value, under
        the override name ``quantity`` (default: the column)."""
        value = row.get(column)
        if not value:
            if required:
                self.problem(row, column, "is empty (a number is required)")
            return float("nan")
        lowered = value.lower()
        if lowered in _NAN:
            self.problem(row, column, "is NaN (a finite number is required)")
            return float("nan")
        if not (_NUMBER.fullmatch(value) or lowered in _INF):
            self.problem(row, column, f"'{_short(value)}' is not a number")
            return float("nan")
        number = float(value)
        if math.isinf(number) and not (allow_inf and number > 0 and lowered in _INF):
            what = "is infinite" if lowered in _INF else "is beyond the floating-point range"
            self.problem(row, column, f"'{_short(value)}' {what} (a finite number is required)")
            return float("nan")
        if positive and not number > 0:
            self.problem(row, column, f"{_short(value)} must be positive")
            return float("nan")
        if nonnegative and number < 0:
            self.problem(row, column, f"{_short(value)} must not be negative")
            return float("nan")
        si = number * scale
        if math.isnan(si) or math.isinf(number):  # unit unknown (reported) / allowed inf
            return si
        if math.isinf(si):
            self.problem(row, column, f"{_short(value)} is too large (not finite in SI units)")
            return float("nan")
        if plausible is not None and si not in plausible:
            return self._implausible(row, column, value, si, plausible, quantity or column)
        return si

    def _implausible(self, row: Row, column: str, value: str, si: float, bounds: Plausible,
                     quantity: str) -> float:
        if bounds.expert and (quantity in self.allow or "all" in self.allow):
            return si
        unit = f" {bounds.unit}" if bounds.unit else ""
        shown = _short(value) if si == float(value) else f"{_short(value)} ({si:g}{unit})"
        hint = f"; {OVERRIDE_HINT.format(quantity)}" if bounds.expert else ""
        self.problem(row, column, f"{shown} is outside the plausible range {bounds.lo:g} to "
                                  f"{bounds.hi:g}{unit} ({bounds.why}){hint}")
        return float("nan")


def _short(value: str, limit: int = 40) -> str:
    """A field's text for a message, cut to ``limit`` characters."""
    return value if len(value) <= limit else f"{value[:limit]}... ({len(value)} characters)"
