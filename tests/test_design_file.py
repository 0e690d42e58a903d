"""Design and project TOML files: every defect class the property tests found (#22) is
refused with the file, the line and the field; bounds are stated and can be widened."""

import math
import re
import time

import pytest

from catenary_io.design import DesignLimits, LineDesign, check_design, generate
from catenary_io.design_file import read_design
from catenary_io.errors import InputError
from catenary_io.mesh import build_model
from catenary_io.presets import EXAMPLES, PRESETS
from converters.run import read_project
from tests.test_fuzz_toml import PROJECT, SMALL_DESIGN, check_project_case, read_line


def edited(key: str, value: str, text: str = SMALL_DESIGN) -> tuple[str, int]:
    """``text`` with ``key = value`` on the line of ``key``, and that line's number."""
    match = re.search(rf"(?m)^{re.escape(key)} = .*$", text)
    line = text.count("\n", 0, match.start()) + 1
    return text[:match.start()] + f"{key} = {value}" + text[match.end():], line


def refusal(tmp_path, text: str, name: str = "d.toml") -> InputError:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        read_line(path)
    return exc.value


def assert_refused(tmp_path, key: str, value: str, field: str | None = None,
                   match: str = "") -> InputError:
    text, line = edited(key, value)
    err = refusal(tmp_path, text)
    assert f"d.toml:{line}: field '{field or key}'" in str(err), str(err)
    assert re.search(match, str(err)), str(err)
    return err


def test_dropper_stiffness_must_be_positive(tmp_path):
    # 0 gave a line hung on nothing (first mode 0.40 Hz instead of 0.99 Hz), a negative
    # one PROD cards with negative areas; the survey reader refuses the same values
    for value in ("0", "-100", "nan", "1e12"):
        assert_refused(tmp_path, "dropper_stiffness", value, match="dropper_stiffness|finite")


def test_a_boolean_is_not_a_number(tmp_path):
    # `true` used to become a 1 N (here 1 kN) tension
    assert_refused(tmp_path, "contact_wire_tension", "true", match="expected a finite number")
    assert_refused(tmp_path, "droppers_per_span", "true", match="expected a whole number")


@pytest.mark.parametrize("key,value,match", [
    ("droppers_per_span", '"x"', "expected a whole number"),
    ("droppers_per_span", "9.0", "expected a whole number"),
    ("droppers_per_span", "-1", "outside 0"),
    ("droppers_per_span", "99999999999", "max_droppers_per_span"),
    ("sections", "[[0]]", r"\[first, last\]"),
    ("sections", "[[0, 2], [0, 3]]", "must start and end after"),
    ("sections", "[[0, 1], [2, 3]]", "without a wire"),
    ("sections", "[[1, 3]]", "cover the whole line"),
    ("sections", "[[0, 2], [1, 4]]", "not a support range"),
    ("presag", "nan", "expected a finite number"),
    ("presag", "1", "max_presag"),
    ("presag", "-0.05", "outside 0"),
    ("spans", "[50, inf]", "expected a finite number"),
    ("spans", "[50, 0, 48]", "span 2 of 3"),
    ("spans", "[]", "expected a list of span lengths"),
    ("spans", '"50,55y"', "is not a span"),
    ("stagger", "nan", "expected a finite number"),
    ("stagger", "-0.3", "max_stagger"),
    ("damping_ratio", "-1", "fraction of critical"),
    ("damping_ratio", "1", "fraction of critical"),
    ("element_length", "0", "min_element_length"),
    ("element_length", "1e-300", "min_element_length"),
    ("contact_wire_height", "0", "above the rail"),
    ("height_profile", "[[0, 5.5], [60, 5.4], [30, 5.5]]", "must increase"),
    ("height_profile", "[[0, 5.5], [60, -1]]", "above the rail"),
    ("height_profile", "[0, 5.5]", r"\[x, height\] pairs"),
    ("first_dropper", "24", "below half the shortest span"),
    ("first_dropper", "0.01", "min_gap"),
    ("max_dropper_spacing", "0", "min_gap"),
    ("system_height", "1e6", "max_system_height"),
    ("messenger_tension", "1e-300", "min_tension"),
    ("contact_wire", '"AC-999"', "unknown wire type"),
    ("dropper_bottom_clamp", '"clamp-dropper-\u00e9w"', "not a dropper_clamp or clamp"),
    ("steady_arm", '"support-rigid"', "not a steady_arm"),
    ("name", '""', "needs a name"),
    ("name", "1", "expected text"),
    ("force_unit", '"lb"', "unknown unit"),
])
def test_mistyped_or_out_of_range_values(tmp_path, key, value, match):
    assert_refused(tmp_path, key, value, match=match)


@pytest.mark.parametrize("key,value,field,match", [
    ("length", "[]", "stitch.length", "expected a finite number"),
    ("length", "0.5", "stitch.length", "min_gap"),
    ("length", "9", "stitch.length", "stitch end would come 0 m from a dropper"),
    ("tension", "10", "stitch.tension", "leaving the messenger"),
    ("conductor", '"BzII-26"', "stitch.conductor", "unknown wire type"),
])
def test_stitch_wire(tmp_path, key, value, field, match):
    stitch = SMALL_DESIGN.index("[stitch]")
    head, tail = SMALL_DESIGN[:stitch], SMALL_DESIGN[stitch:]
    text, line = edited(key, value, tail)
    err = refusal(tmp_path, head + text)
    line += head.count("\n")
    assert f"d.toml:{line}: field '{field}'" in str(err) and re.search(match, str(err)), err


def test_a_stitch_table_missing_a_key_is_refused_at_its_header(tmp_path):
    text = SMALL_DESIGN.replace("tension = 2.5\n", "")
    header = SMALL_DESIGN[:SMALL_DESIGN.index("[stitch]")].count("\n") + 1
    err = refusal(tmp_path, text)
    assert f"d.toml:{header}: field 'stitch.tension': missing key" in str(err)


def test_unknown_keys_and_gravity(tmp_path):
    # gravity is standard gravity on every design (generate); a design cannot change it
    text = SMALL_DESIGN.replace("source = ", "gravity = 0\nsource = ")
    err = refusal(tmp_path, text)
    assert "d.toml:4: field 'gravity': unknown key 'gravity'" in str(err)
    assert generate(PRESETS["en50318"]()).gravity > 0


def test_an_oversized_design_is_refused_before_it_is_generated(tmp_path):
    text = edited("spans", '"50x999"')[0]
    text, line = edited("element_length", "0.01", text)
    text = text.replace("max_spans = 100", "max_spans = 1000")
    text = edited("sections", "[[0, 999]]", text)[0]
    t0 = time.perf_counter()
    err = refusal(tmp_path, text)
    assert time.perf_counter() - t0 < 5
    assert f"d.toml:{line}: field 'element_length': the mesh would have about" in str(err)
    assert "over the budget of" in str(err) and "CATENARY_MAX_NODES" in str(err)


def test_huge_span_counts_are_refused_without_building_the_list(tmp_path):
    t0 = time.perf_counter()
    err = assert_refused(tmp_path, "spans", '"60x99999999999999"', match="max_spans")
    assert time.perf_counter() - t0 < 2 and "at most 100" in str(err)  # the file's limit


def test_limits_widen_a_bound(tmp_path):
    text = edited("stagger", "1.2")[0]
    err = refusal(tmp_path, text)
    assert "field 'stagger': 1.2 m is outside 0 to 1 m (max_stagger)" in str(err)
    path = tmp_path / "wide.toml"
    path.write_text(text.replace("[limits]\n", "[limits]\nmax_stagger = 1.5\n"))
    design = read_design(path)
    assert design.stagger == 1.2 and design.limits.max_stagger == 1.5
    assert abs(build_model(generate(design)).nodes.xyz[:, 1]).max() == pytest.approx(1.3)
    path.write_text(text.replace("[limits]\n", "[limits]\nmax_tensio = 150e3\n"))
    with pytest.raises(InputError, match=r"field 'limits.max_tensio': unknown limit"):
        read_design(path)
    path.write_text(text.replace("[limits]\n", "[limits]\nmax_tension = -1\n"))
    with pytest.raises(InputError, match=r"field 'limits.max_tension': expected a positive"):
        read_design(path)


def test_generation_problems_name_the_line_of_their_cause(tmp_path):
    err = assert_refused(tmp_path, "overlap_lift", "0.4", match="would be in compression")
    assert "check overlap_lift, presag, height_profile, contact_wire_tension" in str(err)
    assert_refused(tmp_path, "system_height", "0.2", match="mm long")


def test_a_preset_value_is_reported_where_the_file_leans_on_it(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('# over a preset\npreset = "en50318"\nname = "x"\n[limits]\n'
                    'max_tension = 15000\n')
    with pytest.raises(InputError) as exc:
        read_design(path)
    assert "p.toml:2: field 'contact_wire_tension': 20000 N is outside" in str(exc.value)
    path.write_text('preset = "re200"\nspans = [12, 12]\n')  # the preset's 18 m stitch wire
    with pytest.raises(InputError, match=r"p.toml:2: field 'stitch.length'"):
        read_design(path)
    path.write_text('preset = []\n')
    with pytest.raises(InputError, match=r"p.toml:1: field 'preset': unknown preset"):
        read_design(path)


def test_syntax_errors_at_the_end_of_the_file_name_the_last_line(tmp_path):
    err = refusal(tmp_path, SMALL_DESIGN + 'extra = "unterminated\n')
    assert f"d.toml:{SMALL_DESIGN.count(chr(10)) + 1}: not valid TOML" in str(err)
    err = refusal(tmp_path, SMALL_DESIGN + "n = 1" + "9" * 5000 + "\n")
    assert f"d.toml:{SMALL_DESIGN.count(chr(10)) + 1}: a number with over 4300" in str(err)


def test_section_layout_keys(tmp_path):
    text = SMALL_DESIGN.replace("sections = [[0, 2], [1, 3]]\n", "n_sections = 2\n"
                                "overlap_spans = 1\n")
    path = tmp_path / "n.toml"
    path.write_text(text)
    assert read_design(path).sections == ((0, 2), (1, 3))
    for bad, match in (("n_sections = 2", "give either sections or n_sections"),):
        err = refusal(tmp_path, SMALL_DESIGN.replace("name = ", f"{bad}\nname = "))
        assert "d.toml:2: field 'n_sections'" in str(err) and match in str(err)
    for value, match in (("0", "expected 1 to 3"), ("4", "expected 1 to 3"),
                         ('"2"', "whole number")):
        err = refusal(tmp_path, text.replace("n_sections = 2", f"n_sections = {value}"))
        assert re.search(r"d.toml:\d+: field 'n_sections'", str(err)) and match in str(err)


def test_string_spans_follow_the_length_unit(tmp_path):
    path = tmp_path / "mm.toml"
    text = edited("spans", '"50000,55500,48000"')[0]
    path.write_text(text.replace('length_unit = "m"', 'length_unit = "mm"')
                    .replace("element_length = 2.0", "element_length = 2000")
                    .replace("[[0, 5.5], [60, 5.4], [153.5, 5.5]]",
                             "[[0, 5500], [60000, 5400], [153500, 5500]]")
                    .replace("system_height = 1.6", "system_height = 1600")
                    .replace("contact_wire_height = 5.5", "contact_wire_height = 5500")
                    .replace("presag = 0.05", "presag = 50")
                    .replace("first_dropper = 4.5", "first_dropper = 4500")
                    .replace("max_dropper_spacing = 12", "max_dropper_spacing = 12000")
                    .replace("stagger = 0.3", "stagger = 300")
                    .replace("overlap_lift = 0.2", "overlap_lift = 200")
                    .replace("overlap_offset = 0.2", "overlap_offset = 200")
                    .replace("length = 14", "length = 14000")
                    .replace("dropper_stiffness = 100", "dropper_stiffness = 0.1"))
    metres = tmp_path / "m.toml"
    metres.write_text(SMALL_DESIGN)
    assert read_design(path) == read_design(metres)


def test_designs_made_in_python_are_checked_too():
    bad = PRESETS["en50318"]().with_changes(dropper_stiffness=-1.0, damping_ratio=math.inf)
    problems = check_design(bad)
    assert [p.field for p in problems] == ["damping_ratio"]  # a type problem stops there
    with pytest.raises(InputError, match=r"<design EN 50318.*field 'dropper_stiffness'"):
        generate(bad.with_changes(damping_ratio=0.01))
    with pytest.raises(InputError, match="field 'spans'"):
        generate(LineDesign("x", (), "AC-100-Cu", 1e4, "BzII-50", 1e4))


def test_a_value_changed_after_reading_is_not_blamed_on_its_line(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(SMALL_DESIGN)
    design = read_design(path).with_changes(stagger=-1.0)
    assert "stagger" not in design.origin.lines
    problems = check_design(design)
    assert problems[0].field == "stagger" and problems[0].line == design.origin.default_line


@pytest.mark.parametrize("name", sorted(PRESETS) + sorted(EXAMPLES))
def test_every_preset_and_example_is_inside_the_stated_bounds(name):
    design = (PRESETS | EXAMPLES)[name]()
    assert check_design(design) == [] and design.limits == DesignLimits()


# --- project files -----------------------------------------------------------------
def project_refusal(tmp_path, text: str) -> InputError:
    check_project_case(tmp_path, b"")  # the line and pantograph files beside it
    path = tmp_path / "project.toml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        read_project(path)
    return exc.value


@pytest.mark.parametrize("key,value,match", [
    ("speeds", "[]", "at least one speed"),
    ("speeds", "[200, nan]", "at most 600 km/h"),
    ("speeds", "[true]", "at most 600 km/h"),
    ("fmax", "0", "above 0 and at most 100 Hz"),
    ("fmax", "1e6", "at most 100 Hz"),
    ("fmax", '"30"', "above 0"),
    ("pantographs", '["dsa380", "nope.toml"]', "neither a preset"),
    ("pantographs", '["dsa380@x"]', "distance behind"),
    ("pantographs", "[]", "expected a list of pantograph"),
    ("line", '"nowhere.csv"', "neither an example or preset"),
    ("line", "5", "expected the name"),
    ("line", '"' + "a" * 300 + '"', "neither an example or preset"),  # too long a name
    ("pantographs", '["' + "b" * 300 + '"]', "neither a preset"),
    ("line", '"pan.toml"', r"pan.toml:3: field 'masses': unknown key"),  # read as a design
    ("interaction_range", "[60, 1000]", r"inside the line, 0 to 153.5 m"),
    ("interaction_range", "[120, 60]", "start < end"),
    ("interaction_range", "[60, inf]", "start < end"),
    ("outputs", '["everything"]', "outputs must be a list"),
])
def test_project_values(tmp_path, key, value, match):
    text, line = edited(key, value, PROJECT)
    err = project_refusal(tmp_path, text)
    assert re.search(match, str(err)), str(err)
    if key != "line" or value != '"pan.toml"':
        assert f"project.toml:{line}: field '{key}'" in str(err), str(err)


def test_a_line_file_in_the_project_is_read_up_front(tmp_path):
    # its problems name its own file and line; a pantograph file's name the project's
    text, line = edited("presag", "nan")
    (tmp_path / "bad.toml").write_text(text)
    err = project_refusal(tmp_path, edited("line", '"bad.toml"', PROJECT)[0])
    assert f"bad.toml:{line}: field 'presag'" in str(err)
    (tmp_path / "badpan.toml").write_text("masses = [1, -1]\n")
    text, line = edited("pantographs", '["badpan.toml"]', PROJECT)
    err = project_refusal(tmp_path, text)
    assert f"project.toml:{line}: field 'pantographs': pantograph 'badpan.toml'" in str(err)


def test_project_errors_without_a_key_name_a_line(tmp_path):
    err = project_refusal(tmp_path, PROJECT.replace('line = "line.toml"\n', ""))
    assert "project.toml:2: field 'line': missing key" in str(err)
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'name = "caf\xe9"\nline = "en50318"\n')
    with pytest.raises(InputError, match=r"latin1.toml:1: not UTF-8"):
        read_project(path)


def test_pantograph_files_are_found_beside_the_project(tmp_path, monkeypatch):
    check_project_case(tmp_path, PROJECT.encode())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    settings = read_project(tmp_path / "project.toml")
    assert settings["pantographs"] == ["dsa380", f"{(tmp_path / 'pan.toml').resolve()}@200"]
    from converters.simulate import parse_pans

    assert [p.behind for p in parse_pans(settings["pantographs"])] == [0.0, 200.0]
