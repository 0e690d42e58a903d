"""The Nastran deck reader under generated damage (#22): small decks of our writer (a
SOL 106 deck with its comments, a SOL 103 deck without them, as Nastran reads it) and
a Nastran deck of pyNastran's tests (../shared),
mutated as text (:func:`tests.fuzz.text_mutation`: numbers replaced by NaN, inf, -1, 0,
1e300 or text, lines deleted, duplicated or swapped, truncation, ...) and as bytes
(:func:`tests.fuzz.byte_mutation`). ``read_deck`` must refuse a damaged deck with a
CatenaryError naming the file and the line, or return a model whose invariants hold:
finite coordinates, positive finite E, areas, densities and lengths, finite
non-negative tensions, finite loads and settings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from catenary_io.bdf_read import read_deck
from catenary_io.errors import InputError
from tests.conftest import EXAMPLES, shared_file
from tests.fuzz import FUZZ, byte_mutation, refused_or_valid, text_mutation


def build_decks(out) -> list[str]:
    """The one-span example at 6 m elements (31 grids, 34 elements) as a SOL 106 deck and
    as a comment-free linear SOL 103 deck."""
    from catenary_io.bdf import write_deck
    from catenary_io.mesh import build_model
    from catenary_io.survey import read_survey

    survey = read_survey(EXAMPLES / "one_span.csv")
    model = build_model(dataclasses.replace(survey, element_length=6.0))
    sol106 = write_deck(model, out / "sol106.bdf", "sol106").read_text()
    linear = write_deck(model, out / "linear.bdf", "linear").read_text()
    plain = "".join(ln for ln in linear.splitlines(True) if not ln.startswith("$"))
    return [sol106, plain]


class Decks(list):
    """The starting decks; a short repr, as hypothesis prints a failing case's arguments."""

    def __repr__(self) -> str:
        return f"Decks({len(self)} decks)"


@pytest.fixture(scope="module")
def decks(tmp_path_factory):
    """Ours (SOL 106, SOL 103 without comments), and a Nastran deck of pyNastran's tests (a
    10-element CBEAM, SOL 103) where ../shared is present."""
    out = Decks(build_decks(tmp_path_factory.mktemp("decks")))
    try:
        deck = shared_file("data", "nastran", "beam_modes", "beam_modes.dat")
    except pytest.skip.Exception:
        return out
    block = (deck.parent / "cbar_cbeam.blk").read_text()  # its INCLUDE, inline
    out.append(deck.read_text().replace("INCLUDE 'cbar_cbeam.blk'\n", block))
    return out


def positive(name: str, value) -> None:
    value = np.asarray(value, dtype=float)
    assert np.all(np.isfinite(value)) and np.all(value > 0), f"{name} = {value}"


def check_deck(deck) -> None:
    """What every model read from a deck must satisfy."""
    m = deck.model
    assert len(m.nodes) >= 2 and len(m.elements) >= 1
    assert np.all(np.isfinite(m.nodes.xyz)), "coordinates"
    positive("element lengths", m.element_lengths())
    positive("unstressed lengths", m.unstressed_length)
    for c in m.conductors.values():
        for attr in ("area", "mass_per_length", "youngs_modulus"):
            positive(f"{c.name} {attr}", getattr(c, attr))
        assert math.isfinite(c.bending_stiffness) and c.bending_stiffness >= 0, c
        assert math.isfinite(c.thermal_expansion), c
    for w in m.wires:
        assert math.isfinite(w.tension) and w.tension >= 0, w
        if w.role == "dropper":
            positive(f"{w.name} stiffness", w.stiffness)
    assert np.all(np.isfinite(m.forces.vector)) and np.all(np.isfinite(m.gravity))
    assert np.all(np.isfinite(m.springs.stiffness)) and np.all(m.springs.stiffness >= 0)
    assert np.all(np.isfinite(m.springs.offset))
    assert np.all(np.isfinite(m.masses.mass)) and np.all(m.masses.mass >= 0)
    nl = deck.settings.nlparm
    assert isinstance(nl["ninc"], int) and nl["ninc"] >= 1, nl
    assert isinstance(nl["maxiter"], int) and nl["maxiter"] != 0, nl
    for key in ("epsu", "epsp", "epsw"):
        positive(f"NLPARM {key}", nl[key])
    if deck.settings.eigrl is not None:  # QRG EIGRL: V1 < V2, ND > 0
        v1, v2, nd = deck.settings.eigrl
        assert math.isfinite(v1), deck.settings.eigrl
        assert v2 is None or (math.isfinite(v2) and v2 > v1), deck.settings.eigrl
        assert nd is None or (isinstance(nd, int) and nd >= 1), deck.settings.eigrl


def refused_with_line_or_valid(path) -> None:
    """A refusal names the file and its line; a reading passes :func:`check_deck`."""
    deck = refused_or_valid(read_deck, path, line=True)
    if deck is not None:
        check_deck(deck)


@FUZZ
@given(data=st.data())
def test_damaged_decks_are_refused_by_line_or_read_consistently(decks, tmp_path, data):
    text = data.draw(st.sampled_from(decks))
    raw = data.draw(st.one_of(text_mutation(text).map(
        lambda t: t.encode("utf-8", "surrogatepass")), byte_mutation(text.encode())))
    path = tmp_path / "mutated.bdf"
    path.write_bytes(raw)
    refused_with_line_or_valid(path)


def test_valid_decks_pass_the_invariants(decks, tmp_path):
    for k, text in enumerate(decks):
        path = tmp_path / f"deck{k}.bdf"
        path.write_text(text)
        check_deck(read_deck(path))


# ------------------------------------------------------------------ the defects found
def _edit(tmp_path, text: str, old: str, new: str, name: str = "edited.bdf"):
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


def _line_of(path, start: str, nth: int = 0) -> int:
    hits = [k for k, ln in enumerate(path.read_text().splitlines(), 1) if ln.startswith(start)]
    return hits[nth]


def _refused_at(path, line: int, *words):
    with pytest.raises(InputError) as err:
        read_deck(path)
    e = err.value
    assert e.file == str(path) and e.line == line, str(e)
    for w in words:
        assert w in str(e), str(e)
    return e


def test_include_without_a_name_or_file(decks, tmp_path):
    """Both crashed (IsADirectoryError, OSError) before."""
    path = _edit(tmp_path, decks[0], "$PARAMS\n", "INCLUDE\n")
    _refused_at(path, _line_of(path, "INCLUDE"), "INCLUDE names no file")
    path = _edit(tmp_path, decks[0], "$PARAMS\n", "INCLUDE 'nowhere.bdf'\n", "inc.bdf")
    _refused_at(path, _line_of(path, "INCLUDE"), "nowhere.bdf", "cannot be read")


def test_numbers_that_are_not_finite_or_out_of_range(decks, tmp_path):
    """pyNastran reads 'inf', 'nan' and 1.E+400 as numbers: E = inf was accepted before,
    NaN coordinates failed in the model check without file or line."""
    mat1 = "MAT1*                  1   120000000000."
    path = _edit(tmp_path, decks[0], mat1, mat1.replace("120000000000.", "         inf"))
    _refused_at(path, _line_of(path, "MAT1*"), "inf is not a finite number", "MAT1 field 3")
    path = _edit(tmp_path, decks[0], mat1, mat1.replace("120000000000.", "     1.E+400"))
    _refused_at(path, _line_of(path, "MAT1*"), "not a finite number")
    path = _edit(tmp_path, decks[0], mat1, mat1.replace("120000000000.", "         -2."))
    _refused_at(path, _line_of(path, "MAT1*"), "E = -2 Pa must be positive", "MAT1 E")
    grid = "GRID*                  3                9.16666666666667"
    path = _edit(tmp_path, decks[0], grid, grid.replace("9.16666666666667", "             nan"))
    _refused_at(path, _line_of(path, "GRID*                  3"), "nan is not a finite")
    area = "PBEAM*                 2               1           .0001"
    path = _edit(tmp_path, decks[0], area, area.replace(".0001", "   0."))
    _refused_at(path, _line_of(path, "PBEAM*                 2"), "area 0 m^2")


def test_overflowing_products_are_refused_at_their_card(decks, tmp_path):
    """Finite fields whose product is not: a FORCE of 1e300 N scaled by LOAD 1e300."""
    force = "FORCE*                10              15                          10000."
    text = decks[0].replace(force, force.replace("10000.", " 1e300"))
    path = _edit(tmp_path, text, "LOAD*                100              1.",
                 "LOAD*                100           1e300")
    _refused_at(path, _line_of(path, "FORCE*                10              15"),
                "is not finite")


def test_damaged_text_is_refused_at_its_line(decks, tmp_path):
    """Non-UTF-8 bytes (a UnicodeDecodeError with a byte offset before), a deck cut short,
    a duplicate grid, a zero orientation vector (a RuntimeError naming no card) and a
    selection of a missing set: each at its line."""
    raw = decks[0].encode()
    at = raw.index(b"GRID*                  7")
    path = tmp_path / "latin.bdf"
    path.write_bytes(raw[:at + 30] + b"\xe9" + raw[at + 31:])
    _refused_at(path, decks[0][:at].count("\n") + 1, "byte 0xe9 at column 31")
    path = tmp_path / "short.bdf"
    path.write_text(decks[0][:decks[0].index("CBEAM*")])
    _refused_at(path, len(path.read_text().splitlines()), "no GRID on a CBEAM")
    path = _edit(tmp_path, decks[0], "GRID*                  2", "GRID*                  1")
    _refused_at(path, _line_of(path, "GRID*                  1", nth=1), "nid=1")
    cbeam = "CBEAM*                 5               2               5               6\n"
    path = _edit(tmp_path, decks[0], cbeam + "*                     0.              1.",
                 cbeam + "*                     0.              0.")
    _refused_at(path, _line_of(path, "CBEAM*                 5"), "G0 vector")
    path = _edit(tmp_path, decks[0], "LOAD = 100", "LOAD = 101")
    _refused_at(path, _line_of(path, "    LOAD = 101"), "LOAD = 101, which is not in")
    path = _edit(tmp_path, decks[0], "LOAD = 100", "LOAD = -inf")  # not the bulk LOAD card
    _refused_at(path, _line_of(path, "    LOAD = -inf"), "'-INF' is not an integer")
    grid3 = "GRID*                  3                9.16666666666667"
    path = _edit(tmp_path, decks[0], grid3, grid3.replace("9.16666666666667", " " * 14 + "5."))
    _refused_at(path, _line_of(path, "CBEAM*                 2"), "element 2", "length 0 m")


def test_settings_outside_nastrans_ranges(decks, tmp_path):
    eigrl = "EIGRL*                 2              0.                              50"
    path = _edit(tmp_path, decks[1], eigrl, "EIGRL*                 2             10."
                 "              5.              50", "eigrl.bdf")
    _refused_at(path, _line_of(path, "EIGRL"), "V1 < V2")
    nlparm = "NLPARM*                1              24"
    path = _edit(tmp_path, decks[0], nlparm, nlparm.replace("24", "-3"), "nl.bdf")
    with pytest.raises(InputError) as err:  # pyNastran's own check or ours: at the card
        read_deck(path)
    assert err.value.line == _line_of(path, "NLPARM*"), str(err.value)


def test_damaged_case_control_is_refused_at_its_line(decks, tmp_path):
    """A set id that is not a number (a ValueError in our reader before), a repeated
    SUBCASE and a missing CEND (pyNastran's errors name no line)."""
    path = _edit(tmp_path, decks[1], "SPC = 1", "SPC = nan")
    _refused_at(path, _line_of(path, "    SPC = nan"), "is not a set id")
    path = _edit(tmp_path, decks[1], "SUBCASE 1\n", "SUBCASE 1\nSUBCASE 1\n", "sub.bdf")
    _refused_at(path, _line_of(path, "SUBCASE 1", nth=1), "already exists")
    path = _edit(tmp_path, decks[1], "CEND\n", "", "cend.bdf")
    _refused_at(path, _line_of(path, "BEGIN BULK"), "no CEND")
