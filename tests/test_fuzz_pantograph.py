"""The pantograph readers and the fit under generated damage (#22).

Starting files: the text of two presets (read from the package with importlib.resources,
one with a ``[strips]`` table added) and a transfer function CSV written by our writer
from the closed-form transfer function of the EN 50318 pantograph (two masses, rigid
contact, written out below, not taken from the solver). Each is mutated as text
(:func:`tests.fuzz.text_mutation`) and as bytes (:func:`tests.fuzz.byte_mutation`). A
reader must refuse a damaged file with a CatenaryError naming the file, and the line
wherever the problem is on one, or return a result whose invariants hold (the bounds
are restated here as numbers, not imported). The fit runs on mutated CSVs (cartesian
or polar columns only, so that changed numbers reach it) within its default budget: it
must refuse, stop with a ConvergenceError naming the file, or return a valid pantograph.
"""

from __future__ import annotations

import csv
import io
import math
from importlib import resources

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catenary_io.errors import CatenaryError, InputError
from catenary_io.pantograph import read_pantograph, read_transfer_csv, write_transfer_csv
from solvers.pantograph import fit, frequency_response
from tests.fuzz import CASES, FUZZ, byte_mutation, text_mutation

#: the fit is slower than a reader: this many mutated CSVs (and a quarter as many damaged
#: arrays, each reaching the fit) run in about 50 s (and 30 s) on 2 cores shared by others
FIT_CASES = max(min(CASES, 500), 1)
#: phrases of the problems that concern a whole file rather than one of its lines
WHOLE_FILE = ("missing", "empty", "at least")

# EN 50318 reference pantograph (catenary_io/data/pantographs/en50318.toml)
EN50318 = {"masses": (7.2, 15.0), "stiffness": (4200.0, 50.0), "damping": (10.0, 90.0)}
FREQUENCY = np.geomspace(0.2, 20.0, 24)


def closed_form_en50318(f):
    """Contact force per bar displacement [N/m] of the 2-mass chain with the head moving
    with the bar: ``H = -(D11 - D12^2 / D22)``, ``D = K - w^2 M + i w C``."""
    (m1, m2), (k1, k2), (c1, c2) = EN50318.values()
    w = 2 * np.pi * np.asarray(f)
    d11 = k1 + 1j * w * c1 - w**2 * m1
    d22 = k1 + k2 + 1j * w * (c1 + c2) - w**2 * m2
    d12 = -(k1 + 1j * w * c1)
    return -(d11 - d12**2 / d22)


def preset_text(name: str) -> str:
    return resources.files("catenary_io.data").joinpath("pantographs", f"{name}.toml") \
        .read_text("utf-8")


@pytest.fixture(scope="module")
def starts(tmp_path_factory):
    """The valid starting files: pantograph TOML texts, the full CSV and its cartesian-
    and polar-only versions."""
    out = tmp_path_factory.mktemp("starts")
    full = write_transfer_csv(out / "tf.csv", FREQUENCY, closed_form_en50318(FREQUENCY))
    full = full.read_text("utf-8")
    return {"toml": [preset_text("dsa380"),
                     preset_text("en50318") + "\n[strips]\nspacing_m = 0.6\nshare = 0.5\n"],
            "csv": [full],
            "fit": [_columns(full, ("frequency_hz", "real", "imag")),
                    _columns(full, ("frequency_hz", "magnitude", "phase_deg"))]}


def _columns(text: str, keep: tuple[str, ...]) -> str:
    rows = list(csv.reader(io.StringIO(text)))
    idx = [rows[0].index(c) for c in keep]
    return "".join(",".join(r[i] for i in idx) + "\n" for r in rows)


def test_the_starting_files_are_valid(starts, tmp_path):
    p = read_pantograph("en50318")
    assert (p.masses, p.stiffness, p.damping) == tuple(EN50318.values())
    np.testing.assert_allclose(frequency_response(p, FREQUENCY).value,
                               closed_form_en50318(FREQUENCY), rtol=1e-12)
    for k, text in enumerate(starts["toml"]):
        (tmp_path / f"p{k}.toml").write_text(text, "utf-8")
        check_pantograph(read_pantograph(tmp_path / f"p{k}.toml"))
    for k, text in enumerate(starts["csv"] + starts["fit"]):
        (tmp_path / f"t{k}.csv").write_text(text, "utf-8")
        f, h = read_transfer_csv(tmp_path / f"t{k}.csv")
        check_transfer(f, h, text)
        np.testing.assert_allclose(h, closed_form_en50318(FREQUENCY), rtol=1e-7)


# ------------------------------------------------------------------ invariants
def check_refusal(exc: CatenaryError, path) -> None:
    """The error names the file; each located problem names its line unless it is about
    the file as a whole (a missing key, an empty file, too few points)."""
    message = str(exc)
    assert message.strip() and path.name in message, f"the error does not name the file: " \
        f"{message}"
    assert len(message) < 2000, f"an error of {len(message)} characters"
    if isinstance(exc, InputError):
        for p in exc.problems:
            assert p.file and path.name in p.file, f"a problem without the file: {p}"
            if p.line is None:
                assert any(w in p.message for w in WHOLE_FILE), f"a problem without a line: {p}"


def check_pantograph(p) -> None:
    n = p.n
    assert 1 <= n <= 10, f"{n} masses"
    assert isinstance(p.name, str) and p.name.strip() and isinstance(p.source, str), "name"
    for key, low, high in (("masses", 0.01, 1000.0), ("stiffness", 0.0, 1e8),
                           ("damping", 0.0, 1e6)):
        v = np.array(getattr(p, key), dtype=float)
        assert v.shape == (n,), f"{key}: {v.shape} for {n} masses"
        assert np.all(np.isfinite(v)) and np.all((v >= low) & (v <= high)), f"{key}: {v}"
    for key in ("static_force_mass", "aero_mass"):  # no wrap-around to another mass
        value = getattr(p, key)
        assert type(value) is int and 0 <= value < n, f"{key}: {value!r} of {n} masses"
    assert math.isfinite(p.static_force) and 0 <= p.static_force <= 1000, \
        f"static_force: {p.static_force}"
    assert len(p.aero_coefficients) <= 6, f"aero: {len(p.aero_coefficients)} terms"
    aero = [p.aero_force(v) for v in np.linspace(0, 500, 11)]
    assert all(math.isfinite(a) and abs(a) <= 1000 for a in aero), f"aero: {aero}"
    points = p.strip_points()
    assert points == ((0.0, 1.0),) or math.isclose(sum(s for _, s in points), 1.0) and all(
        0.01 <= s <= 0.99 for _, s in points), f"strips: {points}"
    assert all(math.isfinite(o) and abs(o) <= 1.0 for o, _ in points), f"strips: {points}"
    # the consumer: a transfer function that is finite
    assert np.all(np.isfinite(frequency_response(p, [0.5, 5.0, 50.0]).value)), "response"


def check_transfer(f, h, text: str) -> None:
    assert f.ndim == 1 and h.shape == f.shape and len(f) >= 3, f"shapes {f.shape} {h.shape}"
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(h)), "non-finite values"
    assert np.all(np.diff(f) > 0), "frequencies that do not increase"
    assert f[0] >= 1e-3 and f[-1] <= 1e4, f"frequencies {f[0]}..{f[-1]} Hz"
    assert np.all((np.abs(h) >= 1e-6) & (np.abs(h) <= 1e13)), f"magnitudes {np.abs(h)}"
    rows = _independent_rows(text)
    if rows and len(rows) == len(f) and "frequency_hz" in rows[0]:  # read another way
        assert np.allclose(f, [r.get("frequency_hz") for r in rows], rtol=1e-12), \
            "frequencies other than the file's"
        if {"real", "imag"} <= set(rows[0]) and {"magnitude", "phase_deg"} <= set(rows[0]):
            cart = np.array([complex(r["real"], r["imag"]) for r in rows])
            polar = np.array([r["magnitude"] * np.exp(1j * np.radians(r["phase_deg"]))
                              for r in rows])
            assert np.all(np.abs(cart - polar) <= 1e-6 * np.abs(cart)), \
                "magnitude/phase and real/imag disagree"


def _independent_rows(text: str):
    """The data rows as csv.DictReader reads the whole file (numbers), or None where it
    cannot."""
    lines = [x for x in text.splitlines() if x.strip() and not x.lstrip().startswith("#")]
    try:
        rows = list(csv.DictReader(io.StringIO("\n".join(lines))))
        return [{k.strip().lower(): float(v) for k, v in r.items() if k} for r in rows]
    except (csv.Error, AttributeError, TypeError, ValueError):
        return None


def check_fit(r, n: int) -> None:
    check_pantograph(r.pantograph)
    assert r.pantograph.n == n
    assert math.isfinite(r.relative_rms) and r.relative_rms >= 0
    assert math.isfinite(r.max_relative) and r.max_relative >= r.relative_rms
    assert all(math.isfinite(v) and v >= 0 for v in r.sensitivity.values())
    assert 1 <= r.iterations <= r.evaluations


# ------------------------------------------------------------------ the properties
def _mutated(data, tmp_path, texts, name, mutation="text"):
    text = data.draw(st.sampled_from(texts))
    raw = (data.draw(text_mutation(text)).encode("utf-8", "surrogatepass") if mutation == "text"
           else data.draw(byte_mutation(text.encode("utf-8"))))
    path = tmp_path / name
    path.write_bytes(raw)
    return path


def _read(read, path):
    try:
        return read(path)
    except CatenaryError as exc:
        check_refusal(exc, path)
        return None


def _pantograph_case(path):
    p = _read(read_pantograph, path)
    if p is not None:
        check_pantograph(p)


def _transfer_case(path):
    result = _read(read_transfer_csv, path)
    if result is not None:
        check_transfer(*result, path.read_bytes().decode("utf-8-sig", "replace"))
    return result


READERS = {"toml": (_pantograph_case, "pantograph.toml"), "csv": (_transfer_case, "measured.csv")}


@pytest.mark.parametrize("mutation", ["text", "bytes"])
@pytest.mark.parametrize("start", sorted(READERS))
@FUZZ
@given(data=st.data())
def test_reader_refuses_or_reads_valid(starts, tmp_path, data, start, mutation):
    case, name = READERS[start]
    case(_mutated(data, tmp_path, starts[start], name, mutation))


@settings(FUZZ, max_examples=FIT_CASES)
@given(data=st.data())
def test_fit_on_mutated_transfer_functions(starts, tmp_path, data):
    path = _mutated(data, tmp_path, starts["fit"], "measured.csv")
    measured = _transfer_case(path)
    if measured is None:
        return
    try:
        r = fit(*measured, 2, source=str(path))
    except CatenaryError as exc:
        check_refusal(exc, path)
        return
    check_fit(r, 2)


ODD = [0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 1e-6, 1e13,
       -1.0, 1e6]


@settings(FUZZ, max_examples=max(FIT_CASES // 4, 1))
@given(data=st.data())
def test_fit_on_damaged_arrays(data):
    """The fit called with arrays (no reader in between): values replaced, scaled or cut;
    its own checks must refuse what it cannot fit, naming the source. A budget of 600
    evaluations (a fifth of the default) keeps each case short and reaches the
    ConvergenceError more often."""
    f, h = FREQUENCY.copy(), closed_form_en50318(FREQUENCY)
    for _ in range(data.draw(st.integers(1, 4))):
        if not len(f):
            break
        i = data.draw(st.integers(0, len(f) - 1))
        kind = data.draw(st.sampled_from(["f", "real", "imag", "scale", "cut"]))
        value = data.draw(st.sampled_from(ODD) | st.floats(-1e6, 1e6))
        if kind == "f":
            f[i] = value
        elif kind in ("real", "imag"):
            h[i] = complex(value, h[i].imag) if kind == "real" else complex(h[i].real, value)
        elif kind == "scale":
            with np.errstate(all="ignore"):
                h = h * (value if np.isfinite(value) and value != 0 else 1e9)
        else:
            f, h = f[:i], h[:i]
    n = data.draw(st.integers(1, 3))
    try:
        with np.errstate(all="ignore"):
            r = fit(f, h, n, source="arrays", max_evaluations=600)
    except CatenaryError as exc:
        assert "arrays" in str(exc), str(exc)
        return
    check_fit(r, n)
