"""How the EN 50318:2002 reference case responds to the inputs the standard's secondary
sources leave open ([U] in catenary_io/presets.py). A study, not a calibration: the
toolkit's own run (``catenary en50318``) keeps the documented inputs.

    python examples/en50318_sensitivity.py            # about 3 minutes on 2 cores
    python examples/en50318_sensitivity.py --small    # 4 spans of 1 m elements, 250 km/h

``--small`` runs the same cases on a short, coarse line at one speed (what the tests run):
its statistics are not the reference case's.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.model import PointMasses
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.standards import en50318_check
from converters.en50318 import ELEMENT_LENGTH
from converters.simulate import prepare_line, run_cases


def _masses(model, kind, factor):
    m = model.masses
    keep = m.kind != kind if factor == 0 else np.ones(len(m), bool)
    mass = np.where(m.kind == kind, m.mass * factor, m.mass)
    return model.replace(masses=PointMasses(m.node[keep], mass[keep], m.kind[keep],
                                            m.label[keep]))


def cases(n_spans: int = 10, element_length: float = ELEMENT_LENGTH):
    base = en50318(n_spans).with_changes(element_length=element_length)
    model = build_model(generate(base))
    yield "documented inputs", model, {}
    yield "no dropper clamp masses", _masses(model, "dropper_clamp", 0.0), {}
    yield "steady arm 0 kg (no arm mass)", _masses(model, "steady_arm", 0.0), {}
    yield "steady arm 2 kg", _masses(model, "steady_arm", 2.0), {}
    yield "system height 1.0 m", build_model(generate(base.with_changes(system_height=1.0))), {}
    yield "system height 1.6 m", build_model(generate(base.with_changes(system_height=1.6))), {}
    yield "damping 0.005 at 0.5 and 10 Hz", model, {"damping_band": (0.5, 10.0)}
    yield "damping ratio 0.01", model, {"damping_ratio": 0.01}


def main(argv: list[str]) -> int:
    small = "--small" in argv
    pan = Pan(read_pantograph("en50318"))
    s = InteractionSettings(speed_kmh=250, run_in=1 if small else 4, run_out=1 if small else 4)
    speeds = [250.0] if small else [250.0, 300.0]
    keys = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm", "loss_percent")
    print(f"{'case':<34}{'km/h':>5} " + " ".join(f"{k:>9}" for k in keys) + "  inside")
    for name, model, opts in cases(4, 1.0) if small else cases():
        line = prepare_line(model, damping_ratio=opts.get("damping_ratio"))
        if "damping_band" in opts:
            from solvers.dynamics import rayleigh_coefficients

            line = replace(line, rayleigh=rayleigh_coefficients(0.005, *opts["damping_band"]))
        for _, stats in run_cases(line, [pan], s, speeds):
            st = stats[0]
            rows = en50318_check(st)
            print(f"{name:<34}{st.speed_kmh:5.0f} " + " ".join(
                f"{getattr(st, k):9.1f}" for k in keys) + f"  {sum(r['inside'] for r in rows)}/8",
                flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
