"""Generated bad inputs for the readers' property tests (#22).

Each reader's test starts from one valid file and lets hypothesis mutate it the way a
damaged or mistyped file is damaged: truncation, flipped bytes, deleted or duplicated
lines, numbers replaced by NaN, inf, -1, 0, 1e300 or text, lists where a scalar stood,
a BOM, CRLF line ends, very long lines. The reader must either refuse the file with a
``CatenaryError`` (naming the file, and the line for a text format) or return something
whose invariants hold; any other exception, or a case over 20 s, fails the test.

The budget is fixed (``CASES`` = 1000 examples per reader, derandomised, no example
database), so CI runs the same cases every time.
"""

from __future__ import annotations

import os
import re
from datetime import timedelta
from pathlib import Path

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from catenary_io.errors import CatenaryError, InputError

# CI runs the full budget; CATENARY_FUZZ_CASES lowers it while developing a reader
CASES = int(os.environ.get("CATENARY_FUZZ_CASES", "1000"))

FUZZ = settings(
    max_examples=CASES,
    derandomize=True,
    database=None,
    deadline=timedelta(seconds=20),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.function_scoped_fixture],
    print_blob=True,
)

NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")
REPLACEMENTS = ["nan", "NaN", "inf", "-inf", "Infinity", "-1", "0", "1e300", "-1e300",
                "1e-300", "x", "true", "[1, 2]", "[]", '"text"', "", "1e6", "99999999999"]


def _replace_number(text: str, index: int, new: str) -> str:
    spans = [m.span() for m in NUMBER.finditer(text)]
    if not spans:
        return text
    a, b = spans[index % len(spans)]
    return text[:a] + new + text[b:]


def _lines_op(text: str, op: str, i: int, j: int) -> str:
    lines = text.splitlines(keepends=True)
    if not lines:
        return text
    i %= len(lines)
    j %= len(lines)
    if op == "delete":
        del lines[i]
    elif op == "duplicate":
        lines.insert(i, lines[i])
    elif op == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "long":
        lines[i] = lines[i].rstrip("\r\n") + "9" * 200_000 + "\n"
    elif op == "blank":
        lines[i] = "\n"
    return "".join(lines)


@st.composite
def text_mutation(draw, text: str) -> str:
    """One to three text-level mutations of ``text``."""
    out = text
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["number", "number", "number", "lines", "truncate",
                                     "insert", "bom", "crlf", "chars"]))
        if kind == "number":
            new = draw(st.one_of(st.sampled_from(REPLACEMENTS),
                                 st.floats(allow_nan=True, allow_infinity=True).map(repr)))
            out = _replace_number(out, draw(st.integers(0, 10_000)), new)
        elif kind == "lines":
            op = draw(st.sampled_from(["delete", "duplicate", "swap", "long", "blank"]))
            out = _lines_op(out, op, draw(st.integers(0, 10_000)), draw(st.integers(0, 10_000)))
        elif kind == "truncate":
            out = out[: draw(st.integers(0, max(len(out) - 1, 0)))]
        elif kind == "insert":
            pos = draw(st.integers(0, len(out)))
            out = out[:pos] + draw(st.text(max_size=12)) + out[pos:]
        elif kind == "bom":
            out = "\ufeff" + out
        elif kind == "crlf":
            out = out.replace("\r\n", "\n").replace("\n", "\r\n")
        elif kind == "chars":
            if out:
                pos = draw(st.integers(0, len(out) - 1))
                out = out[:pos] + draw(st.sampled_from(["=", ",", "[", "]", '"', "#", "\t",
                                                        "\x00", "é", ";"])) + out[pos + 1:]
    return out


@st.composite
def byte_mutation(draw, data: bytes) -> bytes:
    """One to three byte-level mutations of ``data`` (a binary or an encoded text file)."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["flip", "flip", "truncate", "zero", "insert", "repeat"]))
        if not out:
            break
        pos = draw(st.integers(0, len(out) - 1))
        if kind == "flip":
            out[pos] ^= 1 << draw(st.integers(0, 7))
        elif kind == "truncate":
            del out[pos:]
        elif kind == "zero":
            n = draw(st.integers(1, 64))
            out[pos:pos + n] = bytes(len(out[pos:pos + n]))
        elif kind == "insert":
            out[pos:pos] = draw(st.binary(min_size=1, max_size=16))
        elif kind == "repeat":
            n = draw(st.integers(1, 256))
            out[pos:pos] = out[pos:pos + n]
    return bytes(out)


def refused_or_valid(read, path: Path, *, line: bool = False):
    """Call ``read(path)``; a refusal must be a CatenaryError naming ``path`` (and a line
    number when ``line``). Returns the reader's result, or None when it refused."""
    try:
        return read(path)
    except CatenaryError as exc:
        message = str(exc)
        assert message.strip(), "an error with no message"
        assert path.name in message, f"the error does not name the file: {message}"
        if line and isinstance(exc, InputError) and exc.line is None:
            raise AssertionError(f"a text-format error without a line: {message}") from exc
        return None
