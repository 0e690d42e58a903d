"""Malformed survey files: each gives one clear error naming file, line and field, and the
CLI prints one line and exits non-zero."""

import subprocess
import sys

import pytest

from catenary_io.errors import InputError
from catenary_io.mesh import build_model
from catenary_io.survey import read_survey

BASE = """[line]
key,value
name,base
length_unit,m
force_unit,kN
[wires]
wire,section,role,conductor,tension
CW,S1,contact_wire,AC-100-Cu,10
MW,S1,messenger_wire,BzII-50,10
[points]
wire,x,z,role,joint
CW,0,5.5,anchor,
CW,10,5.5,dropper,D1b
CW,20,5.5,dropper,D2b
CW,30,5.5,tension,
MW,0,6.7,anchor,
MW,10,6.4,dropper,D1t
MW,20,6.4,dropper,D2t
MW,30,6.7,tension,
[droppers]
dropper,top,bottom,conductor
D1,D1t,D1b,BzII-10
D2,D2t,D2b,BzII-10
"""

# name: (replacements {line: text or None to delete}, expected line, field part, message part)
CASES = {
    "missing column": ({7: "wire,section,role,conductor", 8: "CW,S1,contact_wire,AC-100-Cu",
                        9: "MW,S1,messenger_wire,BzII-50"}, 7, "[wires] tension",
                       "missing column 'tension'"),
    "non-numeric": ({13: "CW,ten,5.5,dropper,D1b"}, 13, "[points] x", "'ten' is not a number"),
    "nan": ({14: "CW,20,nan,dropper,D2b"}, 14, "[points] z", "NaN"),
    "infinite": ({14: "CW,20,inf,dropper,D2b"}, 14, "[points] z", "infinite"),
    "duplicated point": ({14: "CW,10,5.5,dropper,D2b"}, 14, "[points] x", "duplicated point"),
    "dropper missing an end": ({23: "D2,D2t,D9b,BzII-10"}, 23, "[droppers] bottom",
                               "dropper missing an end"),
    "unknown wire type": ({9: "MW,S1,messenger_wire,BzII-55,10"}, 9, "[wires] conductor",
                          "unknown wire type 'BzII-55'"),
    "negative tension": ({8: "CW,S1,contact_wire,AC-100-Cu,-10"}, 8, "[wires] tension",
                         "must not be negative"),
    "zero tension": ({8: "CW,S1,contact_wire,AC-100-Cu,0"}, 8, "[wires] tension",
                     "needs a positive tension"),
    "section without anchors": ({12: "CW,0,5.5,tension,"}, 12, "[points] role",
                                "section 'S1': wire 'CW' has no anchor"),
    "unknown role": ({13: "CW,10,5.5,hanger,D1b"}, 13, "[points] role", "'hanger' is not one of"),
    "unknown wire role": ({8: "CW,S1,trolley,AC-100-Cu,10"}, 8, "[wires] role",
                          "'trolley' is not one of"),
    "unknown table": ({20: "[hangers]"}, 20, None, "unknown table [hangers]"),
    "unknown unit": ({4: "length_unit,ft"}, 4, "[line] value", "unknown length unit 'ft'"),
    "unknown line key": ({3: "nmae,base"}, 3, "[line] key", "unknown key 'nmae'"),
    "single point wire": ({16: None, 17: None, 18: None, 22: None, 23: None}, 9, "[wires] wire",
                          "wire 'MW' has 1 point(s)"),
    "undefined wire": ({16: "MX,0,6.7,anchor,"}, 16, "[points] wire",
                       "wire 'MX' is not defined"),
    "duplicate wire": ({9: "CW,S1,messenger_wire,BzII-50,10"}, 9, "[wires] wire",
                       "defined twice"),
    "joint mismatch": ({17: "MW,10,6.4,dropper,D1b"}, 17, "[points] joint",
                       "joint 'D1b' is 900.0 mm away"),
    "decreasing x": ({14: "CW,8,5.5,dropper,D2b"}, 14, "[points] x", "increasing x"),
    "dropper upside down": ({18: "MW,20,5.4,dropper,D2t"}, 23, "[droppers] top",
                            "is not above bottom"),
    "dropper point without dropper": ({23: None}, 14, "[points] joint",
                                      "not used by any dropper"),
    "too many fields": ({15: "CW,30,5.5,tension,,extra"}, 15, None, "6 fields but the header"),
    "unknown component": ({11: "wire,x,z,role,joint,component",
                           13: "CW,10,5.5,dropper,D1b,clamp-gold"}, 13, "[points] component",
                          "unknown component 'clamp-gold'"),
    "anchor mid-wire": ({13: "CW,10,5.5,anchor,D1b"}, 13, "[points] role",
                        "only allowed at the first or last point"),
    "bad inline conductor": ({20: "[conductors]\nname,kind,material,area_mm2,mass_kg_per_m,E_GPa,"
                              "alpha_1e-6_per_K,EI_Nm2\nX,cw,Cu,-1,1,1,1,1\n[droppers]"}, 22,
                             "[conductors] area_mm2", "must be positive"),
}


def mutate(replacements: dict) -> str:
    lines = BASE.splitlines()
    for number, text in replacements.items():
        lines[number - 1] = text
    return "\n".join(line for line in lines if line is not None) + "\n"


def load(path):
    return build_model(read_survey(path))


def test_base_file_is_valid(tmp_path):
    path = tmp_path / "base.csv"
    path.write_text(BASE)
    model = load(path)
    assert len(model.wires) == 4


def assert_refused_at(tmp_path, text: str, line: int, field: str | None, parts: list[str]):
    """Reading ``text`` (as bad.csv) fails first at ``line`` and ``field`` (None: any),
    with every one of ``parts`` in the message; returns that first problem."""
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load(path)
    first = err.value.problems[0]
    assert (first.file, first.line) == (str(path), line), str(err.value)
    if field:
        assert first.field == field, str(err.value)
    for part in parts:
        assert part in first.message, str(err.value)
    return first


@pytest.mark.parametrize("case", sorted(CASES))
def test_malformed_survey_names_file_line_field(tmp_path, case):
    replacements, line, field, message = CASES[case]
    assert_refused_at(tmp_path, mutate(replacements), line, field, [message])


def test_empty_and_binary_files(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("# nothing here\n")
    with pytest.raises(InputError, match="no \\[table\\] found"):
        load(empty)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\x00\x01\x02")
    with pytest.raises(InputError, match="binary file"):
        load(binary)


@pytest.mark.parametrize("case", ["nan", "dropper missing an end", "unknown wire type",
                                  "section without anchors"])
def test_cli_prints_one_line_and_exits_non_zero(tmp_path, case):
    path = tmp_path / "bad.csv"
    path.write_text(mutate(CASES[case][0]))
    proc = subprocess.run([sys.executable, "-m", "converters.cli", "info", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 1
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert f"bad.csv:{CASES[case][1]}" in lines[0]
    assert "Traceback" not in proc.stderr
