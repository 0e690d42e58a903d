"""The floors are a fact: catenary_io (data types, files) < solvers (numerics) <
converters (pipelines, CLI), every import pointing down, function-local ones included,
and no import cycle inside a floor. import-linter checks the contracts pyproject.toml
states; this test runs it as CI does and holds the contracts to their full strength."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FLOORS = ["converters", "solvers", "catenary_io"]  # top to bottom


def _contracts() -> list[dict]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))
    return config["tool"]["importlinter"]["contracts"]


def _lint_imports() -> str:
    """The lint-imports beside this interpreter (the test environment's), else on PATH."""
    here = Path(sys.executable).parent / "lint-imports"
    found = str(here) if here.exists() else shutil.which("lint-imports")
    if found is None:
        pytest.skip("lint-imports is not installed (pip install import-linter, or the "
                    "package's [test] extras)")
    return found


def test_the_contracts_cover_every_floor_and_excuse_no_import():
    by_type = {c["type"]: c for c in _contracts()}
    assert by_type["layers"]["layers"] == FLOORS
    assert set(FLOORS) <= set(by_type["acyclic_siblings"]["ancestors"])
    for contract in _contracts():
        assert not contract.get("ignore_imports"), contract["name"]


def test_every_import_points_down_and_no_floor_has_a_cycle():
    run = subprocess.run([_lint_imports(), "--no-cache", "--no-logo"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "0 broken" in run.stdout and f"{len(_contracts())} kept" in run.stdout
