"""The command line: --version, info, design, run."""

import json
import re

import pytest
from click.testing import CliRunner

from catenary_io import __version__
from catenary_io.presets import PRESETS
from converters.cli import cli
from tests.conftest import EXAMPLES, ROOT

EXAMPLE_FILES = ["one_span.csv", "single_section.survey.csv", "laka_re200.survey.csv",
                 "laka_re200.toml"]


def invoke(*args):
    return CliRunner().invoke(cli, list(args), catch_exceptions=False)


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0 and __version__ in result.output


@pytest.mark.parametrize("source", sorted(PRESETS) + [str(EXAMPLES / f) for f in EXAMPLE_FILES])
def test_info_prints_summary_for_presets_and_examples(source):
    result = invoke("info", source)
    assert result.exit_code == 0
    assert re.search(r"mesh\s+\d+ nodes, \d+ elements, \d+ DOF", result.output)
    data = json.loads(invoke("info", source, "--json").output)
    assert data["dof"] == data["nodes"] * data["dof_per_node"]
    assert data["mass_kg"] > 0


def test_design_writes_a_loadable_survey(tmp_path):
    out = tmp_path / "line.csv"
    result = invoke("design", "re250", "-o", str(out), "--spans", "60x4,55", "--sections", "2",
                    "--overlap-spans", "2", "--stagger", "0")
    assert result.exit_code == 0, result.output
    data = json.loads(invoke("info", str(out), "--json").output)
    assert data["spans"]["count"] == 5 and len(data["sections"]) == 2
    # sections (0, 4) and (2, 5): spans 3 and 4 (60 m each) are shared
    assert data["planar"] and data["overlaps"][0]["length_m"] == pytest.approx(120.0)


def test_design_file_equals_python_preset(tmp_path):
    out = tmp_path / "laka.csv"
    assert invoke("design", str(EXAMPLES / "laka_re200.toml"), "-o", str(out)).exit_code == 0
    assert out.read_text() == (EXAMPLES / "laka_re200.survey.csv").read_text()


def test_run_default_project(default_run):
    for name in ("line.survey.csv", "model.json", "elevation.png", "sections.png", "run.json",
                 "solver/results.op2", "solver/results.h5", "solver/results.vtu",
                 "solver/results.xdmf", "solver/mode_shapes.png", "body/line_body.h5",
                 "decks/sol106.bdf", "interaction/contact_200kmh.h5",
                 "interaction/contact_200kmh.png", "en50318/en50318_250kmh.h5",
                 "en50318/en50318.txt", "report.html"):
        assert (default_run / name).stat().st_size > 0, name
    assert json.loads((default_run / "model.json").read_text())["overlaps"]
    manifest = json.loads((default_run / "run.json").read_text())
    assert [s["name"] for s in manifest["stages"]] == [
        "model", "drawings", "solver", "reduction", "decks", "interaction", "en50318", "report"]
    assert all(s["status"] == "done" for s in manifest["stages"])
    # the default interaction runs across the first overlap: both contact wires touched
    from catenary_io.interaction_file import read_interaction

    run = read_interaction(default_run / "interaction" / "contact_200kmh.h5").result
    assert run.pans[0].contacts.max() == 2
    assert not list(default_run.rglob("*.part"))


def test_user_errors_exit_non_zero_with_one_line(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "p.toml"
    bad.write_text('line = "nowhere.csv"\n')
    for args in (["info", "no-such-preset"], ["design", "en50319", "-o", "x.csv"],
                 ["-q", "run", str(bad), "-o", str(tmp_path / "o")],
                 ["info", str(ROOT / "README.md")]):
        proc = subprocess.run([sys.executable, "-m", "converters.cli", *args], text=True,
                              capture_output=True, cwd=tmp_path)
        assert proc.returncode == 1, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_failed_stage_keeps_earlier_outputs(tmp_path, monkeypatch):
    """A stage that fails stops the run with a clear message; earlier outputs stay."""
    import converters.solve
    from catenary_io.errors import SolverError
    from converters.run import StageFailed, run_project

    def fails(*args, **kwargs):
        raise SolverError("no convergence (forced by the test)")

    # a valid project (a bad fmax is refused before any stage runs: test_design_file);
    # the solver stage fails as a non-converging solve would
    monkeypatch.setattr(converters.solve, "solve_line", fails)
    project = tmp_path / "p.toml"
    project.write_text('line = "en50318"\n')
    with pytest.raises(StageFailed, match="stage 'solver' failed"):
        run_project(project, tmp_path / "out")
    assert (tmp_path / "out" / "model.json").stat().st_size > 0
    assert (tmp_path / "out" / "elevation.png").stat().st_size > 0
    manifest = json.loads((tmp_path / "out" / "run.json").read_text())
    assert [s["status"] for s in manifest["stages"]] == ["done", "done", "failed"]
    assert not list((tmp_path / "out").rglob("*.part"))


def test_project_chooses_its_outputs(tmp_path):
    from catenary_io.errors import InputError
    from converters.run import read_project, run_project

    project = tmp_path / "p.toml"
    project.write_text('line = "single-section"\nfmax = 2\noutputs = ["decks", "report"]\n')
    result = run_project(project, tmp_path / "out")
    assert [s.name for s in result.stages] == ["model", "drawings", "solver", "decks", "report"]
    assert (tmp_path / "out" / "report.html").stat().st_size > 0
    assert not (tmp_path / "out" / "body").exists()
    project.write_text('line = "single-section"\noutputs = ["everything"]\n')
    with pytest.raises(InputError, match="outputs"):
        read_project(project)
