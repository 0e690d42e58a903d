"""Pantograph inputs (#22): each class of bad parameter file, transfer function CSV and fit
input that once crashed, wrapped round or was accepted is refused by name, line and key
with its bound stated; the presets pass; valid files round-trip."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from catenary_io.errors import ConvergenceError, InputError
from catenary_io.pantograph import (
    PRESET_FILES,
    Pantograph,
    range_problems,
    read_pantograph,
    read_transfer_csv,
    write_pantograph,
    write_transfer_csv,
)
from solvers.pantograph import FIT_EVALUATIONS, Contact, fit, frequency_response

BASE = """name = "two masses"
masses = [7.2, 15.0]
stiffness = [4200.0, 50.0]
damping = [10.0, 90.0]
static_force = 120.0
static_force_mass = 2
"""


def refused(tmp_path, text: str, *parts: str, name: str = "p.toml", read=read_pantograph):
    """Read ``text`` as a file; return the error, having checked that it names the file
    and contains each of ``parts``."""
    path = tmp_path / name
    path.write_text(text, "utf-8")
    with pytest.raises(InputError) as err:
        read(path)
    message = str(err.value)
    assert str(path) in message
    for part in parts:
        assert part in message, (part, message)
    return err.value


def at(err: InputError, line: int, field: str | None = None) -> None:
    assert err.line == line and (field is None or err.field == field), err.problems


# ------------------------------------------------------------------ parameter files
@pytest.mark.parametrize("name", sorted(PRESET_FILES))
def test_presets_are_valid_and_in_range(name):
    p = read_pantograph(name)
    assert range_problems(p) == [] and 0 <= p.static_force_mass < p.n


@pytest.mark.parametrize("value", ["0", "-1", "3", "inf", "nan", "true", "2.0", '"2"', "[2]"])
def test_mass_numbers_name_a_mass_without_wrapping(tmp_path, value):
    # 0 and -1 were Python negative indices (another mass); inf crashed int()
    text = BASE.replace("static_force_mass = 2", f"static_force_mass = {value}")
    at(refused(tmp_path, text, "static_force_mass", "integer 1..2", "1 = the head"), 6)
    text = BASE + f"aero_mass = {value}\n"
    at(refused(tmp_path, text, "aero_mass", "integer 1..2"), 7, "aero_mass")


def test_bools_are_not_numbers(tmp_path):
    at(refused(tmp_path, BASE.replace("[7.2, 15.0]", "[true, 15.0]"), "finite numbers",
               "value 1 is true"), 2, "masses")
    at(refused(tmp_path, BASE.replace("120.0", "false"), "static_force", "finite"), 5)


@pytest.mark.parametrize("value, part", [("nan", "finite"), ("inf", "finite"),
                                         ("0.0", "positive"), ("-1.0", "positive"),
                                         ("1e300", "outside 0.01-1000 kg"),
                                         ("0.001", "outside 0.01-1000 kg")])
def test_masses_finite_positive_and_in_range(tmp_path, value, part):
    at(refused(tmp_path, BASE.replace("15.0]", f"{value}]"), part, "value 2"), 2, "masses")


def test_stiffness_damping_and_lengths(tmp_path):
    at(refused(tmp_path, BASE.replace("50.0]", "-1.0]"), "not negative [N/m]"), 3, "stiffness")
    at(refused(tmp_path, BASE.replace("90.0]", "2e6]"), "outside 0-1e+06 N s/m"), 4,
       "damping")
    at(refused(tmp_path, BASE.replace("[4200.0, 50.0]", "[4200.0]"), "1 value",
               "as many as masses (2)"), 3, "stiffness")
    at(refused(tmp_path, BASE.replace("[7.2, 15.0]", "[]"), "at least one mass"), 2)
    at(refused(tmp_path, BASE.replace("[7.2, 15.0]", "7.2"), "list of numbers"), 2)


def test_static_force_range_and_the_expert_way_past_it(tmp_path):
    for value in ("1500.0", "-5.0"):
        at(refused(tmp_path, BASE.replace("120.0", value), "outside 0-1000 N",
                   "allow_out_of_range = true"), 5, "static_force")
    path = tmp_path / "expert.toml"
    path.write_text(BASE.replace("120.0", "1500.0") + "allow_out_of_range = true\n")
    assert read_pantograph(path).static_force == 1500.0
    path.write_text(BASE + "allow_out_of_range = 1\n")
    with pytest.raises(InputError, match="true or false"):
        read_pantograph(path)


def test_aerodynamic_coefficients(tmp_path):
    at(refused(tmp_path, BASE + "aero_coefficients = [0.0, nan]\n", "finite numbers"), 7)
    at(refused(tmp_path, BASE + "aero_coefficients = [0.0, 0.0, 1e300]\n",
               "outside -1000..1000 N over 0-500 km/h"), 7, "aero_coefficients")
    at(refused(tmp_path, BASE + "aero_coefficients = [0, 0, 0, 0, 0, 0, 0]\n", "7 terms",
               "at most 6"), 7)


@pytest.mark.parametrize("table, line, part", [
    ("strips = 5\n", 7, "must be a table"),  # crashed: dict(5)
    ("[strips]\nspacing_m = 0.6\nshare = 1.0\n", 9, "strictly between 0 and 1"),
    ("[strips]\nspacing_m = 0.6\nshare = 0\n", 9, "strictly between 0 and 1"),
    ("[strips]\nspacing_m = 0.6\nshare = 1e-300\n", 9, "outside 0.01-0.99"),
    ("[strips]\nspacing_m = -0.6\n", 8, "at least 0"),
    ("[strips]\nspacing_m = 5.0\n", 8, "outside 0-2 m"),
    ("[strips]\nspacing_m = 'x'\n", 8, "finite number of metres"),
    ("[strips]\nshare = 0.4\n", 7, "needs spacing_m"),
    ("[strips]\nspacing_m = 0.6\nwidth = 1\n", 9, "unknown key"),
])
def test_strips_table_well_formed(tmp_path, table, line, part):
    at(refused(tmp_path, BASE + table, part, "strips"), line)


def test_keys_lines_and_all_problems_at_once(tmp_path):
    err = refused(tmp_path, BASE.replace("[10.0, 90.0]", "[10.0, 'a']") + "heads = 2\n",
                  "unknown key")
    assert [(p.line, p.field) for p in err.problems] == [(7, "heads"), (4, "damping")]
    err = refused(tmp_path, 'name = "x"\n', "missing")
    assert [p.field for p in err.problems] == ["masses", "stiffness", "damping"]
    at(refused(tmp_path, BASE.replace('"two masses"', '""'), "non-empty string"), 1, "name")
    at(refused(tmp_path, BASE.replace('"two masses"', '"' + "x" * 300 + '"'), "at most 200"), 1)


def test_syntax_errors_name_the_line(tmp_path):
    # tomllib: 'at end of document' without a line; int() past Python's digit limit
    at(refused(tmp_path, BASE + "aero_mass =", "not valid TOML"), 7)
    at(refused(tmp_path, BASE.replace("= 2\n", "= 2" + "0" * 5000 + "\n"), "4300 digits"), 6)
    at(refused(tmp_path, BASE.replace("120.0", "1" + "0" * 400), "finite number"), 5)
    at(refused(tmp_path, BASE.replace("[7.2, 15.0]", "[7.2, 15.0"), "not valid TOML"), 3)
    with pytest.raises(InputError, match="not a preset: en50318"):
        read_pantograph(tmp_path / "none.toml")


names = st.text(st.characters(exclude_categories=("Cs",)), min_size=1, max_size=30) \
    .filter(str.strip)
values = st.floats(0.01, 1000.0)


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(name=names, source=st.text(st.characters(exclude_categories=("Cs",)), max_size=30),
       masses=st.lists(values, min_size=1, max_size=4), data=st.data())
def test_every_valid_pantograph_round_trips(tmp_path_factory, name, source, masses, data):
    n = len(masses)
    kwargs = dict(stiffness=tuple(data.draw(st.lists(st.floats(0, 1e8), min_size=n,
                                                     max_size=n))),
                  damping=tuple(data.draw(st.lists(st.floats(0, 1e6), min_size=n,
                                                   max_size=n))),
                  static_force=data.draw(st.floats(0, 1000)),
                  static_force_mass=data.draw(st.integers(-n, n - 1)),
                  aero_mass=data.draw(st.integers(0, n - 1)), source=source)
    if data.draw(st.booleans()):
        kwargs["strips"] = {"spacing_m": data.draw(st.floats(0, 2)),
                            "share": data.draw(st.floats(0.01, 0.99))}
    p = Pantograph(name, tuple(masses), **kwargs)
    path = tmp_path_factory.mktemp("rt") / "p.toml"
    assert read_pantograph(write_pantograph(p, path)) == p


def test_out_of_range_pantograph_writes_a_file_that_says_so(tmp_path):
    p = read_pantograph("en50318").with_changes(static_force=1500.0)
    path = write_pantograph(p, tmp_path / "strong.toml")
    assert "allow_out_of_range = true" in path.read_text()
    assert read_pantograph(path) == p


def test_the_type_refuses_what_has_no_meaning():
    with pytest.raises(InputError, match="positive"):
        Pantograph("x", (float("inf"),), (1.0,), (0.0,))
    with pytest.raises(InputError, match="0-based index"):
        Pantograph("x", (1.0, 2.0), (1.0, 1.0), (0.0, 0.0), static_force_mass=2)
    with pytest.raises(InputError, match="0-based index"):
        Pantograph("x", (1.0,), (1.0,), (0.0,), aero_mass=True)
    assert Pantograph("x", (1.0, 2.0), (1.0, 1.0), (0.0, 0.0)).static_force_mass == 1


# ------------------------------------------------------------------ transfer function CSV
GOOD = ("frequency_hz,magnitude,phase_deg,real,imag\n1,1.414213562,45,1,1\n"
        "2,2.061552813,-165.96376,-2,-0.5\n3,5,0,5,0\n")


def csv_refused(tmp_path, text, *parts):
    return refused(tmp_path, text, *parts, name="m.csv", read=read_transfer_csv)


@pytest.mark.parametrize("text, line, part", [
    ("frequency_hz,magnitude,phase_deg\n1,0,0\n2,1,0\n3,1,0\n", 2, "above 0 N/m"),
    ("frequency_hz,real,imag\n1,1,0\n2,0,0\n3,1,0\n", 3, "a zero cannot be fitted"),
    ("frequency_hz,real,imag\n1,1,0\n2,1e300,0\n3,1,0\n", 3, "outside 1e-06-1e+13 N/m"),
])
def test_magnitudes_zero_or_absurd(tmp_path, text, line, part):
    at(csv_refused(tmp_path, text, part), line)


@pytest.mark.parametrize("rows, line, part", [
    ("1,1,0\n2,1,0\n2,1,0\n3,1,0\n", 4, "(2 Hz, line 3): frequencies must increase"),
    ("1,1,0\n3,1,0\n2,1,0\n", 4, "not above the previous frequency"),
    ("-1,1,0\n2,1,0\n3,1,0\n", 2, "positive"),
    ("0,1,0\n2,1,0\n3,1,0\n", 2, "within 0.001-10000 Hz"),
    ("1,1,0\n2,1,0\n1e6,1,0\n", 4, "within 0.001-10000 Hz"),
    ("1,nan,0\n2,1,0\n3,1,0\n", 2, "finite"),
    ("1,1,0\n2,1,-inf\n3,1,0\n", 3, "finite"),
])
def test_frequencies_increase_within_range_and_values_are_finite(tmp_path, rows, line, part):
    at(csv_refused(tmp_path, "frequency_hz,real,imag\n" + rows, part), line)


def test_too_few_points_and_empty(tmp_path):
    err = csv_refused(tmp_path, "frequency_hz,real,imag\n1,1,0\n2,1,0\n", "2 frequencies",
                      "at least 3")
    assert err.line is None  # about the whole file
    csv_refused(tmp_path, "# nothing\n\n", "empty file")


def test_phase_units(tmp_path, caplog):
    rad = tmp_path / "rad.csv"
    rad.write_text("frequency_hz,magnitude,phase_rad\n1,2,0.5\n2,2,-3.0\n3,1,1.5\n")
    deg = tmp_path / "deg.csv"
    deg.write_text(f"frequency_hz,magnitude,phase_deg\n1,2,{np.degrees(0.5)!r}\n"
                   f"2,2,{np.degrees(-3.0)!r}\n3,1,{np.degrees(1.5)!r}\n")
    np.testing.assert_allclose(read_transfer_csv(rad)[1], read_transfer_csv(deg)[1],
                               rtol=1e-14)
    at(csv_refused(tmp_path, "frequency_hz,magnitude,phase\n1,1,0\n", "'phase': not one of",
                   "phase_deg, phase_rad"), 1)
    csv_refused(tmp_path, "frequency_hz,magnitude,phase_deg,phase_rad\n1,1,0,0\n",
                "one phase column")
    at(csv_refused(tmp_path, "frequency_hz,magnitude,phase_deg\n1,1,0\n2,1,4000\n3,1,0\n",
                   "beyond +-3600 (deg)"), 3, "phase_deg")
    radians_as_degrees = tmp_path / "r.csv"
    radians_as_degrees.write_text("frequency_hz,magnitude,phase_deg\n" + "".join(
        f"{k},1,{p}\n" for k, p in enumerate([0.1, 3.0, -2.0, 1.0, 2.0], start=1)))
    with caplog.at_level(logging.WARNING, logger="catenary_io.pantograph"):
        read_transfer_csv(radians_as_degrees)
    assert "radians?" in caplog.text


def test_both_forms_must_agree(tmp_path):
    at(csv_refused(tmp_path, GOOD.replace("2,2.061552813", "2,2.5"), "disagree"), 3)
    f, h = read_transfer_csv(write_transfer_csv(tmp_path / "ours.csv", np.array([1.0, 2, 3]),
                                                np.array([1 + 1j, -2 - 0.5j, 5])))
    np.testing.assert_allclose(h, [1 + 1j, -2 - 0.5j, 5], rtol=1e-9)


@pytest.mark.parametrize("text, line, part", [
    (GOOD.replace("3,5,0", "3,5\x00,0"), 4, "not a number"),
    (GOOD.replace("3,5,0", "3,5" + "9" * 200_000 + ",0"), 4, "not CSV"),  # crashed: csv.Error
    (GOOD.replace("3,5,0,5,0", "3,5,0,5,0,"), 4, "6 fields: the header has 5"),
    ("frequency_hz,real,imag\n1,\u0661\u0662,0\n2,1,0\n3,1,0\n", 2, "not a number"),
    ("frequency_hz,real,imag\n1,1_0,0\n2,1,0\n3,1,0\n", 2, "not a number"),
    ("1,1,0\n2,1,0\n3,1,0\n", 1, "the first line that is not a comment is the header"),
    ("frequency_hz,real,imag,real\n1,1,0,1\n", 1, "appears 2 times"),
    ("frequency_hz,real,magnitude\n1,1,0\n", 1, "real and imag go together"),
    ("# made by hand\n\nfrequency_hz,real,imag\n1,1,0\n\n2,1,0\n2,1,0\n", 7, "increase"),
])
def test_malformed_lines_name_their_line(tmp_path, text, line, part):
    at(csv_refused(tmp_path, text, part), line)


def test_unreadable_csv_files(tmp_path):
    csv_refused(tmp_path, "", "empty file")
    for path, part in ((tmp_path / "none.csv", "not found"), (tmp_path, "is a folder")):
        with pytest.raises(InputError, match=part):
            read_transfer_csv(path)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"frequency_hz,real,imag\n1,1,0\n# caf\xe9\n")
    with pytest.raises(InputError, match="latin.csv:3: not UTF-8"):
        read_transfer_csv(latin)


# ------------------------------------------------------------------ the fit
F = np.geomspace(0.2, 20.0, 24)


def en50318_tf(f=F):
    return frequency_response(read_pantograph("en50318"), f).value


@pytest.mark.parametrize("kwargs, part", [
    (dict(n_masses=0), "an integer 1..10"), (dict(n_masses=True), "an integer 1..10"),
    (dict(n_masses=11), "an integer 1..10"),
    (dict(static_force=5000.0), "within 0-1000 N"),
    (dict(bounds=(2.0, 3.0)), "0 < low < 1 < high"),
    (dict(max_evaluations=0), "at least 1"), (dict(time_limit_s=float("nan")), "above 0"),
    (dict(initial=Pantograph("one", (7.0,), (1.0,), (1.0,))), "has 1 masses, not 2"),
])
def test_fit_options_are_checked(kwargs, part):
    kwargs = {"n_masses": 2, **kwargs}
    with pytest.raises(InputError, match=part) as err:
        fit(F, en50318_tf(), source="m.csv", **kwargs)
    assert "m.csv" in str(err.value)


def test_fit_data_are_checked():
    h = en50318_tf()
    for f, values, part in ((F[:3], h[:3], "needs at least 4"),
                            (F, np.where(F > 1, h, 0), "not zero"),
                            (F, np.where(F > 1, h, np.nan), "finite"),
                            (F, np.where(F > 1, h, 1e-300j), r"of magnitude 1e-06-1e\+13 N/m"),
                            (np.r_[F[:-1], F[0]], h, "each given once"),
                            (np.r_[F[:-1], 1e5], h, "within 0.001-10000 Hz"),
                            (F, h[:-1], "1-D arrays of one length")):
        with pytest.raises(InputError, match=part) as err:
            fit(f, values, 2, source="m.csv")
        assert "m.csv" in str(err.value)
    with pytest.raises(InputError, match="over the fit's budget of 10"):
        fit(F, h, 2, max_points=10)
    with pytest.raises(InputError, match="finite and above 0"):
        Contact("bilateral", float("inf"), 0.0)


def test_fit_stops_at_its_budget_and_says_where():
    with pytest.raises(ConvergenceError) as err:
        fit(F, en50318_tf() * (1 + 0.3j), 2, source="m.csv", max_evaluations=12)
    message = str(err.value)
    for part in ("m.csv", "12 of 12 evaluations", "at most 2 a start", "6 of 6 starts stopped",
                 "rms relative error", "max_evaluations"):
        assert part in message, message
    assert err.value.partial.n == 2
    with pytest.raises(ConvergenceError, match=r"s of 1e-06 s"):
        fit(F, en50318_tf(), 2, time_limit_s=1e-6)


def test_a_fit_that_once_ran_for_a_minute_ends_within_its_budget(tmp_path):
    """The fuzz case on which the former fit ran 69 s: the measurement cut after its 7th
    point, mid-number. Below 0.7 Hz the head mass is not determined and two of the six
    neutral starts crawl along a flat valley; each start now has its share of the budget,
    the other four converge."""
    path = tmp_path / "cut.csv"
    path.write_text(CUT)
    r = fit(*read_transfer_csv(path), 2, source=str(path))
    assert r.evaluations <= FIT_EVALUATIONS and r.relative_rms < 0.01
    assert "2 of 6 starts stopped unconverged" in r.stop, r.stop
    assert str(path) in r.pantograph.source


CUT = """frequency_hz,real,imag
0.2,-17.76149297,-111.6052524
0.24433547,-2.115622984,-137.0464495
0.29849911,21.30763514,-168.7164834
0.3646696,56.42765608,-208.5024253
0.44550859,109.2052709,-259.1645877
0.54426775,188.7888058,-324.9750311
0.66491959,309.4058009,-413.001"""


def test_fit_stays_within_what_the_reader_accepts(tmp_path):
    """A measurement the chain cannot match (a pure spring, |H| constant): the fitted
    masses stay inside the ranges, so the written file reads back."""
    r = fit(F, np.full(len(F), 3e4 + 0j), 2)
    back = read_pantograph(write_pantograph(r.pantograph, tmp_path / "fit.toml"))
    assert back == r.pantograph and range_problems(back) == []
    assert np.isnan(r.r_squared)  # all equal: R^2 undefined
