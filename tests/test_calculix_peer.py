"""The reference solver against CalculiX (an independent solver) on small lines.

Skipped when ``ccx`` (Debian package calculix-ccx) is not installed.
"""

import shutil
import subprocess

import numpy as np
import pytest

from catenary_io.calculix import calculix_deck, read_calculix_dat, write_calculix
from catenary_io.design import generate
from catenary_io.errors import FormatError
from catenary_io.mesh import build_model
from catenary_io.model import PointMasses
from catenary_io.presets import benchmark
from solvers.assembly import prepare
from solvers.formfinding import form_find
from solvers.modes import EigenRequest, solve_modes
from solvers.statics import solve_static
from tests.lines import conductor, straight_wire

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None,
                               reason="CalculiX (ccx) not installed: apt-get install calculix-ccx")


def run_ccx(tmp_path, model, **kw):
    write_calculix(model, tmp_path / "job.inp", prepare(model).unstressed, **kw)
    proc = subprocess.run(["ccx", "-i", "job"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-1000:]
    return read_calculix_dat(tmp_path / "job.dat", model.nodes.ids)


@needs_ccx
@pytest.mark.parametrize("end", ["tension", "anchor"])
@pytest.mark.parametrize("truss", [True, False])
def test_sagging_wire_static(tmp_path, end, truss):
    """Static sag of a wire with a balance-weight or a fixed end, beams or trusses in ccx.

    (Frequencies are compared on the spring-mass deck below: ccx 2.20's perturbation
    frequency step gets expanded beams and trusses wrong.)
    """
    m = straight_wire(100.0, 10e3, h=0.5, gravity=9.81, end=end,
                      cond=conductor(EI=1e-4 if truss else 195.0))
    c_static, _ = run_ccx(tmp_path, m, truss_wires=truss)
    static = solve_static(m)
    assert np.abs(static.final[:, [0, 2]] - c_static.final[:, [0, 2]]).max() < 1e-3


@needs_ccx
def test_catenary_static_with_form_found_droppers(tmp_path):
    model = build_model(generate(benchmark(2))).replace(masses=PointMasses([], [], [], []))
    found = form_find(model).model
    c_static, _ = run_ccx(tmp_path, found, truss_wires=True)
    ours = solve_static(found)
    assert np.abs(ours.final[:, [0, 2]] - c_static.final[:, [0, 2]]).max() < 1e-3


def test_deck_refuses_point_masses():
    model = build_model(generate(benchmark(1)))
    with pytest.raises(FormatError, match="point masses"):
        calculix_deck(model, prepare(model).unstressed)


def _string_physics(model):
    """The model with negligible bending stiffness: what the spring-mass deck holds."""
    import dataclasses

    return model.replace(conductors={n: dataclasses.replace(c, bending_stiffness=1e-6 *
                                                            c.bending_stiffness)
                                     for n, c in model.conductors.items()})


@needs_ccx
@pytest.mark.parametrize("case", ["taut wire", "catenary"])
def test_prestressed_modes_against_calculix(tmp_path, case):
    """Nonlinear static, then the modes of the prestressed state, both tools on the same
    spring-mass discretisation: a sagging 100 m wire with a balance weight, and two spans
    of the benchmark catenary with form-found droppers."""
    if case == "taut wire":
        model = _string_physics(straight_wire(100.0, 10e3, h=0.5, gravity=9.81,
                                              end="tension"))
    else:
        model = build_model(generate(benchmark(2))).replace(masses=PointMasses([], [], [], []))
        model = form_find(_string_physics(model)).model
    static = solve_static(model)
    ours = solve_modes(model, static, EigenRequest(0.0, 10.0), mass="lumped").frequencies
    c_static, c_modes = run_ccx(tmp_path, model, springs=True, n_modes=len(ours) + 5)
    assert np.abs(static.final[:, [0, 2]] - c_static.final[:, [0, 2]]).max() < 1e-6
    assert len(ours) > 15
    np.testing.assert_allclose(c_modes.frequencies[:len(ours)], ours, rtol=1e-5)
    assert c_modes.frequencies[len(ours)] >= 10.0  # and none missing below 10 Hz


@pytest.mark.parametrize("stiffness", [float("nan"), 1e5])
def test_spring_deck_holds_the_reference_solvers_stiffness_and_lumped_mass(stiffness):
    """The spring-mass deck's k and nodal masses are the reference solver's, to the bit
    (catenary_io computes them itself: it does not import the solver)."""
    from catenary_io.calculix import axial_spring_constants, lumped_wire_mass
    from solvers.assembly import axial_spring_constant

    design = benchmark(2).with_changes(dropper_stiffness=stiffness)
    model = build_model(generate(design)).replace(masses=PointMasses([], [], [], []))
    asm = prepare(model, mass="lumped")
    unstressed = asm.unstressed * (1 - 1e-4)
    assert np.array_equal(axial_spring_constants(model, unstressed),
                          axial_spring_constant(asm, unstressed))
    diagonal = asm.M.diagonal()
    for k in range(3):
        assert np.array_equal(lumped_wire_mass(model), diagonal[k::6])
