"""The ``solve`` pipeline: model -> (form-finding) -> nonlinear static -> modes -> files.

Writes, each atomically: ``results.op2`` (pyNastran, readable by Nastran tools),
``results.h5`` (layout in :mod:`catenary_io.results_file`), ``results.f06.txt`` (an F06-like
text summary), ``results.vtu`` (ParaView: static shape and the first 50 mode shapes as
point data), ``results.xdmf`` + ``results.xdmf.h5`` (ParaView: every mode, up to 500, as
a time step, the roles by name) and plots (static shape against the target, dropper
forces, frequencies).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io import __version__, atomic
from catenary_io.model import Model
from catenary_io.op2 import write_op2
from catenary_io.results import ModesResult, ResultMesh, Results, StaticResult
from catenary_io.results_file import write_results
from solvers import threads
from solvers.modes import EigenRequest, solve_modes
from solvers.statics import NonlinearSettings, max_rotation, solve_static

log = logging.getLogger(__name__)


@dataclass
class SolveOutputs:
    model: Model
    static: StaticResult
    modes: ModesResult | None
    formfinding: object | None
    files: list[Path] = field(default_factory=list)
    seconds: dict = field(default_factory=dict)


DEFAULT_EIGEN = EigenRequest()


def solve_line(model: Model, folder: Path, *, form_find: bool = False,
               eigen: EigenRequest | None = DEFAULT_EIGEN, settings: NonlinearSettings |
               None = None, mass: str = "mixed", plots: bool = True) -> SolveOutputs:
    """Run the reference solver on ``model`` and write its result files into ``folder``
    (made if missing; the temporaries a killed earlier solve left there are removed)."""
    atomic.output_folder(folder)
    with threads.limited():
        static, modes, ff, seconds = _solve(model, form_find, eigen, settings, mass)
    if ff is not None:
        model = ff.model
    out = SolveOutputs(model, static, modes, ff, seconds=seconds)
    title = f"{model.name} (catenary-toolkit {__version__})"
    out.files.append(write_op2(folder / "results.op2", static, modes, title=title))
    out.files.append(write_results(folder / "results.h5", Results(
        title, ResultMesh.of(model), static, modes, ff.report if ff is not None else None)))
    out.files.append(atomic.write_text(folder / "results.f06.txt", f06_text(out)))
    from catenary_io.vtk import write_vtk

    out.files.append(write_vtk(folder / "results.vtu", model, static, modes))
    from catenary_io.xdmf import data_path, write_xdmf

    out.files.append(write_xdmf(folder / "results.xdmf", model, static, modes))
    out.files.append(data_path(folder / "results.xdmf"))
    if plots:
        from converters.plots import plot_dropper_forces, plot_frequencies, plot_static_shape

        out.files.append(plot_static_shape(model, static, folder / "static_shape.png"))
        out.files.append(plot_dropper_forces(model, static, folder / "dropper_forces.png"))
        if modes is not None and len(modes):
            out.files.append(plot_frequencies(modes, folder / "frequencies.png"))
    return out


def _solve(model, form_find, eigen, settings, mass):
    """The numerics of :func:`solve_line`: ``(static, modes, form-finding, seconds)``."""
    from solvers.formfinding import form_find as find

    seconds = {}
    ff = None
    t = time.perf_counter()
    if form_find:
        ff = find(model, settings=settings)
        model, static = ff.model, ff.static
        seconds["form-finding + static"] = time.perf_counter() - t
    else:
        static = solve_static(model, settings)
        seconds["static"] = time.perf_counter() - t
    rot = max_rotation(static)
    if rot > 0.1:
        log.warning("largest nodal rotation %.3f rad: beyond the small-rotation range of the "
                    "bending part (results of the axial part stay exact)", rot)
    modes = None
    if eigen is not None:
        t = time.perf_counter()
        modes = solve_modes(model, static, eigen, mass=mass)
        seconds["modes"] = time.perf_counter() - t
    return static, modes, ff, seconds


def f06_text(out: SolveOutputs) -> str:
    """A short F06-like summary: solve history, deflections, form-finding, modes."""
    m, s = out.model, out.static
    lines = [f"catenary-toolkit {__version__}  reference solver summary",
             f"model: {m.name}", f"nodes {len(m.nodes)}  elements {len(m.elements)}  "
             f"{'planar x-z' if m.is_planar else '3D'}", "",
             "NONLINEAR STATIC (gravity + tensions + initial strains, one load case)",
             "  incr  load factor  iterations  converged  final load error"]
    for k, h in enumerate(s.history, 1):
        lines.append(f"  {k:4d}  {h.load_factor:11.4f}  {h.iterations:10d}  {str(h.converged):>9}"
                     f"  {h.residual[-1] if h.residual else 0:.3e}")
    u = s.final
    k = int(np.argmax(np.abs(u[:, 2])))
    lines.append(f"  max |uz| {abs(u[k, 2]) * 1e3:.2f} mm at node {s.node_ids[k]}; "
                 f"max |ux| {np.abs(u[:, 0]).max() * 1e3:.2f} mm")
    if s.axial_force.size:
        roles = m.element_roles
        for role in ("contact_wire", "messenger_wire", "stitch_wire", "dropper"):
            sel = roles == role
            if sel.any():
                N = s.axial_force[-1][sel]
                lines.append(f"  axial force {role:<15} {N.min():10.1f} to {N.max():10.1f} N")
    if out.formfinding is not None:
        lines += ["", "INITIAL EQUILIBRIUM (form-finding)"]
        lines += ["  " + x for x in out.formfinding.report.lines()]
    if out.modes is not None:
        md = out.modes
        lines += ["", f"REAL EIGENVALUES ({len(md)} modes)",
                  "  mode   eigenvalue      radians       cycles   eff. mass x   eff. mass z"]
        for i, (lam, f) in enumerate(zip(md.eigenvalues, md.frequencies, strict=True), 1):
            em = md.effective_mass[i - 1] if len(md.effective_mass) else np.zeros(6)
            lines.append(f"  {i:4d} {lam:12.5e} {np.sqrt(abs(lam)):12.5e} {f:12.5e} "
                         f"{em[0]:13.4e} {em[2]:13.4e}")
    lines += ["", "wall time: " + ", ".join(f"{k} {v:.2f} s" for k, v in out.seconds.items())]
    return "\n".join(lines) + "\n"
