"""The Python API from a preset line to a pantograph run, read top to bottom.

    python examples/quickstart.py [OUTDIR]            # EN 50318 line, about 2 minutes on 2 cores
    python examples/quickstart.py --small [OUTDIR]    # 4 spans of 1 m elements, seconds

Writes the Nastran deck ``line.bdf`` to OUTDIR (default: the current folder) and prints
the model, the first prestressed modes, the reduced body and the EN 50318 statistics. At
full size the pantograph on the body gives what the full line gives (``catenary en50318``
at 250 km/h: Fm 118.1 N, sigma 33.0 N, uplift 54.0 mm; the body: 118.1 N, 32.2 N,
54.0 mm). ``--small`` is for the tests: a line that short is not the reference case.
"""

import sys
from pathlib import Path

import numpy as np

from catenary_io.bdf import write_deck
from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.standards import en50318_check
from solvers.body_engine import body_line, interaction_attachment, track_of
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import simulate
from solvers.modes import EigenRequest, solve_modes
from solvers.reduction import craig_bampton, interface_dofs
from solvers.statistics import statistics

small = "--small" in sys.argv
out = Path(next((a for a in sys.argv[1:] if a != "--small"), "."))
spans, element_length, run_in = (4, 1.0, 1) if small else (10, 0.25, 4)

# The model: a preset design (SI: m, N, kg) meshed into the one validated model type.
design = en50318(n_spans=spans).with_changes(element_length=element_length)
model = build_model(generate(design))
print(f"model: {len(model.nodes)} nodes, {len(model.elements)} elements, "
      f"{model.total_mass():.0f} kg")

# Form-finding: dropper lengths that put the contact wire at its design height, then the
# modes of the line prestressed at that equilibrium.
found = form_find(model)
model, static = found.model, found.static
modes = solve_modes(model, static, EigenRequest(nd=5))
print("first modes [Hz]:", " ".join(f"{f:.3f}" for f in modes.frequencies))

# The same line as a Nastran SOL 106 deck (form-found dropper lengths included).
print("wrote", write_deck(model, out / "line.bdf", "sol106"))

# A Craig-Bampton body: the supports' and steady arms' vertical DOF as interface,
# fixed-interface modes to 100 Hz, attachment vectors where a pantograph loads the line
# (contact-wire points, both ends of every dropper) and the contact wire's exact
# tensioned-beam bending, as the full engine has it.
points = model.points
supports = points.node[np.isin(points.role, ["support", "steady_arm"])]
body = craig_bampton(model, static, interface_dofs(model, supports, (2,)), f_max=100.0,
                     attachment=interface_dofs(model, interaction_attachment(model), (2,)),
                     exact_contact_wire=True)
print(f"body: {body.size} coordinates ({len(body.interface_dofs)} interface DOF) for "
      f"{len(body.free_dofs)} free DOF")

# The EN 50318 pantograph at 250 km/h on the body (the line's contact wires and droppers
# as its track); statistics over the spans between the first and last run_in spans.
line = body_line(body, track_of(linearise(model, static)))
run = simulate(line, [Pan(read_pantograph("en50318"))],
               InteractionSettings(speed_kmh=250, run_in=run_in, run_out=run_in))
for row in en50318_check(statistics(run, 0)):
    print(f"{row['label']:<32} {row['value']:8.1f} {row['unit']:<3} "
          f"EN 50318 range {row['low']:g}-{row['high']:g}  {'in' if row['inside'] else 'OUT'}")
