"""OP4 matrix files: KGG, MGG, differential stiffness, KAA/MAA.

Reading takes binary OP4 through pyNastran and ASCII OP4 through a strict reader of our
own (pyNastran's ASCII reader fills a column with zeros where a data line is missing,
and two matrices of one name come back as a list); writing produces ASCII OP4 (pyNastran
1.4 cannot write sparse binary OP4), atomically. Matrices come back as scipy CSR
matrices.

ASCII layout (MSC DMAP OUTPUT4, formatted): per matrix a header line ``NCOL NROW FORM
TYPE`` (4I8), the name (A8) and the number format (e.g. ``1P,3E23.16``); per stored column
a line ``ICOL IROW NW`` (3I8), then its values, several per line in the header's format.
``IROW > 0`` is a dense column starting at row IROW holding NW words; ``IROW = 0`` a
sparse one of strings, each led by ``IS = IROW + 65536 (L + 1)`` (bigmat: ``L + 1`` and
IROW, 2I8) for L words. A last column ``NCOL + 1`` closes the matrix. Real single and
complex single values are 1 and 2 words, double 2 and 4.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from catenary_io.atomic import atomic_path
from catenary_io.errors import FormatError, InputError, Problem
from catenary_io.hdf5 import MAX_ARRAY_BYTES_VARIABLE, max_array_bytes, memory_capped

FORMS = {"square": 1, "rectangular": 2, "symmetric": 6}
WORDS = {1: 1, 2: 2, 3: 2, 4: 4}  # per value of each TYPE (RS, RD, CS, CD)
_FORMAT = re.compile(r"(\d*)E(\d+)\.(\d+)", re.IGNORECASE)


def read_op4(path: str | Path) -> dict:
    """Every matrix of an OP4 file: name -> CSR matrix. A file that is not OP4, a damaged
    one, two matrices of one name or numbers that are not finite raise FormatError
    naming the file (and for ASCII OP4 the line)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(Problem("file not found", str(path)))
    raw = path.read_bytes()
    if raw.isascii() and b"\x00" not in raw:
        matrices = _AsciiOp4(path, raw.decode("ascii")).read()
    else:
        matrices = _read_binary(path)
    if not matrices:
        raise FormatError(Problem("no matrix in this OP4 file", str(path)))
    for name, m in matrices.items():
        if not np.all(np.isfinite(m.data)):
            raise FormatError(Problem(f"matrix {name} holds numbers that are not finite",
                                      str(path), field=name))
    return matrices


def _read_binary(path: Path) -> dict:
    import contextlib
    import io

    import scipy.sparse as sp
    from cpylog import get_logger
    from pyNastran.op4.op4 import read_op4 as _read

    try:
        with memory_capped(path, "OP4 file"), contextlib.redirect_stdout(io.StringIO()):
            matrices = _read(str(path), log=get_logger(level="error"))  # (it prints)
    except (FormatError, MemoryError):
        raise
    except Exception as exc:  # pyNastran raises many kinds on broken files
        raise FormatError(Problem(f"not a readable OP4 file ({type(exc).__name__}: "
                                  f"{str(exc)[:120]})", str(path))) from None
    out = {}
    for name, m in matrices.items():
        if isinstance(m.data, list):  # pyNastran's way of keeping a second one
            raise FormatError(Problem(f"{len(m.data)} matrices are named {name}", str(path),
                                      field=name))
        try:
            out[str(name)] = sp.csr_matrix(m.data)
        except (TypeError, ValueError) as exc:
            raise FormatError(Problem(f"matrix {name} is not a readable matrix ({exc})",
                                      str(path), field=name)) from None
    return out


class _AsciiOp4:
    """A strict reader of ASCII OP4 (the layout in the module docstring): every count the
    file states is checked against what it holds, each error at its line.

    pyNastran's writer (ours, :func:`write_op4`) gives every string of a sparse column the
    column's word count L and the column ``NW = L + 1``; MSC's layout gives each string its
    own. Both are read, and a column must agree with one of them in full, so a missing or
    extra line is refused either way."""

    def __init__(self, path: Path, text: str):
        self.path, self.lines, self.k = path, text.splitlines(), 0

    def fail(self, message: str, line: int | None = None, name: str | None = None):
        return FormatError(Problem(message, str(self.path), line or self.k, field=name))

    def ints(self, count: int, what: str, line: str | None = None) -> list[int] | None:
        """The next line as ``count`` integers of 8 columns (Fortran I8) and nothing else;
        with ``line`` given, that line parsed without moving on (None if it is not)."""
        peek = line is not None
        if not peek:
            if self.k >= len(self.lines):
                raise self.fail(f"the file ends where {what} should follow", len(self.lines))
            line = self.lines[self.k]
            self.k += 1
        try:
            if line[8 * count:].strip():
                raise ValueError
            return [int(line[8 * i:8 * i + 8]) for i in range(count)]
        except ValueError:
            if peek:
                return None
            raise self.fail(f"expected {what} ({count} integers of 8 columns), found "
                            f"{line.strip()[:60]!r}") from None

    def read(self) -> dict:
        out: dict = {}
        while self.k < len(self.lines):
            if not self.lines[self.k].strip():
                self.k += 1
                continue
            start = self.k + 1
            name, matrix = self.matrix()
            if name in out:
                raise self.fail(f"a second matrix named {name}", start, name)
            out[name] = matrix
        return out

    def matrix(self):
        import scipy.sparse as sp

        header = self.lines[self.k]
        head = self.ints(4, "a matrix header NCOL NROW FORM TYPE", header[:32])
        ncol, nrow, _form, kind = head or (0, 0, 0, 0)
        self.k += 1
        name = header[32:40].strip()
        fmt = _FORMAT.search(header[40:])
        if head is None or not name or fmt is None or kind not in WORDS or ncol < 1 \
                or nrow == 0:
            raise self.fail(f"not an OP4 matrix header: {header.strip()[:60]!r} (NCOL NROW "
                            "FORM TYPE as 4I8, the name as A8, a number format)")
        budget = max_array_bytes()
        if 8 * (max(ncol, abs(nrow)) + 1) > budget:  # the sparse index alone
            raise self.fail(f"matrix {name} is {abs(nrow)} x {ncol}: its index needs more than "
                            f"the read budget of {budget:.3g} bytes (raise it with "
                            f"{MAX_ARRAY_BYTES_VARIABLE})", self.k, name)
        self.per_line, self.width = int(fmt.group(1) or 1), int(fmt.group(2))
        self.words, self.complex = WORDS[kind], kind > 2
        self.name, self.nrow, self.bigmat = name, abs(nrow), nrow < 0
        rows, cols, values = [], [], []
        seen: set[int] = set()  # columns come in any order (pyNastran's writer's), once each
        while True:
            at = self.k + 1
            icol, irow, nw = self.ints(3, f"a column record of {name} (ICOL IROW NW)")
            if icol == ncol + 1:
                self.values(1, at)  # the closing record's one value
                break
            if not 0 < icol <= ncol or icol in seen or irow < 0 or nw < 1:
                raise self.fail(f"matrix {name}: column record ICOL {icol} IROW {irow} NW {nw} "
                                f"(columns 1 to {ncol}, each once)", at, name)
            seen.add(icol)
            for first, entries in (self.dense(irow, nw, at) if irow else self.sparse(nw, at)):
                if first < 1 or first + len(entries) - 1 > self.nrow:
                    raise self.fail(f"matrix {name}: column {icol} rows {first} to "
                                    f"{first + len(entries) - 1} outside 1 to {self.nrow}", at,
                                    name)
                rows.extend(range(first - 1, first - 1 + len(entries)))
                cols.extend([icol - 1] * len(entries))
                values.extend(entries)
        dtype = complex if self.complex else float
        m = sp.coo_matrix((np.asarray(values, dtype=dtype), (rows, cols)),
                          shape=(self.nrow, ncol))
        return name, m.tocsr()

    def dense(self, irow: int, nw: int, at: int):
        if nw % self.words:
            raise self.fail(f"matrix {self.name}: NW {nw} is not a whole number of values",
                            at, self.name)
        return [(irow, self.values(nw // self.words, at))]

    def sparse(self, nw: int, at: int):
        """The strings of a sparse column of NW words: (first row, values) each."""
        strings, declared, header = [], [], 2 if self.bigmat else 1
        while True:
            if self.bigmat:
                length, irow = self.ints(2, f"a string header of {self.name} (L+1 IROW)")
                length -= 1
            else:
                (packed,) = self.ints(1, f"a string header of {self.name} (IS)")
                length, irow = packed // 65536 - 1, packed % 65536
            if length < self.words or length % self.words:
                raise self.fail(f"matrix {self.name}: a string of {length} words at row {irow}",
                                self.k, self.name)
            declared.append(length)
            strings.append((irow, self.values(length // self.words, self.k, early=True)))
            found = [len(v) * self.words for _, v in strings]
            if not self.at_string_header():
                break
        total = sum(found)
        msc = declared == found and nw == total + header * len(strings)
        pynastran = all(d == total for d in declared) and nw == total + header
        if not (msc or pynastran):
            raise self.fail(f"matrix {self.name}: a sparse column of NW {nw} words whose "
                            f"strings declare {declared} words and hold {found} (a line "
                            "missing or extra?)", at, self.name)
        return strings

    def at_string_header(self) -> bool:
        """Whether the next line is a string header (I8; bigmat 2I8), not a column record
        (3I8) or anything else."""
        line = self.lines[self.k] if self.k < len(self.lines) else ""
        return self.ints(2 if self.bigmat else 1, "", line) is not None

    def values(self, count: int, at: int, early: bool = False) -> np.ndarray:
        """The next ``count`` values (complex: two numbers each), ``per_line`` numbers of
        ``width`` columns a line; with ``early``, fewer when a line of integers (the next
        string or column) comes first."""
        n = count * (2 if self.complex else 1)
        out: list[float] = []
        while len(out) < n:
            if self.k >= len(self.lines):
                raise self.fail(f"matrix {self.name}: the file ends {n - len(out)} numbers "
                                "short", len(self.lines), self.name)
            line = self.lines[self.k]
            if early and out and (self.ints(1 + self.bigmat, "", line) is not None
                                  or self.ints(3, "", line) is not None):
                break  # the next string or column: judged by the caller
            self.k += 1
            take = min(self.per_line, n - len(out))
            held = -(-len(line.rstrip()) // self.width)
            if held > take or (held < take and not early):
                raise self.fail(f"matrix {self.name}: {held} numbers of {self.width} columns on "
                                f"the line where {take} belong ({n - len(out)} still to come: a "
                                "line missing or extra?)", self.k, self.name)
            fields = [line[self.width * i:self.width * (i + 1)] for i in range(held)]
            try:
                out.extend(float(f.replace("D", "E").replace("d", "e")) for f in fields)
            except ValueError:
                raise self.fail(f"matrix {self.name}: expected {take} numbers of {self.width} "
                                f"columns, found {line.strip()[:60]!r} ({n - len(out)} still to "
                                "come: a line missing?)", self.k, self.name) from None
            if held < take:
                break  # a string shorter than its header says (pyNastran's; judged after)
        a = np.array(out)
        if self.complex and len(a) % 2:
            raise self.fail(f"matrix {self.name}: {len(a)} numbers where complex values need "
                            "two each", self.k, self.name)
        return a[0::2] + 1j * a[1::2] if self.complex else a


def write_op4(path: str | Path, matrices: dict) -> Path:
    """Write ``{name: matrix}`` (dense or sparse) as ASCII OP4 in double precision."""
    import scipy.sparse as sp
    from pyNastran.op2.result_objects.matrix import Matrix
    from pyNastran.op4.op4 import OP4

    out = {}
    for name, m in matrices.items():
        m = sp.coo_matrix(m)
        sym = m.shape[0] == m.shape[1] and abs(m - m.T).max() <= 1e-12 * max(abs(m).max(), 1)
        form = FORMS["symmetric"] if sym else FORMS["square" if m.shape[0] == m.shape[1]
                                                    else "rectangular"]
        out[name] = Matrix(name, form, data=m)
    with atomic_path(path) as tmp:
        OP4(debug=False).write_op4(str(tmp), out, precision="double", is_binary=False)
    return Path(path)


def symmetric(m, rtol: float = 1e-9) -> bool:
    """True when a square matrix equals its transpose to ``rtol`` of its largest entry."""
    return m.shape[0] == m.shape[1] and float(abs(m - m.T).max()) <= rtol * float(
        max(abs(m).max(), np.finfo(float).tiny))
