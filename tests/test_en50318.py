"""EN 50318:2002 reference case: the eight quantities against their ranges, and the
convergence of the statistics with the mesh and the time step."""

import json

import pytest

from catenary_io.contact import DEFAULT_DT, InteractionSettings
from converters.en50318 import ELEMENT_LENGTH, reference_case
from tests.conftest import run_cli

KEYS = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm", "loss_percent")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("en50318")
    res = run_cli(["-q", "en50318", "--json", "-o", str(out)])
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_reference_case_reports_all_eight_quantities_at_both_speeds(default_run):
    assert set(default_run["speeds"]) == {"250", "300"}
    for data in default_run["speeds"].values():
        rows = {r["quantity"]: r for r in data["check"]}
        assert set(rows) == set(KEYS)
        for r in rows.values():
            assert r["low"] <= r["high"] and isinstance(r["inside"], bool)
        st = data["statistics"]
        # analysis section: the 5th and 6th span
        assert st["analysis"][0] == pytest.approx(240, abs=0.01)
        assert st["analysis"][1] == pytest.approx(360, abs=0.01)
        # momentum balance: the mean contact force is the 120 N static uplift less the
        # roof spring's mean force (50 N/m times a few centimetres)
        assert abs(st["mean"] - 120) < 5
        assert st["stat_max"] == pytest.approx(st["mean"] + 3 * st["std"])
    assert default_run["element_length_m"] == ELEMENT_LENGTH
    assert default_run["dt_s"] == DEFAULT_DT


def test_statistics_converge_with_mesh_and_time_step(default_run):
    # twice the mesh density and half the time step: every statistic moves by less than 2 %
    # (force levels relative to the mean force, since Fm - 3 sigma is near zero at 300
    # km/h; sigma and the uplift relative to themselves)
    fine = reference_case(InteractionSettings(speed_kmh=250, dt=DEFAULT_DT / 2),
                          element_length=ELEMENT_LENGTH / 2, workers=2)
    for speed in ("250", "300"):
        a = default_run["speeds"][speed]["statistics"]
        b = fine["speeds"][speed]["statistics"]
        for key in ("std", "uplift_mm"):
            assert abs(b[key] - a[key]) < 0.02 * abs(a[key]), (speed, key, a[key], b[key])
        for key in ("mean", "stat_max", "stat_min", "max", "min"):
            assert abs(b[key] - a[key]) < 0.02 * a["mean"], (speed, key, a[key], b[key])
        assert b["loss_percent"] == a["loss_percent"]
