"""TOML inputs' located errors: the line a key is written on, against files written by hand."""

import pytest

from catenary_io.errors import InputError
from catenary_io.toml_file import parse_toml, read_toml

TEXT = '''# a design
preset = "re200"
spans = [
  50,
  60, # a comment with [ and =
]
name = """two
= lines"""
[stitch]
length = 18
"quoted key" = 1
a.b = 2
[[pantograph]]
masses = [1, 2]
[[pantograph]]
masses = [3]
'''


def test_each_key_gets_the_line_it_is_written_on():
    f = parse_toml(TEXT, "d.toml")
    assert f.line("preset") == 2
    assert f.line("spans") == 3
    assert f.line("name") == 7
    assert f.line("stitch") == 9
    assert f.line("stitch", "length") == 10
    assert f.line("stitch", "quoted key") == 11
    assert f.line("stitch", "a", "b") == 12
    assert f.line("pantograph", 1, "masses") == 16
    assert f.line("stitch", "missing") == 9  # falls back to its table's header
    assert str(f.problem("must be positive", "stitch", "length")) == \
        "d.toml:10: field 'stitch.length': must be positive"


def test_syntax_error_names_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("a = 1\nb = \n")
    with pytest.raises(InputError) as exc:
        read_toml(path)
    assert exc.value.line == 2 and str(path) in str(exc.value)


def test_unreadable_files_are_refused_with_their_name(tmp_path):
    raw = tmp_path / "latin1.toml"
    raw.write_bytes(b'a = 1\nname = "caf\xe9"\n')
    with pytest.raises(InputError, match=r"latin1.toml:2: not UTF-8"):
        read_toml(raw)
    with pytest.raises(InputError, match="is a folder"):
        read_toml(tmp_path)
    with pytest.raises(InputError, match="project file not found"):
        read_toml(tmp_path / "none.toml", "project file")
    bom = tmp_path / "bom.toml"
    bom.write_bytes("\ufeffa = 1\n".encode())
    assert read_toml(bom).data == {"a": 1}


def test_what_tomllib_lets_escape_is_located():
    from catenary_io.toml_file import finite_number

    with pytest.raises(InputError) as exc:  # tomllib raises a bare ValueError for this
        parse_toml("a = 1\nb = 1" + "9" * 5000 + "\n", "big.toml")
    assert exc.value.line == 2
    with pytest.raises(InputError) as exc:  # "at end of document": the last line
        parse_toml('a = 1\nb = "x', "open.toml")
    assert exc.value.line == 2
    assert not finite_number(10**400) and not finite_number(True) and finite_number(2)


def test_lines_are_counted_as_tomllib_counts_them():
    f = parse_toml('a = "x\x85y"\nb = "\u2028"\nc = 3\n', "ff.toml")
    assert f.line("c") == 3
