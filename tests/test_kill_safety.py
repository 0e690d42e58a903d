"""Killing the main job during a stage leaves the earlier outputs complete and no
half-written file at a result's name; a ``solve`` killed while it writes leaves hidden
temporaries that the next ``solve`` into the folder removes; a writer that stops and a
reader that refuses its input leave nothing."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from xml.etree import ElementTree

import pytest

from catenary_io.errors import InputError
from tests.conftest import EXAMPLES, ROOT, run_cli

PROJECT = """name = "kill test"
line = "single-section"
fmax = 3
speeds = [160]
outputs = ["body", "decks", "interaction", "report"]
"""


def _valid(path):
    """A complete file of its kind (parses), by suffix."""
    data = path.read_bytes()
    if path.suffix == ".png":
        return data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82")
    if path.suffix == ".json":
        json.loads(data)
        return True
    if path.suffix == ".h5":
        import h5py

        with h5py.File(path, "r") as f:
            return len(f.keys()) > 0
    if path.suffix == ".op2":
        from catenary_io.op2 import read_op2

        read_op2(path)
        return True
    return len(data) > 0


def _run_until(tmp_path, stage):
    project = tmp_path / "p.toml"
    project.write_text(PROJECT)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "converters.cli", "-q", "run", str(project),
                             "-o", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while time.time() < deadline:
        try:
            stages = json.loads((out / "run.json").read_text())["stages"]
        except (FileNotFoundError, json.JSONDecodeError):
            stages = []
        if stages and stages[-1]["name"] == stage and stages[-1]["status"] == "running":
            return proc, out
        if proc.poll() is not None:
            pytest.fail(f"the run ended before stage {stage}: {proc.stderr.read()[-500:]}")
        time.sleep(0.02)
    proc.kill()
    pytest.fail(f"stage {stage} never started")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["TERM", "KILL"])
@pytest.mark.parametrize("stage", ["solver", "reduction", "interaction"])
def test_kill_during_a_stage(tmp_path, stage, sig):
    proc, out = _run_until(tmp_path, stage)
    time.sleep(0.2 if stage != "reduction" else 0.0)
    os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    manifest = json.loads((out / "run.json").read_text())
    done = [s for s in manifest["stages"] if s["status"] == "done"]
    assert [s["name"] for s in done][:2] == ["model", "drawings"]
    for st in done:
        for f in st["outputs"]:
            assert _valid(out.parent / f if not os.path.isabs(f) else type(out)(f)), f
    # every file at a result's name is complete; only hidden .part files may be partial,
    # and on SIGTERM the writer removes even those
    for path in out.rglob("*"):
        partial = any(part.endswith(".part") for part in path.relative_to(out).parts)
        if path.is_file() and not partial:
            assert _valid(path), path
    if sig == signal.SIGTERM:
        assert not list(out.rglob("*.part"))
        assert manifest["stages"][-1]["status"] == "interrupted"


# ------------------------------------------------- solve: a kill mid-write, then a rerun
SOLVE = ["solve", str(EXAMPLES / "single_section.survey.csv"), "--modes", "0,20"]


def _temporaries(folder):
    return [p for p in folder.rglob("*") if any(part.endswith(".part")
                                                for part in p.relative_to(folder).parts)]


def _killed_mid_write(out, tries=8):
    """Start ``catenary solve`` and SIGKILL it the moment a temporary appears in ``out``
    (a writer is between its first byte and its rename); the temporaries it left."""
    for _ in range(tries):
        proc = subprocess.Popen([sys.executable, "-m", "converters.cli", "-q", *SOLVE,
                                 "-o", str(out)], cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
        while proc.poll() is None:
            with contextlib.suppress(FileNotFoundError):
                if any(e.name.endswith(".part") for e in os.scandir(out)):
                    os.kill(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=60)
                    return _temporaries(out)
            time.sleep(0.001)
        assert proc.returncode == 0, proc.stderr.read()[-500:]
    pytest.fail(f"no solve caught writing in {tries} tries")


def test_solve_after_a_kill_cleans_the_killed_temporaries(tmp_path):
    from catenary_io.op2 import read_op2
    from catenary_io.results_file import read_results

    out = tmp_path / "out"
    left = _killed_mid_write(out)
    assert left, "the kill left no temporary: nothing tested"
    res = run_cli([*SOLVE, "-o", str(out), "--json"])
    assert res.returncode == 0, res.stderr
    assert not _temporaries(out), _temporaries(out)
    # the rerun's outputs are whole, by the consumers' readers
    n_modes = json.loads(res.stdout)["modes"]
    assert n_modes > 0
    assert [len(m) for m in read_op2(out / "results.op2").modes.values()] == [n_modes]
    assert len(read_results(out / "results.h5").modes) == n_modes
    for name in ("results.vtu", "results.xdmf"):
        ElementTree.parse(out / name)
    for path in out.iterdir():
        assert _valid(path), path


def test_stale_temporaries_of_a_live_writer_are_kept(tmp_path):
    from catenary_io import atomic

    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True)
    dead = int(ended.stdout)
    mine = tmp_path / f".results.h5.{os.getpid()}~abcd1234.part"
    theirs = tmp_path / f".results.h5.{dead}~abcd1234.part"
    legacy = tmp_path / ".results.h5.abcd1234.part"  # named before names carried a pid
    folder = tmp_path / f".results.{dead}~x.part"  # a killed multi-file writer's folder
    folder.mkdir()
    (folder / "results.xdmf.h5").write_bytes(b"half")
    for p in (mine, theirs, legacy):
        p.write_bytes(b"half")
    atomic.remove_stale(tmp_path)
    assert sorted(tmp_path.iterdir()) == [mine]


@pytest.mark.parametrize("stop", [InputError("refused half-way"), KeyboardInterrupt()],
                         ids=["refused", "interrupted"])
def test_a_writer_that_stops_leaves_nothing(tmp_path, stop):
    from catenary_io import atomic

    target = tmp_path / "results.f06.txt"
    with pytest.raises(type(stop)), atomic.atomic_path(target) as tmp:
        tmp.write_text("half")
        raise stop
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name, text", [
    ("line.survey.csv", "# catenary survey file\n[line]\nkey,value\nformat,nonsense\n"),
    ("line.toml", "preset = 'no such preset'\n"),
    ("deck.bdf", "SOL 101\nCEND\nBEGIN BULK\nGRID,1,,x\nENDDATA\n")])
def test_a_refused_input_leaves_no_file_behind(tmp_path, name, text):
    from catenary_io.formats import read_model

    src = tmp_path / name
    src.write_text(text)
    with pytest.raises(InputError):
        read_model(src)
    assert list(tmp_path.iterdir()) == [src]
    res = run_cli([*SOLVE[:1], str(src), "-o", str(tmp_path / "out")])
    assert res.returncode == 1 and res.stderr.count("\n") == 1, res.stderr
    assert not _temporaries(tmp_path)
