"""Property tests of the design and project TOML readers (#22).

Mutations of valid files (tests/fuzz.py) must be refused with a CatenaryError naming
the file and the line, or give a result whose invariants hold. The design reader is run
along the whole CLI path (read_design -> generate -> build_model, as
``catenary info line.toml``) on a small 3-span design that writes every key, and to
the survey on the 2.2 km example file (preset-based, long span list, four sections: a
quarter of the cases, as each takes 0.3 s to generate); the project
reader on a project whose line and one pantograph are files beside it.
"""

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings

from catenary_io.design import generate
from catenary_io.design_file import read_design
from catenary_io.mesh import build_model
from catenary_io.pantograph import pantograph_text, read_pantograph
from catenary_io.presets import EXAMPLES as EXAMPLE_LINES
from catenary_io.presets import PRESETS
from converters.run import OUTPUTS, read_project
from converters.simulate import parse_pans
from tests.conftest import EXAMPLES
from tests.fuzz import CASES, FUZZ, byte_mutation, refused_or_valid, text_mutation

SMALL_DESIGN = """\
# a small 3-span line with every design key written
name = "small line"
description = "three spans, two sections, a stitch wire"
source = "test"
length_unit = "m"
force_unit = "kN"
spans = [50, 55.5, 48]
sections = [[0, 2], [1, 3]]
contact_wire = "AC-100-Cu"
contact_wire_tension = 10
messenger_wire = "BzII-50"
messenger_tension = 10
system_height = 1.6
contact_wire_height = 5.5
height_profile = [[0, 5.5], [60, 5.4], [153.5, 5.5]]
presag = 0.05
first_dropper = 4.5
droppers_per_span = 5
max_dropper_spacing = 12
dropper_conductor = "BzII-10"
dropper_stiffness = 100
dropper_top_clamp = "clamp-dropper-mw"
dropper_bottom_clamp = "clamp-dropper-cw"
stagger = 0.3
steady_arm = "steady-arm-generic"
support = "support-rigid"
overlap_lift = 0.2
overlap_offset = 0.2
element_length = 2.0
damping_ratio = 0.01

[stitch]
length = 14
conductor = "BzII-25"
tension = 2.5

[limits]
max_span = 150
max_spans = 100
"""
SMALL_LENGTH = 153.5  # m: the sum of its spans

PROJECT = """\
# a project on the small line: two pantographs (a preset and a file), two speeds
name = "small project"
line = "line.toml"
fmax = 20
pantographs = ["dsa380", "pan.toml@200"]
speeds = [200, 250]
interaction_range = [60, 120]
outputs = ["decks", "interaction", "report"]
"""
LAKA = (EXAMPLES / "laka_re200.toml").read_text()
SMALLER = settings(FUZZ, max_examples=max(CASES // 2, 1))
LAKA_CASES = settings(FUZZ, max_examples=max(CASES // 4, 1))


def read_line(path: Path):
    """The CLI's way from a design file to a model (catenary_io.formats._read_design)."""
    return build_model(generate(read_design(path)))


def assert_model_sound(model) -> None:
    assert np.all(np.isfinite(model.nodes.xyz))
    assert np.all(model.element_lengths() > 0)
    for w in model.wires:
        if w.role == "dropper":
            assert math.isnan(w.stiffness) or w.stiffness > 0, w
        else:
            assert math.isfinite(w.tension) and w.tension > 0, w
    ratio = model.meta.get("damping_ratio")
    assert ratio is None or 0 <= ratio < 1
    assert model.gravity[2] < 0 and not np.any(model.gravity[:2])


def check_design_case(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "line.toml"
    path.write_bytes(data)
    model = refused_or_valid(read_line, path, line=True)
    if model is not None:
        assert_model_sound(model)


@FUZZ
@given(text=text_mutation(SMALL_DESIGN))
def test_design_file_text_mutations(tmp_path, text):
    check_design_case(tmp_path, text.encode("utf-8"))


@SMALLER
@given(data=byte_mutation(SMALL_DESIGN.encode()))
def test_design_file_byte_mutations(tmp_path, data):
    check_design_case(tmp_path, data)


@LAKA_CASES
@given(text=text_mutation(LAKA))
def test_example_design_file_mutations(tmp_path, text):
    path = tmp_path / "laka.toml"
    path.write_bytes(text.encode("utf-8"))
    survey = refused_or_valid(lambda p: generate(read_design(p)), path, line=True)
    if survey is not None:
        assert np.all(np.isfinite([(q.x, q.y, q.z) for q in survey.points]))
        assert all(w.tension > 0 for w in survey.wires)
        assert all(math.isnan(d.stiffness) or d.stiffness > 0 for d in survey.droppers)


def check_project_case(tmp_path: Path, data: bytes) -> None:
    (tmp_path / "line.toml").write_text(SMALL_DESIGN)
    (tmp_path / "pan.toml").write_text(pantograph_text(read_pantograph("en50318")))
    path = tmp_path / "project.toml"
    path.write_bytes(data)
    settings_ = refused_or_valid(read_project, path, line=True)
    if settings_ is None:
        return
    assert 0 < settings_["fmax"] <= 100
    assert settings_["speeds"] and all(0 < v <= 600 for v in settings_["speeds"])
    assert len(parse_pans(settings_["pantographs"])) == len(settings_["pantographs"]) > 0
    line = settings_["line"]
    assert line in EXAMPLE_LINES or line in PRESETS or (tmp_path / line).is_file()
    rng = settings_["interaction_range"]
    if isinstance(rng, list):
        assert all(math.isfinite(v) for v in rng) and rng[0] < rng[1]
        if line == "line.toml":
            assert 0 <= rng[0] and rng[1] <= SMALL_LENGTH
    else:
        assert rng in (None, "overlap")
    assert set(settings_["outputs"]) <= set(OUTPUTS)


@FUZZ
@given(text=text_mutation(PROJECT))
def test_project_file_text_mutations(tmp_path, text):
    check_project_case(tmp_path, text.encode("utf-8"))


@SMALLER
@given(data=byte_mutation(PROJECT.encode()))
def test_project_file_byte_mutations(tmp_path, data):
    check_project_case(tmp_path, data)


def test_the_base_files_are_valid(tmp_path):
    """The mutations start from valid files (else every case would be a refusal)."""
    path = tmp_path / "line.toml"
    path.write_text(SMALL_DESIGN)
    model = read_line(path)
    assert_model_sound(model)
    assert {w.role for w in model.wires} == {"contact_wire", "messenger_wire", "stitch_wire",
                                             "dropper"}
    assert np.ptp(model.nodes.xyz[:, 0]) == SMALL_LENGTH and not model.is_planar
    check_project_case(tmp_path, PROJECT.encode())
    assert read_project(tmp_path / "project.toml")["interaction_range"] == [60.0, 120.0]
