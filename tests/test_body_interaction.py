"""The pantograph on a reduced body: the interaction through the body's matrices and the
line's track against the full engine on the whole line, and what a body cannot do."""


import h5py
import numpy as np
import pytest

from catenary_io.design import generate
from catenary_io.errors import FormatError, InputError
from catenary_io.flexbody import write_body
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.track import read_track
from converters.chain import interaction_attachment
from converters.simulate import load_line
from solvers.body_engine import body_line, track_of
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import InteractionSettings, Pan, simulate
from solvers.reduction import craig_bampton, interface_dofs
from solvers.statistics import statistics
from tests.conftest import run_cli

QUANTITIES = ("mean", "std", "max", "min", "uplift_mm")


def _line_and_body(design, f_max):
    ff = form_find(build_model(generate(design)))
    model, static = ff.model, ff.static
    pts = model.points
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    body = craig_bampton(model, static, interface_dofs(model, sup, (2,)), f_max,
                         attachment=interface_dofs(model, interaction_attachment(model), (2,)))
    return model, linearise(model, static), body


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """EN 50318 in 5 spans of 1 m elements, its body to 50 Hz, and the body's file."""
    model, line, body = _line_and_body(en50318(5).with_changes(element_length=1.0), 50.0)
    path = tmp_path_factory.mktemp("body") / "body.h5"
    write_body(path, body, model.name, track=track_of(line))
    return model, line, body, path


def test_body_run_follows_the_full_engine_on_a_short_line(short):
    """Same statistics within a few per cent on a 5-span line (1 m elements, so the full
    engine's exact wire elements and the body's cubic ones differ most), and the body
    file read back runs the same numbers as the body in memory."""
    model, line, body, path = short
    pan = [Pan(read_pantograph("en50318"))]
    s = InteractionSettings(speed_kmh=250, run_in=1, run_out=1)
    full = statistics(simulate(line, pan, s), 0)
    mem = simulate(body_line(body, track_of(line)), pan, s)
    on_file = simulate(load_line(str(path)), pan, s)
    np.testing.assert_allclose(on_file.pans[0].force, mem.pans[0].force, rtol=0, atol=1e-9)
    st = statistics(mem, 0)
    assert st.mean == pytest.approx(full.mean, rel=0.005)
    assert st.std == pytest.approx(full.std, rel=0.08)
    assert mem.info["engine"] == "body" and mem.info["dof"] == body.size


def test_what_a_body_cannot_represent_is_refused(short, tmp_path):
    model, line, body, path = short
    bl = load_line(str(path))
    pan = [Pan(read_pantograph("en50318"))]
    with pytest.raises(InputError, match="too coarse for the body's highest"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, dt=0.01, filter_hz=20))
    lo, hi = bl.extent
    with pytest.raises(InputError, match="outside the body's contact wires"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, start=lo - 50.0))
    with pytest.raises(InputError, match="outside the body's contact wires"):
        simulate(bl, pan, InteractionSettings(speed_kmh=250, analysis=(lo + 60, hi + 100)))
    # a track naming nodes the body does not hold (another line's)
    other_model, other_line, _ = _line_and_body(en50318(6).with_changes(element_length=1.0),
                                                10.0)
    with pytest.raises(InputError, match="holds no row for node"):
        body_line(body, track_of(other_line))
    # a body file without its track: no pantograph can run on it
    bare = tmp_path / "bare.h5"
    write_body(bare, body, model.name)
    with pytest.raises(FormatError, match="/track"):
        read_track(bare)
    res = run_cli(["simulate", str(bare), "en50318", "--speed", "250"])
    assert res.returncode != 0 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "/track" in res.stderr
    res = run_cli(["simulate", str(path), "en50318", "--speed", "250", "--dt", "0.01"])
    assert res.returncode != 0 and "too coarse" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_a_damaged_track_is_refused_naming_the_dataset(short, tmp_path):
    *_, path = short
    bad = tmp_path / "bad.h5"
    bad.write_bytes(path.read_bytes())
    with h5py.File(bad, "a") as f:
        del f["track/droppers/k"]
        f["track/droppers/k"] = -np.ones(len(f["track/droppers/N0"]))
    with pytest.raises(FormatError, match="droppers/k"):
        read_track(bad)
