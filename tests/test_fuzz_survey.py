"""The survey reader path the CLI uses (``read_model`` on a ``.csv``: tables -> survey ->
library -> mesh) under generated damage (#22).

Property tests: the shared text and byte mutations (``tests/fuzz.py``, 1000 derandomised
cases each) of two valid surveys, the Re200 single-section example and a small line with
an inline conductor and component library. Every case must be refused with a
``CatenaryError`` naming the file and the line, or give a model whose invariants hold:
finite coordinates inside the stated bound, a node at every survey point, elements of
positive length, wire tensions above 0 and within the stated range, positive finite
masses and conductor properties, and a node count within the mesh budget.

Then one regression test per defect the mutations found before the readers checked
for it, with the exact file, line, field and message part.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from catenary_io.errors import InputError, ModelError
from catenary_io.formats import read_model
from catenary_io.library import CONDUCTOR_RANGES
from catenary_io.mesh import DEFAULT_MAX_NODES, JOINT_TOLERANCE, build_model
from catenary_io.survey import COORDINATE, RANGES, read_survey, write_survey
from tests.conftest import EXAMPLES
from tests.fuzz import FUZZ, byte_mutation, refused_or_valid, text_mutation
from tests.test_malformed_survey import BASE, assert_refused_at, mutate

# a small line whose conductors, steady arm and support come from inline library tables
INLINE_LIBRARY = """[line]
key,value
name,inline library
length_unit,m
force_unit,kN
[conductors]
name,kind,material,area_mm2,mass_kg_per_m,E_GPa,alpha_1e-6_per_K,EI_Nm2,source
CW-X,contact_wire,CuAg,107,0.95,120,17,110,test entry
MW-X,messenger,Bz II,50,0.45,100,17,19,test entry
[components]
name,kind,mass_kg,kx_N_per_m,ky_N_per_m,kz_N_per_m,source
arm-X,steady_arm,1.2,0,inf,0,test entry
support-X,support,0,0,inf,50000,test entry
[wires]
wire,section,role,conductor,tension
CW,S1,contact_wire,CW-X,12
MW,S1,messenger_wire,MW-X,10
[points]
wire,x,z,role,joint,component,mass
CW,0,5.5,anchor,,,
CW,10,5.5,dropper,D1b,,
CW,15,5.5,steady_arm,,arm-X,
CW,20,5.5,dropper,D2b,,0.3
CW,30,5.5,tension,,,
MW,0,6.7,anchor,,,
MW,10,6.4,dropper,D1t,,
MW,15,6.35,support,,support-X,
MW,20,6.4,dropper,D2t,,
MW,30,6.7,tension,,,
[droppers]
dropper,top,bottom,conductor,stiffness,top_mass
D1,D1t,D1b,BzII-10,,
D2,D2t,D2b,BzII-10,100000,0.2
"""
SEEDS = [(EXAMPLES / "single_section.survey.csv").read_text(), INLINE_LIBRARY]


def assert_invariants(model) -> None:
    """What every model read from a survey must satisfy, however odd the file."""
    xyz = model.nodes.xyz
    assert np.isfinite(xyz).all() and np.abs(xyz).max() <= COORDINATE.hi
    assert 0 < len(model.nodes) <= DEFAULT_MAX_NODES
    assert (model.element_lengths() > 0).all()
    at_points = xyz[model.nodes.index(model.points.node)]
    assert np.abs(at_points - model.points.xyz).max() <= JOINT_TOLERANCE
    tensions = [w.tension for w in model.wires if w.role != "dropper"]
    assert all(0 < t <= RANGES["tension"].hi for t in tensions), tensions
    mass = model.masses.mass
    assert np.isfinite(mass).all() and (mass > 0).all() and (mass <= RANGES["mass"].hi).all()
    for c in model.conductors.values():
        assert c.area in CONDUCTOR_RANGES["area_mm2"] and c.area > 0, c
        assert c.mass_per_length > 0 and c.youngs_modulus > 0, c
    assert -model.gravity[2] in RANGES["gravity"]


def test_seeds_are_valid(tmp_path):
    for i, text in enumerate(SEEDS):
        path = tmp_path / f"seed{i}.survey.csv"
        path.write_text(text)
        assert_invariants(read_model(path))


@FUZZ
@given(text=st.sampled_from(SEEDS).flatmap(text_mutation))
def test_mutated_survey_text_is_refused_at_a_line_or_valid(tmp_path, text):
    path = tmp_path / "mutated.survey.csv"
    path.write_text(text, encoding="utf-8")
    model = refused_or_valid(read_model, path, line=True)
    if model is not None:
        assert_invariants(model)


@FUZZ
@given(data=st.sampled_from([s.encode() for s in SEEDS]).flatmap(byte_mutation))
def test_mutated_survey_bytes_are_refused_at_a_line_or_valid(tmp_path, data):
    path = tmp_path / "mutated.survey.csv"
    path.write_bytes(data)
    model = refused_or_valid(read_model, path, line=True)
    if model is not None:
        assert_invariants(model)


# Defects the mutations found. BASE (tests/test_malformed_survey.py): line 8 is the
# contact wire, 11 the [points] header, 13-15 contact-wire points, 18 a messenger
# point, 23 dropper D2.
# name: (replacements {line: text}, expected line, field, message parts)
FOUND = {
    # OverflowError in the mesher before
    "coordinate 1e300": ({14: "CW,1e300,5.5,dropper,D2b"}, 14, "[points] x",
                         ["1e300 is outside the plausible range -1e+07 to 1e+07 m"]),
    # MemoryError / a hang in the mesher before. 3000 km at 0.5 m: contact wire
    # 19 + 19 + (3e6 - 20) / 0.5 - 1 interior nodes, messenger 20 + 19 + 20, 8 at points
    "mesh over budget": ({15: "CW,3000000,5.5,tension,"}, 15, "[points] x",
                         ["would have 6000064 nodes, over the budget of 1000000",
                          "between lines 14 and 15", "CATENARY_MAX_NODES"]),
    # accepted before
    "tension 1e300": ({8: "CW,S1,contact_wire,AC-100-Cu,1e300"}, 8, "[wires] tension",
                      ["1e300 (1e+303 N) is outside the plausible range 0 to 100000 N",
                       "list 'tension' in allow_out_of_range"]),
    "tension beyond float in kN": ({8: "CW,S1,contact_wire,AC-100-Cu,1e308"}, 8,
                                   "[wires] tension", ["too large"]),
    "point mass 2 t": ({11: "wire,x,z,role,joint,mass", 13: "CW,10,5.5,dropper,D1b,2000"}, 13,
                       "[points] mass", ["outside the plausible range 0 to 1000 kg"]),
    "gravity x10": ({5: "force_unit,kN\ngravity,98.1"}, 6, "[line] value",
                    ["9.7 to 9.9 m/s^2", "list 'gravity'"]),
    "damping ratio 5": ({5: "force_unit,kN\ndamping_ratio,5"}, 6, "[line] value",
                        ["outside the plausible range 0 to 0.2 ("]),
    "unknown override": ({5: "force_unit,kN\nallow_out_of_range,tensoin"}, 6, "[line] value",
                         ["unknown quantity 'tensoin' in allow_out_of_range"]),
    "digits beyond float": ({13: "CW," + "1" * 400 + ",5.5,dropper,D1b"}, 13, "[points] x",
                            ["(400 characters)", "beyond the floating-point range"]),
    "underscore number": ({13: "CW,1_0,5.5,dropper,D1b"}, 13, "[points] x",
                          ["'1_0' is not a number"]),
    "non-ASCII digits": ({13: "CW,\u0661\u0660,5.5,dropper,D1b"}, 13, "[points] x",
                         ["is not a number"]),
    # zero-length element refused without file or line by the model check before
    "dropper shorter than 1 mm": ({14: "CW,20,6.3995,dropper,D2b"}, 23, "[droppers] top",
                                  ["dropper 'D2' is shorter than 1 mm",
                                   "top at line 18, bottom at line 14"]),
    "dropper named as a wire": ({23: "CW,D2t,D2b,BzII-10"}, 23, "[droppers] dropper",
                                ["has the name of a wire (line 8)"]),
    "missing library file": ({5: "force_unit,kN\nlibrary,nothere.csv"}, 6, "[line] value",
                             ["nothere.csv': file not found"]),
}


@pytest.mark.parametrize("case", sorted(FOUND))
def test_found_defect_is_refused_at_its_line(tmp_path, case):
    replacements, line, field, parts = FOUND[case]
    assert_refused_at(tmp_path, mutate(replacements), line, field, parts)


def test_coordinates_have_no_override(tmp_path):
    path = tmp_path / "bad.survey.csv"
    path.write_text(mutate({5: "force_unit,kN\nallow_out_of_range,all",
                            14: "CW,-2e7,5.5,dropper,D2b"}))
    with pytest.raises(InputError, match=r"bad.survey.csv:15: field '\[points\] x'") as err:
        read_model(path)
    assert "allow_out_of_range" not in str(err.value)


def test_override_admits_the_value_and_survives_a_round_trip(tmp_path):
    path = tmp_path / "strong.survey.csv"
    path.write_text(mutate({5: "force_unit,kN\nallow_out_of_range,tension mass",
                            8: "CW,S1,contact_wire,AC-100-Cu,150"}))
    model = read_model(path)
    assert model.wires[0].tension == 150e3
    again = read_survey(write_survey(read_survey(path), tmp_path / "again.survey.csv"))
    assert again.wires[0].tension == 150e3
    assert again.meta["allow_out_of_range"] == "mass tension"


def test_inline_library_value_out_of_range_and_its_override(tmp_path):
    text = INLINE_LIBRARY.replace("CW-X,contact_wire,CuAg,107,", "CW-X,contact_wire,CuAg,5000,")
    path = tmp_path / "lib.survey.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_model(path)
    first = err.value.problems[0]
    assert (first.line, first.field) == (8, "[conductors] area_mm2")
    assert "5000 (0.005 m^2) is outside the plausible range 1e-06 to 0.001 m^2" in first.message
    path.write_text(text.replace("force_unit,kN", "force_unit,kN\nallow_out_of_range,area_mm2"))
    assert read_model(path).conductors["CW-X"].area == pytest.approx(5e-3)


def test_error_inside_a_user_library_names_that_file_and_the_survey_line(tmp_path):
    (tmp_path / "mine.csv").write_text(
        "[conductors]\n"
        "name,kind,material,area_mm2,mass_kg_per_m,E_GPa,alpha_1e-6_per_K,EI_Nm2,source\n"
        "CW-X,contact_wire,CuAg,107,-1,120,17,110,test entry\n")
    path = tmp_path / "uses.survey.csv"
    path.write_text(mutate({5: "force_unit,kN\nlibrary,mine.csv"}))
    with pytest.raises(InputError) as err:
        read_model(path)
    first = err.value.problems[0]
    assert (first.file, first.line) == (str(tmp_path / "mine.csv"), 3)
    assert first.field == "[conductors] mass_kg_per_m"
    assert first.entity == f"library named at {path}:6"


def test_part_held_by_nothing_is_placed_at_its_survey_line(tmp_path):
    # two stitch wires sharing both end joints only with each other: a loose loop the
    # survey checks let through and the model's connectivity check refuses
    text = mutate({9: "MW,S1,messenger_wire,BzII-50,10\nY1,S1,stitch_wire,BzII-25,2.8\n"
                      "Y2,S1,stitch_wire,BzII-25,2.8",
                   19: "MW,30,6.7,tension,\nY1,100,7,stitch_end,J1\nY1,110,7,stitch_end,J2\n"
                       "Y2,100,7,stitch_end,J1\nY2,110,7,stitch_end,J2"})
    path = tmp_path / "loop.survey.csv"
    path.write_text(text)
    with pytest.raises(ModelError) as err:
        read_model(path)
    first = err.value.problems[0]
    assert first.file == str(path)
    assert first.line == text.splitlines().index("Y1,100,7,stitch_end,J1") + 1
    assert "not connected to any support" in first.message


@pytest.mark.parametrize("source", ["examples/laka_re200.survey.csv",
                                    "examples/single_section.survey.csv", "en50318", "re200"])
def test_budget_counts_exactly_the_nodes_the_mesh_gets(source):
    from catenary_io.design import generate
    from catenary_io.presets import PRESETS

    survey = (read_survey(EXAMPLES.parent / source) if source.endswith(".csv")
              else generate(PRESETS[source]()))
    n = len(build_model(survey).nodes)  # the default budget lets every real line through
    assert len(build_model(survey, max_nodes=n).nodes) == n
    with pytest.raises(InputError, match=f"would have {n} nodes, over the budget of {n - 1}"):
        build_model(survey, max_nodes=n - 1)


def test_budget_from_the_environment(tmp_path, monkeypatch):
    path = tmp_path / "base.survey.csv"
    path.write_text(BASE)
    # contact wire 3 x 19 interior nodes, messenger 20 + 19 + 20 (its first and last
    # segments are 10.0045 m: 21 elements), 8 nodes at points
    assert len(read_model(path).nodes) == 124
    monkeypatch.setenv("CATENARY_MAX_NODES", "123")
    with pytest.raises(InputError) as err:
        read_model(path)
    first = err.value.problems[0]
    assert (first.file, first.line, first.field) == (str(path), 17, "[points] x")
    assert "would have 124 nodes, over the budget of 123 (wire 'MW' alone needs 59" in \
        first.message
    monkeypatch.setenv("CATENARY_MAX_NODES", "124")
    assert len(read_model(path).nodes) == 124
    monkeypatch.setenv("CATENARY_MAX_NODES", "lots")
    with pytest.raises(InputError, match="CATENARY_MAX_NODES='lots' is not a positive whole"):
        read_model(path)


@pytest.mark.parametrize(("replacements", "where", "part"), [
    ({15: "CW,3000000,5.5,tension,"}, "bad.survey.csv:15:", "CATENARY_MAX_NODES"),
    ({13: "CW,10,5.5,dropper,D1b" + "9" * 200_000}, "bad.survey.csv:13:",
     "field larger than field limit"),
])
def test_cli_prints_one_line_for_a_found_defect(tmp_path, replacements, where, part):
    from tests.conftest import run_cli

    path = tmp_path / "bad.survey.csv"
    path.write_text(mutate(replacements))
    proc = run_cli(["info", str(path)])
    assert proc.returncode == 1 and proc.stdout == ""
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith("error: ") and where in line and part in line
