"""Bodies that follow the line regulated at other tensions (reduce at T, evaluate at 0.5 T
and 2 T and between, against full runs of the line regulated there)."""

import numpy as np
import pytest

from catenary_io.errors import InputError
from catenary_io.flexbody import read_body
from catenary_io.formats import read_model
from solvers.assembly import internal_force, prepare
from solvers.formfinding import form_find, regulated
from solvers.modes import EigenRequest, solve_modes

FMAX = 10.0


def _frequencies_against(body, line, scale):
    """Largest relative error of the body's frequencies at ``scale`` T against the full
    regulated ``line`` (a form-finding result), modes below FMAX, by index."""
    full = solve_modes(line.model, line.static, EigenRequest(0, FMAX)).frequencies
    red = body.frequencies(body.tensions * scale)
    red = red[red > 0][: len(full)]
    assert len(red) == len(full)
    return float(np.max(np.abs(red / full - 1)))


@pytest.fixture(scope="module")
def benchmark_line():
    return form_find(read_model("benchmark")).model


@pytest.fixture(scope="module")
def regulated_body(tmp_path_factory):
    """The 2015 benchmark line (55 m spans, presag) reduced at T and regulated over
    0.5-2 T through the ``reduce`` pipeline, which stores its checks."""
    from converters.reduce import reduce_line

    path = tmp_path_factory.mktemp("regulated") / "body.h5"
    body = reduce_line(read_model("benchmark"), path, fmax=FMAX, tension_range=(0.5, 2.0),
                       regulated=True)
    return body, path


def test_regulated_line_equals_the_line_designed_for_that_tension(benchmark_line):
    """The regulated line at 0.5 T (tensions halved, messenger resagged, droppers found
    again) against the benchmark designed at 0.5 T from scratch (the messenger's string
    equations, then form-finding): the same line. Droppers hang vertically, the contact
    wire keeps its heights, the anchors pull half as hard."""
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import benchmark

    d = benchmark()
    designed = form_find(build_model(generate(d.with_changes(
        contact_wire_tension=0.5 * d.contact_wire_tension,
        messenger_tension=0.5 * d.messenger_tension))))
    ours = regulated(benchmark_line, 0.5)
    f_designed = solve_modes(designed.model, designed.static, EigenRequest(0, FMAX)).frequencies
    f_ours = solve_modes(ours.model, ours.static, EigenRequest(0, FMAX)).frequencies
    assert len(f_ours) == len(f_designed)
    assert np.max(np.abs(f_ours / f_designed - 1)) < 2e-3  # measured 0.06 %

    m = ours.model
    x = m.nodes.xyz + ours.static.final[:, :3]
    ends = m.nodes.index(m.elements.nodes)
    drop = m.element_roles == "dropper"
    assert np.max(np.abs(x[ends[drop, 0], 0] - x[ends[drop, 1], 0])) < 2e-3  # vertical
    pts = m.points
    cw = (pts.role == "dropper") & np.array([m.wires[w].role == "contact_wire"
                                             for w in pts.wire])
    assert cw.sum() > 50
    z = x[m.nodes.index(pts.node[cw]), 2]
    np.testing.assert_allclose(z, read_model("benchmark").points.xyz[cw, 2], atol=2e-5)
    asm = prepare(m)
    N, _, _ = internal_force(asm, ours.static.final.reshape(-1), asm.unstressed)
    cw = m.element_roles == "contact_wire"
    assert np.median(N[cw]) == pytest.approx(0.5 * d.contact_wire_tension, rel=2e-3)


def test_regulated_body_against_full_runs_from_half_to_twice_the_tension(regulated_body,
                                                                        benchmark_line):
    """Reduce at T, evaluate at 0.5 T and 2 T (the range's ends) and at tensions between
    the body's samples, against full runs of the line regulated at those tensions: within
    1 % for every mode below 10 Hz (measured 0.27 % at 0.5 T, <= 0.18 % between)."""
    body, _ = regulated_body
    c = body.checks
    assert list(c["regulated_check_scales"]) == [0.5, 2.0]
    assert np.all(c["regulated_frequency_errors"] < 0.01)
    assert c["tension_interpolation_error"] < 0.01
    assert c["max_frequency_error"] < 0.01  # and at T as any body
    between = [s for s in (0.55, 1.25, 1.8) if not np.any(np.isclose(s, body.sample_scales))]
    assert len(between) == 3
    for scale in (0.5, 2.0, *between):
        assert _frequencies_against(body, regulated(benchmark_line, scale), scale) < 0.01


def test_regulated_en50318_body_over_the_range_it_can_hang_in(tmp_path):
    """EN 50318 (no presag, elastic supports) cannot hang at 0.5 T (see below); over
    0.6-2 T its regulated body against full regulated runs at the ends and between the
    samples: within 1 % below 10 Hz (measured <= 0.2 %; the affine form is 9 % off
    at 0.5 T against a nonlinear run)."""
    from converters.reduce import reduce_line

    body = reduce_line(read_model("en50318"), tmp_path / "b.h5", fmax=FMAX,
                       tension_range=(0.6, 2.0), regulated=True)
    assert np.all(body.checks["regulated_frequency_errors"] < 0.01)
    line = form_find(read_model("en50318")).model
    for scale in (0.65, 1.25):
        assert not np.any(np.isclose(scale, body.sample_scales))
        assert _frequencies_against(body, regulated(line, scale), scale) < 0.01


def test_short_droppers_are_rebuilt_from_their_state_not_interpolated(tmp_path):
    """Re200 (3 spans, staggered, 3D) regulated down to 0.55 T: the shortest dropper is
    0.16 m there, and its stiffness EA / L0 goes as one over a length that heads for zero,
    which no polynomial in 1/s follows. The body rebuilds the droppers' tangent from their
    interpolated lengths and forces: within 1 % of full regulated runs between samples
    (measured <= 0.15 %); interpolating the droppers with the rest is 8.7 % off at 0.6 T."""
    import dataclasses

    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import re200
    from converters.reduce import reduce_line

    model = build_model(generate(re200(3)))
    body = reduce_line(model, tmp_path / "b.h5", fmax=FMAX, tension_range=(0.55, 2.0),
                       regulated=True)
    merged = dataclasses.replace(body, droppers=None, K_samples=np.array(
        [body._sample_K(i) for i in range(len(body.sample_scales))]))
    line = form_find(model).model
    merged_errors = []
    for scale in (0.56, 0.6):
        full = regulated(line, scale)
        assert _frequencies_against(body, full, scale) < 0.01
        merged_errors.append(_frequencies_against(merged, full, scale))
    assert max(merged_errors) > 0.02


def test_the_kept_geometry_misses_the_regulated_line(regulated_body, benchmark_line):
    """Why the samples: the affine form on the geometry at T, even with the rescaled
    line's modes in its basis, is several % off the line regulated at 0.5 T (the
    messenger's sag doubles; the elastic stiffness of its slope goes as 1/T^2)."""
    from solvers.reduction import craig_bampton, interface_dofs

    static = form_find(read_model("benchmark")).static
    pts = benchmark_line.points
    nodes = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    affine = craig_bampton(benchmark_line, static, interface_dofs(benchmark_line, nodes, (2,)),
                           2.5 * FMAX, tension_scales=(0.5, 2.0), scale_band=FMAX)
    line = regulated(benchmark_line, 0.5)
    assert _frequencies_against(affine, line, 0.5) > 0.02  # measured 9 %
    assert _frequencies_against(regulated_body[0], line, 0.5) < 0.01


def test_regulated_body_file_round_trip(regulated_body):
    body, path = regulated_body
    back = read_body(path)
    for name in ("sample_scales", "K_samples", "M_samples", "K_E", "K_G"):
        np.testing.assert_array_equal(getattr(back, name), getattr(body, name))
    np.testing.assert_array_equal(back.frequencies(back.tensions * 0.7),
                                  body.frequencies(body.tensions * 0.7))
    with pytest.raises(InputError, match="outside the range"):
        back.stiffness(back.tensions * 3.0)


def test_group_deviations_from_the_overall_scale_enter_through_k_g(regulated_body):
    """A non-uniform rescaling: the samples at the overall scale, the groups' deviations
    through their unit-tension geometric stiffness (the affine form around the sample)."""
    body, _ = regulated_body
    t = body.tensions * np.array([1.1, 0.9])
    s = body.tension_scale(t)
    uniform = body.stiffness(body.tensions * s)
    np.testing.assert_allclose(body.stiffness(t) - uniform,
                               np.tensordot(t - s * body.tensions, body.K_G, axes=1),
                               atol=1e-9 * np.abs(uniform).max())


def test_a_line_that_cannot_hang_at_half_tension_says_so():
    """EN 50318 (1.2 m system height, no presag) at 0.5 T: its messenger's sag would
    double to about 1.4 m, below the contact wire; no such line exists to regulate."""
    line = form_find(read_model("en50318")).model
    with pytest.raises(InputError, match=r"cannot be regulated at 0\.5 T: .* below the "
                                         r"contact wire at dropper"):
        regulated(line, 0.5)


def test_regulated_needs_a_tension_range_on_the_command_line(tmp_path):
    from click.testing import CliRunner

    from converters.cli import cli

    res = CliRunner().invoke(cli, ["reduce", "benchmark", "-o", str(tmp_path / "b.h5"),
                                   "--regulated"])
    assert res.exit_code == 2 and "--regulated needs --tension-range" in res.output
    assert not (tmp_path / "b.h5").exists()


def test_regulated_scales_cover_the_range_evenly_in_inverse_tension():
    from solvers.regulated import regulated_scales

    s = regulated_scales((0.5, 2.0))
    assert s[0] == 0.5 and s[-1] == 2.0 and 1.0 in s and np.all(np.diff(s) > 0)
    assert np.max(np.abs(np.diff(1 / s))) <= 0.125 + 1e-12
    assert 0.8 in regulated_scales((0.8, 1.3)) and 1.3 in regulated_scales((0.8, 1.3))
    with pytest.raises(InputError):
        regulated_scales((0.0, 2.0))
