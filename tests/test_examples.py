"""Every script in ``examples/`` runs as a user runs it (a subprocess, at its small size),
and what it prints or writes holds physics checked here independently: the EN 50318
reference catenary's published values, the pantograph's static force, pyNastran reading
the deck. The example data files load through ``catenary info`` (after scikit-fem's
``tests/test_examples.py``, which runs its documentation's examples)."""

from __future__ import annotations

import csv
import json
import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import EXAMPLES, ROOT, run_cli

# EN 50318:2002 Annex A, as published: the reference catenary and the 250 km/h ranges
SPAN = 60.0  # [m]
CONTACT_WIRE = (20e3, 1.35)  # tension [N], mass [kg/m]
MESSENGER = (16e3, 1.07)
STATIC_FORCE = 120.0  # [N] the reference pantograph's static uplift force
RANGES_250 = {"mean": (110, 120), "std": (26, 31), "stat_max": (190, 210),
              "stat_min": (20, 40), "max": (175, 210), "min": (50, 75),
              "uplift_mm": (48, 55), "loss_percent": (0, 0)}
# the scripts and how each runs small; a new example needs its line here
SMALL = {"quickstart.py": ["--small"], "en50318_sensitivity.py": ["--small"],
         "make_examples.py": [], "exudyn_pantograph.py": ["--small"]}


def run_example(name: str, *args: str, cwd: Path) -> str:
    """``python examples/NAME ARGS`` in ``cwd``; its standard output."""
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, text=True,
                          capture_output=True, timeout=900)
    assert proc.returncode == 0, f"{name} failed:\n{proc.stderr[-3000:]}"
    return proc.stdout


def test_every_example_script_is_run_by_this_file():
    scripts = {p.name for p in EXAMPLES.glob("*.py")}
    assert scripts <= set(SMALL), \
        f"{sorted(scripts - set(SMALL))}: add its small-size arguments to SMALL and a test"


@pytest.fixture(scope="module")
def quickstart(tmp_path_factory):
    out = tmp_path_factory.mktemp("quickstart")
    return run_example("quickstart.py", *SMALL["quickstart.py"], str(out), cwd=out), out


def _number(text: str, label: str) -> float:
    m = re.search(rf"^{re.escape(label)}\s+(-?[\d.]+)", text, flags=re.M)
    assert m, f"no '{label}' line in:\n{text}"
    return float(m.group(1))


def test_readme_quick_start_is_the_quickstart_script():
    """The README's Python quick start shows examples/quickstart.py below its docstring."""
    import ast

    text = (EXAMPLES / "quickstart.py").read_text()
    code = "".join(text.splitlines(True)[ast.parse(text).body[0].end_lineno:]).lstrip("\n")
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    quick = [b for b in blocks if "from solvers.formfinding import form_find" in b]
    if not quick:
        pytest.skip("README.md has no Python quick start block yet")
    assert quick == [code]


def test_quickstart_modes_are_positive_ascending_and_below_a_strings(quickstart):
    """The prestressed line's first modes, in Hz: positive and ascending, and below the
    one-span string of both wires' tension and mass with fixed ends (Rayleigh: holding
    the wires at every support and moving them together only raises frequencies), and
    above half of it (the messenger is held at every support: no half-wave of the lowest
    modes spans more than about two spans)."""
    text, _ = quickstart
    f = np.array(re.search(r"first modes \[Hz\]: (.*)", text).group(1).split(), float)
    string = math.sqrt((CONTACT_WIRE[0] + MESSENGER[0]) / (CONTACT_WIRE[1] + MESSENGER[1])) \
        / (2 * SPAN)  # 1.016 Hz
    assert len(f) == 5 and np.all(f > 0) and np.all(np.diff(f) >= 0)
    assert 0.5 * string < f[0] < string


def test_quickstart_deck_is_read_by_pynastran_with_the_models_mass(quickstart):
    from pyNastran.bdf.bdf import read_bdf
    from pyNastran.bdf.mesh_utils.mass_properties import mass_properties

    text, out = quickstart
    deck = read_bdf(str(out / "line.bdf"), debug=None)
    nodes, elements, mass = map(float, re.search(
        r"model: (\d+) nodes, (\d+) elements, (\d+) kg", text).groups())
    assert deck.sol == 106
    assert len(deck.nodes) >= nodes
    assert deck.card_count["CBEAM"] + deck.card_count["CROD"] == elements
    assert mass_properties(deck)[0] == pytest.approx(mass, abs=0.5)
    # at least both wires' distributed mass over the 4 spans of --small
    assert mass > 4 * SPAN * (CONTACT_WIRE[1] + MESSENGER[1])


def test_quickstart_contact_force_averages_the_static_force(quickstart):
    """Over whole spans the pantograph's mean acceleration vanishes, so the mean contact
    force is its static force (less the frame spring's share as the wire lifts: a few
    per cent); a unilateral contact never pulls."""
    text, _ = quickstart
    mean = _number(text, "mean contact force Fm")
    std = _number(text, "standard deviation")
    assert mean == pytest.approx(STATIC_FORCE, rel=0.05)
    assert std > 0 and _number(text, "actual min") >= 0
    assert _number(text, "statistical max Fm + 3 sigma") == pytest.approx(mean + 3 * std,
                                                                          abs=0.3)
    assert _number(text, "actual max") > mean > _number(text, "actual min")


def test_en50318_sensitivity_small(tmp_path):
    """Eight cases at 250 km/h: each averages the static force, its table is consistent
    (Fm + 3 sigma) and its 'inside' count is the published ranges' recount."""
    text = run_example("en50318_sensitivity.py", *SMALL["en50318_sensitivity.py"], cwd=tmp_path)
    head, *rows = text.strip().splitlines()
    keys = head.split()[2:-1]
    assert keys == list(RANGES_250)
    assert len(rows) == 8
    for row in rows:
        m = re.fullmatch(r"(.+?)\s+(250)\s+(.+)\s+(\d)/8", row)
        assert m, row
        st = dict(zip(keys, map(float, m.group(3).split()), strict=True))
        assert st["mean"] == pytest.approx(STATIC_FORCE, rel=0.05), row
        assert st["stat_max"] == pytest.approx(st["mean"] + 3 * st["std"], abs=0.3), row
        assert st["std"] > 0 and st["min"] >= 0, row
        inside = sum(lo - 0.05 <= st[k] <= hi + 0.05 for k, (lo, hi) in RANGES_250.items())
        assert int(m.group(4)) == inside, row


def test_exudyn_pantograph_small(tmp_path):
    """The pantograph on the line's body in Exudyn (its own time integration of the same
    body) against our engine on the body and on the full line: each averages the static
    force, Exudyn follows our body run closely and the body the full line within a few
    per cent."""
    if not (EXAMPLES / "exudyn_pantograph.py").exists():
        pytest.skip("examples/exudyn_pantograph.py is not in this checkout")
    pytest.importorskip("exudyn")
    text = run_example("exudyn_pantograph.py", *SMALL["exudyn_pantograph.py"], cwd=tmp_path)
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.split()[:2] == ["engine", "km/h"])
    keys = lines[head].split()[2:]
    runs = {}
    for line in lines[head + 1:]:
        name, speed, *values = line.split()
        runs[name] = dict(zip(keys[:5], map(float, values[:5]), strict=True))
    assert keys[:5] == ["mean", "std", "max", "min", "uplift_mm"]
    assert sorted(runs) == ["body", "exudyn", "full"]
    full = runs["full"]
    for name, st in runs.items():
        assert st["mean"] == pytest.approx(STATIC_FORCE, rel=0.05), name
        assert st["max"] > st["mean"] > st["min"] >= 0, name
        assert st == pytest.approx(full, rel=0.05), name
    assert runs["exudyn"] == pytest.approx(runs["body"], rel=0.005)


def test_make_examples_writes_the_committed_surveys(tmp_path):
    text = run_example("make_examples.py", str(tmp_path), cwd=tmp_path)
    written = sorted(Path(p).name for p in re.findall(r"wrote (.+)", text))
    assert written == ["laka_re200.survey.csv", "single_section.survey.csv"]
    for name in written:
        assert (tmp_path / name).read_text() == (EXAMPLES / name).read_text(), name


def _tables(path: Path) -> dict[str, list[dict]]:
    """A survey file's named CSV tables, read with the csv module (not the toolkit)."""
    out, name, lines = {}, None, []
    for line in [*path.read_text().splitlines(), "[end]"]:
        if re.fullmatch(r"\[\w+\]", line.strip()):
            if name:
                out[name] = list(csv.DictReader(lines))
            name, lines = line.strip()[1:-1], []
        elif line.strip() and not line.lstrip().startswith("#"):
            lines.append(line)
    return out


def _laka_spans() -> list[float]:
    design = tomllib.loads((EXAMPLES / "laka_re200.toml").read_text())
    spans = []
    for part in design["spans"].split(","):
        length, _, times = part.partition("x")
        spans += [float(length)] * int(times or 1)
    return spans


def _info(path: Path) -> dict:
    proc = run_cli(["info", str(path), "--json"])
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


DATA = sorted(p.name for p in EXAMPLES.iterdir() if p.suffix in (".csv", ".toml"))


@pytest.mark.parametrize("name", DATA)
def test_catenary_info_reads_the_example_data(name):
    """Length and droppers as the survey's own tables give them (read with csv), the
    La-Ka design's spans and section ends from its spans list, and each contact wire's
    mass per metre that of its conductor in the library file."""
    path = EXAMPLES / name
    info = _info(path)
    if name == "laka_re200.toml" or name == "laka_re200.survey.csv":
        spans = _laka_spans()
        support = np.concatenate([[0.0], np.cumsum(spans)])
        bounds = tomllib.loads((EXAMPLES / "laka_re200.toml").read_text())["sections"]
        assert info["spans"]["count"] == len(spans) == 36
        assert info["length_m"] == pytest.approx(sum(spans))
        np.testing.assert_allclose([(s["start_m"], s["end_m"]) for s in info["sections"]],
                                   [(support[a], support[b]) for a, b in bounds], atol=1e-6)
    if path.suffix == ".csv":
        tables = _tables(path)
        x = [float(p["x"]) for p in tables["points"]]
        assert info["length_m"] == pytest.approx(max(x) - min(x))
        assert info["droppers"] == len(tables["droppers"])
    if name == "single_section.survey.csv":
        assert info["spans"] == {"count": 5, "min_m": 65.0, "max_m": 65.0, "mean_m": 65.0}
    library = {r["name"]: float(r["mass_kg_per_m"]) for r in _tables(
        ROOT / "catenary_io" / "data" / "library.csv")["conductors"]}
    conductors = {w["conductor"] for w in info["wires"] if w["role"] == "contact_wire"}
    cw = info["elements_by_role"]["contact_wire"]
    if len(conductors) == 1:
        assert cw["mass_kg"] / cw["length_m"] == pytest.approx(library[conductors.pop()])
