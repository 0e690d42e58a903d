"""The EN 50318 pantograph on the line's reduced body, in Exudyn and in our engines (#20).

The line is reduced to a Craig-Bampton body as the README's recipe for a pantograph run
has it (fixed-interface modes to 2.5 x 40 Hz, the supports' vertical DOF as interface,
attachment vectors at the contact wire's support points and at both ends of every
dropper, the contact wire's exact tensioned-beam bending), and the same run is made
three times: our full engine on the whole line, our engine on the body, and Exudyn on
the body
(:func:`converters.exudyn_pantograph.run_pantograph_exudyn`). Each row gives the EN 50318
statistics, their difference from the full engine [%] and the wall time of the time
integration [s].

    python examples/exudyn_pantograph.py          # 10 spans of 0.25 m elements, 250, 300 km/h
    python examples/exudyn_pantograph.py --small  # 4 spans of 1 m elements, 250 km/h
    python examples/exudyn_pantograph.py --every-node  # modes to 2.5 x 20 Hz, attachment
                                                       # vectors at every contact-wire node

``--small`` is what the tests run: its statistics are not the reference case's.
Needs Exudyn (``pip install exudyn``).

Measured at the reference size (14754 DOF; dt 0.5 ms; differences from the full engine
in %; wall times of the time integration on 2 cores shared with other jobs):

    body as built here (1997 coordinates: modes to 100 Hz, exact contact-wire bending)
    engine km/h   mean    std    max    min  uplift   wall: full, body, Exudyn
    body    250  +0.01  -0.95  -0.64  +0.49  +0.14
    exudyn  250  +0.01  -0.94  -0.64  +0.41  +0.14   42 s, 3.8 s, 72 s
    body    300  +0.02  -0.62  -0.27  -0.52  +0.22
    exudyn  300  +0.02  -0.60  -0.24  -0.48  +0.23   37 s, 3.1 s, 84 s

    --every-node (3424 coordinates: modes to 2.5 x 20 Hz, attachment vectors at every
    contact-wire node too, exact contact-wire bending; the body of #20's Done-when)
    body    250  +0.00  +0.07  +0.01  -0.12  -0.03
    exudyn  250  -0.00  +0.09  +0.02  -0.20  -0.03   14 s, 1.8 s, 57 s
    body    300  +0.00  -0.06  +0.08  +0.33  +0.08
    exudyn  300  +0.00  -0.03  +0.12  +0.36  +0.09   12 s, 1.5 s, 45 s

    modes to 2.5 x 20 Hz, cubic contact-wire bending, no --every-node (1173 coordinates)
    body    250  +0.03  -2.55  -0.93  +4.70  +0.03
    exudyn  250  +0.03  -2.54  -0.92  +4.65  +0.03   35 s, 2.0 s, 52 s
    body    300  +0.06  -0.84  -3.95  +1.21  +0.40
    exudyn  300  +0.06  -0.82  -3.92  +1.34  +0.39   27 s, 1.8 s, 42 s

Exudyn follows our engine on the same body within 0.2 %; what separates both from the
full line is the body's, not the integrator's.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from converters.chain import interaction_attachment
from converters.en50318 import ELEMENT_LENGTH, SPEEDS
from converters.exudyn_pantograph import run_pantograph_exudyn
from solvers.body_engine import CONTACT_POINT_ROLES, body_line, track_of
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import simulate
from solvers.reduction import craig_bampton, interface_dofs
from solvers.statistics import statistics

F_MAX = 2.5 * 40.0  # [Hz] fixed-interface modes kept (2.5 x 20 Hz: the table above)
F_MAX_EVERY_NODE = 2.5 * 20.0  # [Hz] with attachment vectors at every contact-wire node
KEYS = ("mean", "std", "max", "min", "uplift_mm")


def line_and_body(n_spans: int, element_length: float, f_max: float = F_MAX,
                  exact_contact_wire: bool = True, every_node: bool = False):
    """``(line, body line, body)``: the linearised line, its body with the track
    (:class:`BodyLine`) and the body itself (:class:`ReducedBody`, what a body file holds).
    ``every_node``: attachment vectors at every contact-wire node as well."""
    ff = form_find(build_model(generate(en50318(n_spans).with_changes(
        element_length=element_length))))
    model, static = ff.model, ff.static
    pts = model.points
    supports = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    roles = CONTACT_POINT_ROLES + (("contact_wire",) if every_node else ())
    attach = interaction_attachment(model, roles)
    body = craig_bampton(model, static, interface_dofs(model, supports, (2,)), f_max,
                         attachment=interface_dofs(model, attach, (2,)),
                         exact_contact_wire=exact_contact_wire)
    line = linearise(model, static)
    return line, body_line(body, track_of(line)), body


def compare(line, body, speeds, spans_out: int):
    """Yields ``(engine, result)``: full, body and Exudyn at each speed, as they finish."""
    pan = [Pan(read_pantograph("en50318"))]
    for v in speeds:
        s = InteractionSettings(speed_kmh=v, run_in=spans_out, run_out=spans_out)
        yield "full", simulate(line, pan, s)
        yield "body", simulate(body, pan, s)
        yield "exudyn", run_pantograph_exudyn(body, pan, s)


def row(name: str, result, ref=None) -> str:
    """One line of the table: the statistics, their difference from ``ref`` [%], the wall
    time of the time integration [s]."""
    st = statistics(result, 0)
    text = f"{name:<8}{st.speed_kmh:5.0f} " + " ".join(f"{getattr(st, k):8.2f}" for k in KEYS)
    diffs = [f"{100 * (getattr(st, k) / getattr(ref, k) - 1):+7.2f}" if ref else f"{'':>7}"
             for k in KEYS]
    return text + "  " + " ".join(diffs) + f" {result.info['wall_s']:8.1f}"


def main(argv: list[str]) -> int:
    small, every_node = "--small" in argv, "--every-node" in argv
    n_spans, element_length = (4, 1.0) if small else (10, ELEMENT_LENGTH)
    f_max = F_MAX_EVERY_NODE if every_node else F_MAX
    t0 = time.perf_counter()
    line, body, _ = line_and_body(n_spans, element_length, f_max, every_node=every_node)
    print(f"EN 50318, {n_spans} spans of {element_length:g} m elements: {line.n} DOF, body "
          f"of {body.n} coordinates (modes to {f_max:g} Hz + attachment vectors"
          f"{' at every contact-wire node' if every_node else ''}), "
          f"{time.perf_counter() - t0:.0f} s to build", flush=True)
    print(f"{'engine':<8}{'km/h':>5} " + " ".join(f"{k:>8}" for k in KEYS) + "  "
          + " ".join(f"{'d' + k[:5]:>7}" for k in KEYS) + f" {'wall_s':>8}")
    ref = None
    for name, result in compare(line, body, (250.0,) if small else SPEEDS, 1 if small else 4):
        ref = statistics(result, 0) if name == "full" else ref
        print(row(name, result, None if name == "full" else ref), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
