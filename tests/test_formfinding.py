"""Form-finding reproduces the target contact-wire heights within 1 mm."""

import numpy as np
import pytest

from catenary_io.design import generate
from catenary_io.formats import read_model
from catenary_io.mesh import build_model
from catenary_io.presets import EXAMPLES, benchmark, en50318
from solvers.formfinding import form_find
from solvers.statics import solve_static
from tests.conftest import EXAMPLES as EXAMPLE_DIR


def contact_wire_dropper_error(ff):
    m, u = ff.model, ff.static.final
    pts = m.points
    cw = np.array([m.wires[w].role == "contact_wire" for w in pts.wire]) & (pts.role == "dropper")
    pos = m.nodes.index(pts.node[cw])
    return (m.nodes.xyz[pos, 2] + u[pos, 2]) - pts.xyz[cw, 2]


@pytest.mark.parametrize("design", [en50318(), benchmark()], ids=["en50318", "benchmark"])
def test_presets_reach_the_target_heights(design):
    model = build_model(generate(design))
    before = solve_static(model)
    ff = form_find(model)
    err = contact_wire_dropper_error(ff)
    assert np.max(np.abs(err)) < 1e-3
    assert ff.report.max_deviation < 1e-3
    assert ff.report.initial_max_deviation > 10 * ff.report.max_deviation
    # stress-free droppers at their surveyed lengths drift (the seed's problem)
    pts = model.points
    cw = (pts.role == "dropper") & np.array([model.wires[w].role == "contact_wire"
                                             for w in pts.wire])
    drift = before.final[model.nodes.index(pts.node[cw]), 2]
    assert np.max(np.abs(drift)) > 5e-4
    # every dropper pulls; forces carry the contact wire's weight between droppers
    f = ff.report.dropper_force
    assert np.all(f > 0)
    cw_weight = 1.35 * 9.80665 * (design.spans[0] - 2 * design.first_dropper) / 8
    assert np.median(f) == pytest.approx(cw_weight + 0.165 * 9.80665, rel=0.35)
    for w in ff.report.wire_stress.values():
        assert w["max_dev"] < 2e-3  # wire forces are the design forces (T, or T - T_stitch)


def test_elastic_supports_get_offsets():
    ff = form_find(build_model(generate(en50318())))
    sp = ff.model.springs
    # the 5e4 N/m messenger supports carry one span's load (~1.5 kN): ~30 mm preset lift
    assert np.all(sp.offset[:, 2] > 0.02) and np.all(sp.offset[:, 2] < 0.05)


def test_laka_example_reaches_targets_with_report():
    model = read_model(EXAMPLE_DIR / "laka_re200.survey.csv")
    ff = form_find(model)
    assert np.max(np.abs(contact_wire_dropper_error(ff))) < 1e-3
    lines = ff.report.lines()
    assert lines[0].startswith("max deviation from target")
    assert np.max(np.abs(ff.report.dropper_inclination)) < 0.05
    assert len(ff.report.dropper_force) == 256
    assert EXAMPLES["laka"]().name == model.name


def test_every_stage_decides_form_finding_by_one_rule():
    """A designed line (targets, no lengths of its own) is form-found onto its targets; the
    same line with the found lengths given is solved at those lengths as it is (a deck's
    lengths are the user's), and still sits on the targets; a line without targets (no
    dropper or elastic-support points) is solved statically."""
    from types import SimpleNamespace

    from solvers.formfinding import equilibrium, has_targets

    model = build_model(generate(en50318(3)))
    assert has_targets(model)
    found, static = equilibrium(model)
    assert found is not model and found.unstressed_length is not None
    err = contact_wire_dropper_error(SimpleNamespace(model=found, static=static))
    assert np.max(np.abs(err)) < 1e-5  # form_find's tolerance
    assert not has_targets(found)
    again, static2 = equilibrium(found)
    assert again is found
    err2 = contact_wire_dropper_error(SimpleNamespace(model=found, static=static2))
    assert np.max(np.abs(err2)) < 1e-5
    import dataclasses

    keep = ~np.isin(model.points.role, ["dropper", "support"])
    bare = model.replace(points=dataclasses.replace(model.points, **{
        f.name: getattr(model.points, f.name)[keep]
        for f in dataclasses.fields(model.points)}))
    assert not has_targets(bare)
    assert equilibrium(bare)[0] is bare
