"""The 2.2 km example's overlap run on its chain of bodies against the full engine.

    python benchmarks/chain_interaction.py               # DSA380 at 200 km/h across the
                                                         # first overlap, the body recipe
    python benchmarks/chain_interaction.py --fmax 30 --f-cut 75 --cubic   # session 9's
                                           # chain: modes to 75 Hz, cubic bending

Measured (2026-12-17, idle, load 1.2 on 2 cores), the defaults: the body recipe of the
README (modes to 100 Hz, attachment vectors at both ends of every dropper, the contact
wire's exact tensioned-beam bending), the chain's modes below 100 Hz plus the others'
residual flexibility. 7 bodies, 10 831 coordinates (largest 1 849), against the full
engine (38 830 DOF) over 128-448 m: mean -0.00 %, sigma -0.47 %, statistical max -0.19 %
and min +0.87 %, max +1.88 %, min -2.33 %, uplift -0.03 %; 2.8-3.2 s against 4.3-5.8 s
per simulated second (three runs). Set-up: 42-50 s of reduction, then 192 s for the
chain's engine, 150-170 s of it the dense eigensolve of its 10 831 coordinates (1 706 s with
LAPACK's subset driver before, see solvers/body_engine.py).
Session 9's chain (modes to 75 Hz, cubic bending, 8 228 coordinates; load 3-10): min
+8.8 %, statistical min +3.0 %, sigma -1.6 %, the others within 1.3 %.

The line is form-found once (cached, not timed). The full engine runs the linearised line
(every free DOF, banded). The chain is the line cut into Craig-Bampton bodies of at most
2 000 coordinates (modes to 2.5 x fmax, interface at supports and steady arms, attachment
vectors at the contact wire's survey points and at both ends of every dropper), joined at
its cuts; the pantograph runs on it through the line's track (solvers/body_engine.py),
in the chain's modes below ``--f-cut`` plus the others' residual flexibility. Prints the
EN 50318 quantities of both with their relative differences, the set-up (reduction,
modes) and the time per simulated second side by side, and the load average.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
QUANTITIES = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm")


def _rel(st, ref, q: str) -> float:
    return 100 * (getattr(st, q) / getattr(ref, q) - 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmax", type=float, default=40.0)
    ap.add_argument("--f-cut", type=float, default=100.0)
    ap.add_argument("--speed", type=float, default=200.0)
    ap.add_argument("--cap", type=int, default=2000)
    ap.add_argument("--cubic", action="store_true",
                    help="reduce with cubic contact-wire bending instead of the exact "
                         "tensioned-beam element")
    args = ap.parse_args()

    from chain_benchmark import _line

    from catenary_io.contact import InteractionSettings, Pan
    from catenary_io.pantograph import read_pantograph
    from converters.run import _overlap_range
    from solvers.body_engine import body_line, interaction_attachment, track_of
    from solvers.chain import reduce_chain
    from solvers.dynamics import linearise
    from solvers.interaction import make_engine, simulate
    from solvers.statistics import statistics

    cache = Path(tempfile.gettempdir()) / "catenary-bench-laka.pkl"
    model, static = _line("laka", cache)
    t0 = time.perf_counter()
    line = linearise(model, static)
    t_lin = time.perf_counter() - t0
    start, end = _overlap_range(line)
    s = InteractionSettings(speed_kmh=args.speed, start=start, end=end, analysis=(start, end))
    pans = [Pan(read_pantograph("dsa380"))]
    rows = {}

    t0 = time.perf_counter()
    engine = make_engine(line, s)
    setup = time.perf_counter() - t0 + t_lin
    r = simulate(line, pans, s, engine=engine)
    rows["full engine"] = (statistics(r, 0), setup, r)

    pts = model.points
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    t0 = time.perf_counter()
    chain = reduce_chain(model, static, 2.5 * args.fmax, args.cap, interface_nodes=sup,
                         attachment_nodes=interaction_attachment(model),
                         exact_contact_wire=not args.cubic)
    t_red = time.perf_counter() - t0
    t0 = time.perf_counter()
    bl = body_line(chain, track_of(line), name="La-Ka chain")
    cs = s.__class__(**{**s.__dict__, "engine": "modal", "f_cut": args.f_cut})
    engine = make_engine(bl, cs)
    setup = time.perf_counter() - t0
    r = simulate(bl, pans, cs, engine=engine)
    rows[f"chain ({len(chain.bodies)} bodies, {chain.size} coords)"] = (statistics(r, 0),
                                                                       setup, r)
    print(f"La-Ka 2.2 km, DSA380 at {args.speed:g} km/h over {start:.0f}-{end:.0f} m; chain "
          f"reduced in {t_red:.1f} s (cap {args.cap}, modes to {2.5 * args.fmax:g} Hz, "
          f"largest body {max(b.size for b in chain.bodies)}); load "
          f"{os.getloadavg()[0]:.1f}")
    ref = next(iter(rows.values()))[0]
    print(f"{'run':<34}" + "".join(f"{q:>16}" for q in QUANTITIES)
          + f"{'setup s':>9}{'s/sim s':>9}{'size':>8}")
    for name, (st, setup, r) in rows.items():
        cells = "".join(f"{getattr(st, q):8.2f}({_rel(st, ref, q):+5.2f}%)" for q in QUANTITIES)
        per = r.info["wall_s"] / r.info["simulated_s"]
        print(f"{name:<34}{cells}{setup:9.1f}{per:9.2f}{r.info['dof']:8d}")


if __name__ == "__main__":
    main()
