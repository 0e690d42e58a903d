"""Interaction speed: the EN 50318 reference case at 300 km/h against real time.

    python benchmarks/interaction_benchmark.py          # default and coarse settings

Prints, per setting: engine, mesh (element length, DOF), modes kept, time step and steps,
the set-up (form-finding, linearisation; and for the modal engine the modes and the
residual flexibility), the wall time of the time loop, the simulated time and the ratio
simulated / loop wall time (the peer is real time; target of issue 8: at least 10 on one
core), and the contact-force statistics against the full engine on the converged setting
(0.25 m, 0.5 ms). The time loop runs on one core (one BLAS thread); the set-up uses the
machine's BLAS threads. Both engines' loops are compiled (numba), once before timing (or
loaded from numba's cache); that time is printed too.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# (name, engine, element length [m], dt [s], modal cut-off [Hz])
SETTINGS = (("full, converged", "full", 0.25, 5e-4, None),
            ("modal 80 Hz", "modal", 0.25, 5e-4, 80.0),
            ("modal 100 Hz", "modal", 0.25, 5e-4, 100.0),
            ("full, coarse", "full", 0.5, 1e-3, None),
            ("modal 80 Hz, coarse", "modal", 0.5, 1e-3, 80.0))


def _compile_seconds() -> float:
    """Compile both engines' loops on a tiny line (or load them from numba's cache)."""
    from catenary_io.contact import InteractionSettings, Pan
    from catenary_io.pantograph import read_pantograph
    from solvers.dynamics import linearise
    from solvers.interaction import simulate
    from solvers.statics import solve_static
    from tests.lines import straight_wire

    t0 = time.perf_counter()
    m = straight_wire(20.0, 10e3, h=1.0)
    line = linearise(m, solve_static(m))
    for engine in ("full", "modal"):
        simulate(line, [Pan(read_pantograph("en50318"))],
                 InteractionSettings(speed_kmh=100, dt=1e-3, engine=engine, f_cut=50,
                                     run_in=0, run_out=0))
    return time.perf_counter() - t0


def main() -> int:
    from catenary_io.contact import InteractionSettings, Pan
    from catenary_io.pantograph import read_pantograph
    from converters.en50318 import reference_model
    from converters.simulate import prepare_line
    from solvers.dynamics import Integrator, ModalEngine
    from solvers.interaction import simulate
    from solvers.statistics import statistics

    print(f"time loops compiled or loaded in {_compile_seconds():.1f} s")
    pan = Pan(read_pantograph("en50318"))
    print(f"{'setting':<21}{'h [m]':>6}{'DOF':>7}{'modes':>7}{'dt [ms]':>8}{'steps':>7}"
          f"{'setup [s]':>10}{'loop [s]':>9}{'sim [s]':>8}{'sim/loop':>9}"
          f"{'sigma [N]':>10}{'d_mean':>8}{'d_sigma':>8}{'d_max':>8}{'d_min':>8}")
    lines, ref = {}, None
    for name, engine, h, dt, f_cut in SETTINGS:
        t0 = time.perf_counter()
        if h not in lines:
            lines[h] = prepare_line(reference_model(h))
        line = lines[h]
        s = InteractionSettings(speed_kmh=300, dt=dt, run_in=4, run_out=4, engine=engine,
                                f_cut=f_cut or 80.0)
        eng = ModalEngine(line, Integrator(dt, s.alpha), f_cut) if engine == "modal" else None
        setup = time.perf_counter() - t0
        r = simulate(line, [pan], s, engine=eng)
        i = r.info
        setup += i["setup_s"]
        st = statistics(r)
        ref = ref or st

        modes = str(i["modes"]) if i["modes"] else "-"
        print(f"{name:<21}{h:6.3g}{line.n:7d}{modes:>7}{dt * 1e3:8.3g}{i['steps']:7d}"
              f"{setup:10.2f}{i['wall_s']:9.2f}{i['simulated_s']:8.2f}"
              f"{i['simulated_s'] / i['wall_s']:9.2f}{st.std:10.2f}"
              + "".join(f"{100 * (getattr(st, k) - getattr(ref, k)) / ref.mean:7.2f}%"
                        for k in ("mean", "std", "max", "min")), flush=True)
    print("d_*: difference to the first row in % of its mean force; "
          "target: sim/loop >= 10 on one core")
    return 0


if __name__ == "__main__":
    sys.exit(main())
