import math

import pytest

from catenary_io.errors import InputError
from catenary_io.tables import (
    FieldReader,
    Plausible,
    dump_tables,
    format_value,
    parse_tables,
    read_tables,
)


def test_parse_keeps_line_numbers_and_quotes():
    text = "# c\n[a]\nx,y\n1,\"p, q\"\n\n[b]\nk\nv\n"
    tables = parse_tables(text, "f.csv")
    assert tables["a"].rows[0].line == 4
    assert tables["a"].rows[0].values == {"x": "1", "y": "p, q"}
    assert tables["b"].rows[0].values == {"k": "v"}


def test_structural_errors_are_collected():
    text = "x,y\n[a]\nx,y\n1,2,3\n[a]\n"
    with pytest.raises(InputError) as err:
        parse_tables(text, "f.csv")
    lines = [p.line for p in err.value.problems]
    assert lines == [1, 4, 5]
    assert "f.csv:1" in str(err.value)


def test_dump_parse_round_trip():
    text = dump_tables([("t", ["a", "b"], [[1.5, "x"], [float("nan"), None]])], "hello")
    t = parse_tables(text)["t"]
    assert [r.values for r in t.rows] == [{"a": "1.5", "b": "x"}, {"a": "", "b": ""}]
    assert format_value(-0.0) == "0"
    assert format_value(0.1 + 0.2) == "0.3"


# the container's hardening (#22): what the survey fuzzing found in this layer

def test_line_ends_are_counted_as_an_editor_counts_them():
    lf = "[a]\nx,y\n1,2\n3,4\n"
    for text in (lf, lf.replace("\n", "\r\n"), lf.replace("\n", "\r")):
        rows = parse_tables(text, "f.csv")["a"].rows
        assert [(r.line, r.values) for r in rows] == [(3, {"x": "1", "y": "2"}),
                                                      (4, {"x": "3", "y": "4"})]
    # other Unicode line separators are characters of a field, not line ends
    rows = parse_tables("[a]\nx\np\u2028q\x85r\nlast\n", "f.csv")["a"].rows
    assert [(r.line, r.values["x"]) for r in rows] == [(3, "p\u2028q\x85r"), (4, "last")]


def test_byte_order_marks_are_ignored(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf\xef\xbb\xbf[a]\r\nx\r\n1\r\n")
    assert read_tables(path)["a"].rows[0].values == {"x": "1"}


def test_field_over_the_csv_limit_is_refused_at_its_line():
    with pytest.raises(InputError) as err:
        parse_tables("[a]\nx,y\n1,2\n3," + "9" * 200_000 + "\n", "f.csv")
    (problem,) = err.value.problems
    assert problem.line == 4
    assert "field larger than field limit (131072)" in problem.message
    assert "200002 characters" in problem.message


def test_a_million_column_header_is_refused_at_once():
    import time

    start = time.perf_counter()
    with pytest.raises(InputError) as err:
        parse_tables("[a]\n" + ",".join(f"c{i}" for i in range(1_000_000)) + "\n1\n", "f.csv")
    # the duplicate check was quadratic: hours for this header
    assert time.perf_counter() - start < 20
    assert err.value.problems[0].line == 2
    assert "names 1000000 columns, more than the 1000 a table may have" in str(err.value)


def test_duplicate_and_empty_column_names():
    with pytest.raises(InputError) as err:
        parse_tables("[a]\nx,,y,x\n", "f.csv")
    assert [p.message for p in err.value.problems] == [
        "empty column name at position 2 in the header of [a]",
        "column 'x' named twice in the header of [a]"]


@pytest.mark.parametrize(("data", "line", "part"), [
    (b"[a]\nx\n1\x002\n", 3, "binary file (a NUL byte at offset 7)"),
    (b"[a]\r\nx\r\n\xff\r\n", 3, "not UTF-8 text (byte 0xff at offset 8)"),
    (b"", 1, "no [table] found"),
    (b"# only a comment\n", 1, "no [table] found"),
])
def test_unreadable_content_names_the_line(tmp_path, data, line, part):
    path = tmp_path / "bad.csv"
    path.write_bytes(data)
    with pytest.raises(InputError) as err:
        read_tables(path)
    assert (err.value.file, err.value.line) == (str(path), line)
    assert part in str(err.value)


def test_unreadable_file_is_an_input_error(tmp_path):
    path = tmp_path / ("x" * 300 + ".csv")  # longer than a file name may be
    with pytest.raises(InputError, match="cannot be read"):
        read_tables(path)


def _number(value: str, **kwargs):
    problems = []
    table = parse_tables(f"[t]\nv\n{value}\n", "f.csv")["t"]
    reader = FieldReader("f.csv", table, problems, kwargs.pop("allow", frozenset()))
    return reader.number(table.rows[0], "v", **kwargs), [p.message for p in problems]


@pytest.mark.parametrize(("text", "part"), [
    ("1_000", "'1_000' is not a number"), ("\u0661\u0662", "is not a number"),
    ("0x10", "is not a number"), ("1,5", "is not a number"), ("nan", "is NaN"),
    ("-inf", "is infinite"), ("1" * 400, "is beyond the floating-point range"),
])
def test_numbers_are_plain_finite_decimals(text, part):
    value, problems = _number(f'"{text}"')
    assert math.isnan(value)
    assert len(problems) == 1 and part in problems[0]


def test_numbers_convert_to_si_and_overflow_is_refused():
    assert _number("2.5e3", scale=1e-3) == (2.5, [])
    assert _number("+.5") == (0.5, [])
    value, problems = _number("1e308", scale=1e3)
    assert math.isnan(value) and "too large (not finite in SI units)" in problems[0]


def test_plausible_range_its_override_and_a_hard_range():
    soft = Plausible(1.0, 10.0, "N", "a stated reason")
    value, problems = _number("20", scale=1e3, plausible=soft, quantity="pull")
    assert math.isnan(value)
    assert problems == ["20 (20000 N) is outside the plausible range 1 to 10 N (a stated "
                        "reason); to use it anyway, list 'pull' in allow_out_of_range in the "
                        "survey's [line] table"]
    assert _number("5", plausible=soft) == (5.0, [])
    assert _number("20", plausible=soft, quantity="pull", allow=frozenset({"pull"})) == (20.0, [])
    assert _number("20", plausible=soft, allow=frozenset({"all"})) == (20.0, [])
    hard = Plausible(-1.0, 1.0, "m", "a hard bound", expert=False)
    value, problems = _number("2", plausible=hard, allow=frozenset({"all"}))
    assert math.isnan(value) and problems == [
        "2 is outside the plausible range -1 to 1 m (a hard bound)"]
