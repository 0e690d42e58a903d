"""The solver's speed beside busy processes: thread policy on, and the old behaviour.

    python benchmarks/thread_load.py                 # the 2.2 km example, a few minutes
    python benchmarks/thread_load.py --line examples/single_section.survey.csv --quick

Times the 2.2 km La-Ka example's modal solve (the modes of the prestressed line, after
its nonlinear static solve; what ``catenary solve`` computes before it writes files)
idle, beside one busy process and beside two, each in a fresh process:

- ``policy``: the solver as it is (:mod:`solvers.threads`: one BLAS thread);
- ``old``: the libraries' default BLAS threads (``OPENBLAS_NUM_THREADS`` = the cores,
  which the policy leaves alone), how the solver ran before.

The busy processes are started here: a numpy matrix-multiply loop (one BLAS thread)
and a pure-Python loop, each ``nice 10`` in a session of its own, as another user's
compile would be (with Linux's autogroup scheduling, on here, ``nice`` only orders
processes within one session, so a niced process of another session still takes its
share), killed at the end. Then a short interaction sweep (EN 50318's catenary, coarse,
four speeds) with 2 and with 4 workers, as ``run_cases`` runs it now (capped at the
cores) and as it did (4 processes on however many cores).

Each figure comes with the 1-minute load average before it and the CPU other programs
used meanwhile (``others``, in cores: the machine's busy time from ``/proc/stat`` less
this benchmark's processes). Other users share the machine: a figure with others above
``--noisy`` cores is measured again (``--tries``) and the quietest kept.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

LINE = ROOT / "examples" / "laka_re200.survey.csv"
BLAS_ENV = ("CATENARY_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
            "MKL_NUM_THREADS", "BLIS_NUM_THREADS")
BUSY = {
    "matmul": "import numpy as np\na = np.random.rand(400, 400)\nwhile True:\n    a = a @ a\n"
              "    a /= np.abs(a).max()\n",
    "python": "x = 0\nwhile True:\n    x = (x * 31 + 7) % 1000003\n",
}
SPEEDS = (250.0, 270.0, 290.0, 310.0)


# ----------------------------------------------------------------- the measured work
def child_modes(line: str) -> dict:
    """In a fresh process: the static solve, then the modes (timed apart)."""
    from catenary_io.formats import read_model
    from solvers.modes import EigenRequest, solve_modes
    from solvers.statics import solve_static

    model = read_model(line)
    t0 = time.perf_counter()
    static = solve_static(model)
    t1 = time.perf_counter()
    modes = solve_modes(model, static, EigenRequest())
    t2 = time.perf_counter()
    return {"static_s": t1 - t0, "modes_s": t2 - t1, "modes": len(modes)}


def child_sweep(workers: int, old: bool) -> dict:
    """In a fresh process: prepare EN 50318's coarse line, then time the sweep alone."""
    from catenary_io.contact import InteractionSettings, Pan
    from catenary_io.pantograph import read_pantograph
    from converters import simulate
    from converters.en50318 import reference_model

    line = simulate.prepare_line(reference_model(0.5))
    pans = [Pan(read_pantograph("en50318"))]
    base = InteractionSettings(speed_kmh=SPEEDS[0], dt=1e-3, engine="full")
    t0 = time.perf_counter()
    if old:  # as run_cases did: ``workers`` processes whatever the cores
        from concurrent.futures import ProcessPoolExecutor
        from dataclasses import replace

        cases = [replace(base, speed_kmh=v) for v in SPEEDS]
        with ProcessPoolExecutor(max_workers=workers) as pool:
            list(pool.map(simulate._run_one, [line] * len(cases), [pans] * len(cases), cases))
        used = workers
    else:
        from solvers.threads import sweep_layout

        simulate.run_cases(line, pans, base, list(SPEEDS), workers=workers)
        used = sweep_layout(len(SPEEDS), workers).workers
    return {"sweep_s": time.perf_counter() - t0, "processes": used}


# ----------------------------------------------------------------- the machine's state
def _busy_ticks() -> int:
    """Busy CPU time of the whole machine [clock ticks] (``/proc/stat``, all but idle
    and iowait)."""
    f = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    return sum(f) - f[3] - f[4]


def _proc_ticks(pids) -> int:
    """CPU time of the processes ``pids`` so far [clock ticks] (all their threads)."""
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])
        except (OSError, IndexError, ValueError):
            pass
    return total


@dataclass
class Figure:
    scenario: str
    policy: str
    seconds: float
    load_before: float
    others: float  # CPU other programs used meanwhile [cores]
    extra: dict


def measure(scenario: str, policy: str, argv: list[str], env: dict, busy_pids) -> Figure:
    """Run this script as a child with ``argv``; its JSON answer with the load."""
    hz = os.sysconf("SC_CLK_TCK")
    load = os.getloadavg()[0]
    ticks, busy = _busy_ticks(), _proc_ticks(busy_pids)
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, __file__, *argv], env=env, cwd=ROOT,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if run.returncode:
        raise SystemExit(f"child {argv} failed:\n{run.stderr[-2000:]}")
    ru2 = resource.getrusage(resource.RUSAGE_CHILDREN)
    child = (ru2.ru_utime - ru.ru_utime) + (ru2.ru_stime - ru.ru_stime)
    ours = child * hz + (_proc_ticks(busy_pids) - busy)
    others = max(0.0, (_busy_ticks() - ticks - ours) / hz / wall)
    data = json.loads(run.stdout.strip().splitlines()[-1])
    seconds = data.pop("modes_s", None) or data.pop("sweep_s")
    return Figure(scenario, policy, seconds, load, others, data)


def quietest(tries: int, noisy: float, *args) -> Figure:
    best = None
    for k in range(tries):
        fig = measure(*args)
        print(f"  {fig.scenario:<9} {fig.policy:<7} {fig.seconds:7.1f} s  load "
              f"{fig.load_before:4.2f}  others {fig.others:4.2f} cores"
              + ("" if fig.others <= noisy or k == tries - 1 else "  (noisy: again)"),
              flush=True)
        if best is None or fig.others < best.others:
            best = fig
        if fig.others <= noisy:
            break
    return best


# ----------------------------------------------------------------- busy neighbours
def start_busy(kind: str) -> subprocess.Popen:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-c", BUSY[kind]], env=env,
                            start_new_session=True, preexec_fn=lambda: os.nice(10),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def stop_all(procs) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def environments() -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in BLAS_ENV}
    from solvers.threads import cores

    return {"policy": clean, "old": dict(clean, OPENBLAS_NUM_THREADS=str(cores()))}


# ----------------------------------------------------------------- the report
def modal_table(figs: list[Figure]) -> list[str]:
    """One row a figure: its time, against the same threads idle and against the policy
    beside the same neighbours."""
    def ratio(f, **match):
        ref = [g.seconds for g in figs if all(getattr(g, k) == v for k, v in match.items())]
        return f"{f.seconds / ref[0]:.2f}" if ref else "-"

    rows = [f"{'neighbours':<10} {'BLAS threads':<13} {'modes [s]':>9} {'x idle':>7} "
            f"{'x policy':>9} {'load1':>6} {'others':>7}"]
    for f in figs:
        rows.append(f"{f.scenario:<10} {f.policy:<13} {f.seconds:9.1f} "
                    f"{ratio(f, scenario='idle', policy=f.policy):>7} "
                    f"{ratio(f, scenario=f.scenario, policy='policy'):>9} "
                    f"{f.load_before:6.2f} {f.others:7.2f}")
    return rows


def sweep_table(figs: list[Figure]) -> list[str]:
    rows = [f"{'--workers':>9} {'run_cases':<10} {'processes':>9} {'sweep [s]':>9} "
            f"{'load1':>6} {'others':>7}"]
    for f in figs:
        rows.append(f"{f.scenario:>9} {f.policy:<10} {f.extra['processes']:9d} "
                    f"{f.seconds:9.1f} {f.load_before:6.2f} {f.others:7.2f}")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--line", default=str(LINE), help="survey or model file (default: the "
                    "2.2 km La-Ka example)")
    ap.add_argument("--tries", type=int, default=3, help="measurements of a noisy figure")
    ap.add_argument("--noisy", type=float, default=0.3, help="others' CPU [cores] above "
                    "which a figure is measured again")
    ap.add_argument("--quick", action="store_true", help="no sweep")
    ap.add_argument("--policies", default="policy,old", help="which of policy,old to time")
    ap.add_argument("--neighbours", type=int, default=2, choices=[0, 1, 2],
                    help="up to how many busy processes (0: idle only)")
    ap.add_argument("--child", choices=["modes", "sweep"], help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--old", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child == "modes":
        print(json.dumps(child_modes(a.line)))
        return 0
    if a.child == "sweep":
        print(json.dumps(child_sweep(a.workers, a.old)))
        return 0

    from solvers.threads import cores

    envs = environments()
    print(f"{cores()} cores; {Path(a.line).name}; load average {os.getloadavg()}")
    busy: list[subprocess.Popen] = []
    modal, sweeps = [], []
    try:
        signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
        scenarios = (("idle", None), ("+1 busy", "matmul"), ("+2 busy", "python"))
        for scenario, kind in scenarios[:a.neighbours + 1]:
            if kind:
                busy.append(start_busy(kind))
                time.sleep(2.0)
            pids = [p.pid for p in busy]
            for policy in a.policies.split(","):
                modal.append(quietest(a.tries, a.noisy, scenario, policy,
                                      ["--child", "modes", "--line", a.line], envs[policy],
                                      pids))
        stop_all(busy)
        if not a.quick:
            for workers, policy in ((2, "now"), (4, "now"), (4, "old")):
                argv_ = ["--child", "sweep", "--workers", str(workers)] + \
                    (["--old"] if policy == "old" else [])
                sweeps.append(quietest(a.tries, a.noisy, str(workers), policy, argv_,
                                       envs["policy"], []))
    finally:
        stop_all(busy)
    print()
    print("\n".join(modal_table(modal)))
    if sweeps:
        print()
        print("\n".join(sweep_table(sweeps)))
    print(f"\nload average at the end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
