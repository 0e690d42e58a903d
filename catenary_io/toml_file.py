"""TOML input files with located errors: every problem names the file and the line.

Python's ``tomllib`` returns plain dicts with no positions, so a value that parses but is
wrong (``presag = nan``, ``spans = [50, inf]``) could only be reported by key. This module
reads the file once with ``tomllib`` (the syntax authority) and once line by line to map
each key path (``("stitch", "tension")``, ``("pantograph", 0, "masses")``) to the line it
is written on, so a reader can say ``design.toml:7: field 'presag': ...``.

The line map follows TOML's structure only as far as locating needs: table headers
(``[a.b]``, ``[[a]]``), ``key = value`` lines (bare, quoted and dotted keys) outside
multi-line strings and multi-line arrays. A key it cannot place gets the line of its table
header, or no line for a top-level key it cannot find.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from catenary_io.errors import InputError, Problem

#: Input TOML files larger than this are refused before parsing (a design, project or
#: pantograph file is a few kB; this guards against a wrong file given by mistake).
MAX_BYTES = 5_000_000

_PART = r"""(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')"""
_KEY = re.compile(rf"\s*({_PART}(?:\s*\.\s*{_PART})*)\s*=")
_HEADER = re.compile(r"""\s*(\[\[?)\s*([^\]]*?)\s*\]\]?\s*(?:#.*)?$""")
_DECODE_AT = re.compile(r"at line (\d+), column (\d+)")


def _split_key(text: str) -> tuple[str, ...]:
    parts = re.findall(r"""[A-Za-z0-9_-]+|"[^"]*"|'[^']*'""", text)
    return tuple(p[1:-1] if p[0] in "\"'" else p for p in parts)


def _depth_change(line: str) -> tuple[int, str | None]:
    """Net bracket depth of a line's value, ignoring strings and comments; and the
    multi-line string delimiter left open at its end, if any."""
    depth, i, n = 0, 0, len(line)
    while i < n:
        c = line[i]
        if c == "#":
            break
        if line.startswith(('"""', "'''"), i):
            quote = line[i:i + 3]
            end = line.find(quote, i + 3)
            if end < 0:
                return depth, quote
            i = end + 3
            continue
        if c in "\"'":
            end = i + 1
            while end < n and line[end] != c:
                end += 2 if (c == '"' and line[end] == "\\") else 1
            i = end + 1
            continue
        depth += (c == "[") - (c == "]")
        i += 1
    return depth, None


def key_lines(text: str) -> dict[tuple, int]:
    """Map each key path written in ``text`` to its 1-based line number."""
    lines: dict[tuple, int] = {}
    table: tuple = ()
    counts: dict[tuple, int] = {}
    depth, open_string = 0, None
    # TOML's lines end at LF (or CRLF) only; str.splitlines also splits at \x0c, \x85,
    # U+2028 ..., which tomllib counts as inside a line
    for number, line in enumerate(text.split("\n"), start=1):
        line = line.removesuffix("\r")
        if open_string is not None:
            if open_string in line:
                rest = line[line.index(open_string) + 3:]
                open_string = None
                d, open_string = _depth_change(rest)
                depth += d
            continue
        if depth > 0:
            d, open_string = _depth_change(line)
            depth = max(depth + d, 0)
            continue
        header = _HEADER.match(line)
        if header and not _KEY.match(line):
            path = _split_key(header.group(2))
            if header.group(1) == "[[":
                index = counts.get(path, 0)
                counts[path] = index + 1
                path = (*path, index)
            table = path
            lines.setdefault(table, number)
            continue
        key = _KEY.match(line)
        if key:
            path = (*table, *_split_key(key.group(1)))
            lines.setdefault(path, number)
            d, open_string = _depth_change(line[key.end():])
            depth = max(d, 0)
    return lines


@dataclass(frozen=True)
class TomlFile:
    """A parsed TOML file and where each of its keys is written."""

    data: dict
    src: str
    lines: dict[tuple, int] = field(default_factory=dict, repr=False)

    def line(self, *path) -> int | None:
        """The line of key ``path`` (or of the nearest enclosing table written)."""
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return None

    def problem(self, message: str, *path, entity: str | None = None) -> Problem:
        """A :class:`Problem` at key ``path``: file, line and dotted field name."""
        name = ".".join(str(p) for p in path) or None
        return Problem(message, self.src, self.line(*path), field=name, entity=entity)


def parse_toml(text: str, src: str) -> TomlFile:
    """Parse TOML ``text`` read from ``src``; a syntax error names the line and column."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        at = _DECODE_AT.search(str(exc))
        # "at end of document": the last line
        line = int(at.group(1)) if at else max(text.count("\n") + (not text.endswith("\n")), 1)
        raise InputError(Problem(f"not valid TOML: {exc}", src, line)) from None
    except ValueError:  # an integer of more digits than Python converts
        raise InputError(Problem("a number with over 4300 digits (more than Python reads)",
                                 src, _line_of_long_number(text))) from None
    return TomlFile(data, src, key_lines(text))


def read_text(path: str | Path, what: str = "file", max_bytes: int = MAX_BYTES) -> str:
    """A UTF-8 text input (a BOM is dropped); a missing, unreadable, oversized or
    non-UTF-8 file is refused with an :class:`InputError` naming it (and the line of the
    first bad byte); ``what`` says which kind of file."""
    path = Path(path)
    src = str(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise InputError(Problem(f"{what} is {size} bytes, over the {max_bytes}-byte "
                                     "limit (is this the right file?)", src))
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(Problem(f"{what} not found", src)) from None
    except IsADirectoryError:
        raise InputError(Problem(f"{what} is a folder, not a file", src)) from None
    except OSError as exc:
        raise InputError(Problem(f"{what} cannot be read ({exc.strerror})", src)) from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(Problem(f"not UTF-8 text (byte {exc.start})", src, line)) from None


def read_toml(path: str | Path, what: str = "file") -> TomlFile:
    """Read and parse a TOML file (:func:`read_text`'s refusals, then the syntax)."""
    return parse_toml(read_text(path, what), str(path))


def _line_of_long_number(text: str) -> int | None:
    """The line of the first run of over 4000 digits (what ``int()`` refuses)."""
    m = re.search(r"\d{4000,}", text)
    return text.count("\n", 0, m.start()) + 1 if m else None


def finite_number(value) -> bool:
    """True for an int or float (not a bool) that is finite (an integer too large for a
    float is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
