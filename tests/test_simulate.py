"""Interaction runs from the command line: sweeps (local processes and Dask), outputs."""

import json

import numpy as np
import pytest

from catenary_io.contact import InteractionSettings
from catenary_io.design import generate
from catenary_io.errors import InputError
from catenary_io.interaction_file import read_interaction
from catenary_io.mesh import build_model
from catenary_io.presets import en50318
from converters.simulate import parse_pans, parse_speeds, prepare_line, run_cases, write_case
from tests.conftest import run_cli


@pytest.fixture(scope="module")
def short_line():
    return prepare_line(build_model(generate(en50318(4).with_changes(element_length=1.0))))


def test_speed_lists():
    assert parse_speeds(["200:320:20"]) == [200, 220, 240, 260, 280, 300, 320]
    assert parse_speeds(["250", "300"]) == [250, 300]
    with pytest.raises(InputError, match="--speed"):
        parse_speeds(["fast"])
    with pytest.raises(InputError, match="pantograph"):
        parse_pans(["en50318@far"])


def test_six_speed_sweep_in_parallel_processes(short_line, tmp_path):
    pans = parse_pans(["en50318"])
    base = InteractionSettings(speed_kmh=100, dt=2e-3, run_in=1, run_out=1)
    speeds = parse_speeds(["150:250:20"])
    cases = run_cases(short_line, pans, base, speeds, workers=2)
    assert [r.settings.speed_kmh for r, _ in cases] == speeds
    # the same case in this process gives the same numbers (the sweep changes nothing)
    single = run_cases(short_line, pans, base, [speeds[2]])[0][1][0]
    assert single.std == pytest.approx(cases[2][1][0].std, rel=1e-12)
    # contact quality degrades with speed: sigma grows from the slowest to the fastest
    assert cases[-1][1][0].std > cases[0][1][0].std
    files = write_case(tmp_path, "case", *cases[0])
    back = read_interaction(files[0])
    assert back.result.settings == cases[0][0].settings
    assert np.array_equal(back.result.pans[0].force, cases[0][0].pans[0].force)
    assert back.statistics[0] == cases[0][1][0]
    assert json.loads(files[2].read_text())["statistics"][0]["speed_kmh"] == 150


def test_sweep_on_a_local_dask_cluster(short_line):
    distributed = pytest.importorskip("distributed", reason="dask.distributed not installed")
    pans = parse_pans(["en50318"])
    base = InteractionSettings(speed_kmh=100, dt=2e-3, run_in=1, run_out=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        cases = run_cases(short_line, pans, base, [160.0, 200.0],
                          scheduler=cluster.scheduler_address)
    local = run_cases(short_line, pans, base, [160.0, 200.0], workers=1)
    for (r_dask, _), (r_loc, _) in zip(cases, local, strict=True):
        assert r_dask.settings.speed_kmh == r_loc.settings.speed_kmh
        assert np.array_equal(r_dask.pans[0].force, r_loc.pans[0].force)


def test_cli_simulate_writes_outputs_and_json(tmp_path):
    out = tmp_path / "sim"
    res = run_cli(["simulate", "en50318", "en50318", "--speed", "200", "--dt", "0.002",
                   "--run-in", "4", "--run-out", "4", "-o", str(out), "--json"])
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    st = data["statistics"][0]
    assert st["analysis"][0] == pytest.approx(240, abs=0.01)
    assert {p.suffix for p in out.iterdir()} == {".h5", ".png", ".json"}


def test_cli_simulate_bad_input_is_one_line(tmp_path):
    res = run_cli(["simulate", "en50318", "no-such-pantograph", "--speed", "200"])
    assert res.returncode == 1
    assert res.stderr.count("\n") == 1 and "no-such-pantograph" in res.stderr
    res = run_cli(["-q", "simulate", "en50318", "en50318", "--speed", "200", "--run-in", "6",
                   "--run-out", "6"])
    assert res.returncode == 1 and "spans" in res.stderr


def test_benchmark_catenary_with_both_pantographs_at_both_speeds():
    res = run_cli(["-q", "simulate", "benchmark", "dsa380", "--speed", "275", "--speed", "320",
                   "--dt", "0.001", "--json"])
    assert res.returncode == 0, res.stderr
    dsa = json.loads(res.stdout)["statistics"]
    res = run_cli(["-q", "simulate", "benchmark", "benchmark", "--speed", "275", "--speed",
                   "320", "--dt", "0.001", "--json"])
    assert res.returncode == 0, res.stderr
    bench = json.loads(res.stdout)["statistics"]
    assert [s["speed_kmh"] for s in dsa + bench] == [275, 320, 275, 320]
    for s in dsa:
        # momentum balance: mean contact force = static 70 N + aerodynamic uplift
        v = s["speed_kmh"]
        assert s["mean"] == pytest.approx(70 + 0.00095 * v**2 + 0.0017 * v - 0.2, rel=0.03)
    for s in bench:
        assert s["mean"] == pytest.approx(120, rel=0.03)
    assert all(s["std"] > 0 and s["uplift_mm"] > 0 for s in dsa + bench)


def test_modal_sweep_shares_one_engine_and_matches_the_full_engine(short_line):
    import dataclasses

    pans = parse_pans(["en50318"])
    base = InteractionSettings(speed_kmh=100, dt=2e-3, run_in=1, run_out=1)
    speeds = [160.0, 240.0]
    full = run_cases(short_line, pans, base, speeds, workers=2)
    # every mode kept: the modal engine is the full one, so the shared engine must give
    # the full engine's numbers at every speed
    modal = run_cases(short_line, pans, dataclasses.replace(base, engine="modal", f_cut=1e6),
                      speeds)
    for (r_full, s_full), (r_modal, s_modal) in zip(full, modal, strict=True):
        assert r_modal.engine == "modal" and r_modal.settings.speed_kmh == r_full.settings.speed_kmh
        assert np.abs(r_modal.pans[0].force - r_full.pans[0].force).max() < 1e-6 * 120
        assert s_modal[0].std == pytest.approx(s_full[0].std, rel=1e-6)
