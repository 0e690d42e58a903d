"""Checked HDF5 reading, shared by every reader of our HDF5 files (the results file
:mod:`catenary_io.results_file`, the interaction file :mod:`catenary_io.interaction_file`,
the body file :mod:`catenary_io.flexbody`, the track and the chain): a file opened as the
format it claims to be, and every dataset, attribute and group read with its shape, kind,
finiteness and size checked, so that a damaged file gives a FormatError naming the file
and what in it is wrong, never an h5py traceback, a hang or an array the size of the
machine's memory. Every dataset we write carries ``units`` and ``description`` attributes
(:mod:`catenary_io.h5layout`, the complete list); large arrays are gzip-compressed, so any
HDF5 tool reads them.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

from catenary_io.errors import FormatError, InputError, Problem

H5_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError,
             OverflowError, UnicodeDecodeError, MemoryError, SystemError)
MAX_ARRAY_BYTES_VARIABLE = "CATENARY_MAX_ARRAY_BYTES"
DEFAULT_MAX_ARRAY_BYTES = 4 * 2**30  # one dataset read into memory


def max_array_bytes() -> int:
    """The read budget per dataset: ``$CATENARY_MAX_ARRAY_BYTES`` or 4 GiB."""
    import os

    raw = os.environ.get(MAX_ARRAY_BYTES_VARIABLE, "")
    try:
        return int(float(raw)) if raw.strip() else DEFAULT_MAX_ARRAY_BYTES
    except ValueError:
        raise InputError(Problem(f"{MAX_ARRAY_BYTES_VARIABLE}={raw!r} is not a number of "
                                 "bytes", field=MAX_ARRAY_BYTES_VARIABLE)) from None


@contextlib.contextmanager
def memory_capped(path: Path, what: str):
    """Run a third-party reader (pyNastran) on ``path`` with at most the read budget (or
    8 times the file's size) of address space more than the process holds now: a damaged
    header makes it allocate what the header says (a mutated OP2 matrix record took
    12 GB). A reader that needs more raises FormatError naming the file and the budget.
    The cap (RLIMIT_AS) is the process's while the reader runs; where ``resource`` or
    /proc is missing (not Linux), there is none."""
    try:
        import resource

        with open("/proc/self/statm") as fh:
            held = int(fh.read().split()[0]) * resource.getpagesize()
    except (ImportError, OSError, ValueError):
        yield
        return
    budget = max(max_array_bytes(), 8 * path.stat().st_size)
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = min(c for c in (held + budget, soft, hard) if c != resource.RLIM_INFINITY)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    except MemoryError:
        raise FormatError(Problem(f"reading this {what} needs more memory than the read "
                                  f"budget of {budget:.3g} bytes (a damaged size in the file? "
                                  f"raise it with {MAX_ARRAY_BYTES_VARIABLE})", str(path))
                          ) from None
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _hangs_in_global_heap(path: Path) -> int | None:
    """Offset of a global heap collection (where HDF5 keeps variable-length strings, such
    as our attributes) that the HDF5 1.14 library would decode forever, else None.

    ``H5HG__cache_heap_deserialize`` walks a collection object by object and moves on by
    the object's size; a free-space object (index 0) of size 0 never moves it on. The
    walk here is the library's (sizes of lengths from the superblock), on every
    collection signature in the file: a collection HDF5 never reads costs nothing."""
    import mmap

    if path.stat().st_size < 64:
        return None  # not an HDF5 file: h5py refuses it
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        sig = mm.find(b"\x89HDF\r\n\x1a\n")
        if sig < 0:
            return None
        version = mm[sig + 8]
        lengths = mm[sig + 14] if version < 2 else mm[sig + 10]
        if lengths not in (2, 4, 8):
            return None  # h5py refuses the superblock
        start = mm.find(b"GCOL")
        while start >= 0:
            if _heap_walk_stalls(mm, start, lengths):
                return start
            start = mm.find(b"GCOL", start + 4)
    return None


def _heap_walk_stalls(mm, start: int, lengths: int) -> bool:
    size = int.from_bytes(mm[start + 8:start + 8 + lengths], "little")
    end = start + size
    if size < 8 + lengths or end > len(mm):
        return False  # HDF5 refuses it (or cannot read it) before walking
    pos, header = start + 8 + lengths, 8 + lengths
    while pos < end:
        if pos + header > end:
            return False  # the tail is free space
        index = int.from_bytes(mm[pos:pos + 2], "little")
        obj = int.from_bytes(mm[pos + 8:pos + 8 + lengths], "little")
        need = header + -(-obj // 8) * 8 if index else obj
        if need == 0 or need >= 2**63:  # stays put (or wraps the library's pointer)
            return True
        pos += need
    return False


def _open(path: Path):
    """The HDF5 file at ``path``, open for reading (after the global heap check)."""
    import h5py

    if not path.is_file():
        raise InputError(Problem("file not found", str(path)))
    offset = _hangs_in_global_heap(path)
    if offset is not None:
        raise FormatError(Problem(f"damaged HDF5 file: the global heap at byte {offset} (its "
                                  "variable-length strings) holds an object of size 0",
                                  str(path)))
    try:
        return h5py.File(path, "r")
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"not an HDF5 file ({_short(exc)})", str(path))) from None


def open_file(path: str | Path):
    """An HDF5 file of any layout, open for reading (damaged files raise FormatError)."""
    return _open(Path(path))


def file_format(path: str | Path) -> str:
    """The ``format`` attribute of an HDF5 file ('' when it has none)."""
    with _open(Path(path)) as f:
        return text(attribute(f, "format", ""))


def open_checked(path: str | Path, fmt: str, version: int):
    """Open an HDF5 file of our format ``fmt`` for reading; wrong files raise FormatError."""
    path = Path(path)
    f = _open(path)
    try:
        found = text(attribute(f, "format", ""))
        if found != fmt:
            raise FormatError(Problem(f"not a {fmt} file (format attribute {found!r})",
                                      str(path)))
        raw = attribute(f, "version", 0)
        try:
            found_version = int(raw)
        except (TypeError, ValueError, OverflowError):
            raise FormatError(Problem(f"schema version {raw!r} is not a number", str(path),
                                      field="version")) from None
        if found_version > version or found_version < 1:
            raise FormatError(Problem(f"schema version {found_version}: this reader reads 1 "
                                      f"to {version}", str(path), field="version"))
    except BaseException:
        f.close()
        raise
    return f


def _short(exc: BaseException) -> str:
    first = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {first[:120]}"


def attribute(obj, name: str, default=None):
    """Attribute ``name`` of an open file, group or dataset (``default`` when absent); an
    unreadable one raises FormatError naming the file and the attribute."""
    import h5py

    where = str(obj.file.filename)
    try:
        if name not in obj.attrs:
            return default
        kind = h5py.h5a.open(obj.id, name.encode()).get_type().get_class()
        if not _plain(kind):
            raise FormatError(Problem(f"attribute '{name}' of '{obj.name}' is of HDF5 type "
                                      f"class {kind}, not text or numbers", where, field=name))
        value = obj.attrs[name]
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"attribute '{name}' of '{obj.name}' cannot be read "
                                  f"({_short(exc)})", where, field=name)) from None
    if isinstance(value, np.ndarray) and value.dtype.kind == "O":
        value = np.array([v.decode(errors="replace") if isinstance(v, bytes) else v
                          for v in value.ravel()], dtype=object).reshape(value.shape)
    return value


def number_attribute(obj, name: str, *, minimum: float | None = None) -> float:
    """A finite number attribute (at least ``minimum``), or FormatError naming it."""
    value = attribute(obj, name)
    try:
        number = float(np.asarray(value).reshape(()))
    except (TypeError, ValueError):
        number = float("nan")
    if not np.isfinite(number) or (minimum is not None and number < minimum):
        bound = "" if minimum is None else f" not below {minimum:g}"
        raise FormatError(Problem(f"attribute '{name}' of '{obj.name}' is {value!r}, expected "
                                  f"a finite number{bound}", str(obj.file.filename),
                                  field=name))
    return number


def text(value) -> str:
    """An attribute or dataset element as text."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    return value.decode(errors="replace") if isinstance(value, bytes) else str(value)


def has(f, name: str) -> bool:
    """Whether ``name`` exists in the open file (a damaged index raises FormatError)."""
    try:
        return name in f
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"'/{name}' cannot be looked up ({_short(exc)})",
                                  str(f.filename), field=name)) from None


def group(f, name: str):
    """Group ``name`` of an open file, or FormatError when it is not a readable group."""
    import h5py

    try:
        g = f[name]
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"group '/{name}' cannot be read ({_short(exc)})",
                                  str(f.filename), field=name)) from None
    if not isinstance(g, h5py.Group):
        raise FormatError(Problem(f"'/{name}' is not a group", str(f.filename), field=name))
    return g


def members(f, name: str) -> list[str]:
    """The names in group ``name`` (sorted), or FormatError naming it."""
    g = group(f, name)
    try:
        return sorted(g.keys())
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"group '/{name}' cannot be listed ({_short(exc)})",
                                  str(f.filename), field=name)) from None


def attributes(obj) -> dict:
    """Every attribute of a file, group or dataset, each read as :func:`attribute`."""
    try:
        names = list(obj.attrs.keys())
    except H5_ERRORS as exc:
        raise FormatError(Problem(f"the attributes of '{obj.name}' cannot be listed "
                                  f"({_short(exc)})", str(obj.file.filename))) from None
    odd = [k for k in names if not isinstance(k, str)]
    if odd:  # h5py hands back a name it cannot decode as bytes
        raise FormatError(Problem(f"attribute name {odd[0]!r} of '{obj.name}' is not UTF-8 "
                                  "text (a damaged file?)", str(obj.file.filename),
                                  field=obj.name))
    return {k: attribute(obj, k) for k in names}


def _plain(kind: int) -> bool:
    """Whether an HDF5 type class is one our files hold (numbers, text, h5py's bools): the
    only ones read. HDF5 1.14 crashes (SIGSEGV) converting a damaged variable-length
    sequence, which one flipped bit in a string attribute's type makes of it."""
    import h5py

    return kind in (h5py.h5t.INTEGER, h5py.h5t.FLOAT, h5py.h5t.STRING, h5py.h5t.ENUM)


KINDS = {"f": "fiu", "i": "iu", "b": "bui", "S": "SOU"}
WHAT = {"f": "numbers", "i": "integers", "b": "flags", "S": "text"}


def dataset(f, name: str, ndim: int | None = None, kind: str | None = None,
            finite: bool | str = True):
    """The array of dataset ``name`` of an open file, or a FormatError naming the file and
    the dataset when it is missing, unreadable (a damaged compressed chunk), larger than
    the read budget (:func:`max_array_bytes`), not of the expected number of dimensions /
    kind ('f' real, 'i' integer, 'b' bool, 'S' text) or, for numbers, not finite
    (``finite='nan'``: NaN allowed, infinities not; False: no check)."""
    import h5py

    where = str(f.filename)

    def refuse(message: str):
        return FormatError(Problem(f"dataset '/{name}' {message}", where, field=name))

    if not has(f, name):
        raise refuse("is missing")
    try:
        ds = f[name]
        if not isinstance(ds, h5py.Dataset):
            raise refuse("is not a dataset")
        shape, dtype = ds.shape, ds.dtype
        if not _plain(ds.id.get_type().get_class()):
            raise refuse(f"is of HDF5 type class {ds.id.get_type().get_class()}, not text or "
                         "numbers")
        if shape is None:
            raise refuse("has no shape (an empty dataspace)")
        size = int(np.prod(shape, dtype=object)) * max(dtype.itemsize, 1)
        budget = max_array_bytes()
        if size > budget:
            raise refuse(f"holds {shape} x {dtype.itemsize} bytes = {size:.3g} bytes, over "
                         f"the read budget of {budget:.3g} bytes (raise it with "
                         f"{MAX_ARRAY_BYTES_VARIABLE})")
        value = np.asarray(ds[()])
    except H5_ERRORS as exc:
        raise refuse(f"cannot be read ({_short(exc)})") from None
    if ndim is not None and value.ndim != ndim:
        raise refuse(f"has {value.ndim} dimensions, expected {ndim}")
    if kind is not None and value.dtype.kind not in KINDS[kind]:
        raise refuse(f"holds {value.dtype}, expected {WHAT[kind]}")
    if finite and value.dtype.kind in "fc":
        bad = np.isinf(value) if finite == "nan" else ~np.isfinite(value)
        if bad.any():
            at = tuple(int(i) for i in np.argwhere(bad)[0])
            raise refuse(f"holds {value[at]} at {at}, expected finite numbers")
    return value


def same_length(f, names: list[str], arrays: list[np.ndarray], axis: list[int]) -> None:
    sizes = {n: a.shape[k] for n, a, k in zip(names, arrays, axis, strict=True)}
    if len(set(sizes.values())) > 1:
        raise FormatError(Problem("datasets disagree in size: " + ", ".join(
            f"/{n} {v}" for n, v in sizes.items()), str(f.filename)))


def refuse_unless(f, ok, name: str, message: str) -> None:
    """FormatError naming the file and dataset ``name`` unless ``ok``."""
    if not ok:
        raise FormatError(Problem(f"dataset '/{name}' {message}", str(f.filename), field=name))


def ids(f, name: str) -> np.ndarray:
    """A dataset of entity ids: integers, each once, all positive."""
    value = dataset(f, name, 1, "i")
    unique, counts = np.unique(value, return_counts=True)
    refuse_unless(f, not len(value) or unique[0] > 0, name, f"holds the id {unique[:1]}, "
                  "expected positive ids")
    refuse_unless(f, np.all(counts == 1), name, f"repeats the id {unique[counts > 1][:1]}")
    return value
