"""Interaction runs from the command line: line preparation, speed sweeps, outputs.

A line is prepared once (form-finding when the model has target geometry, else the
nonlinear static solve; then the linearisation), and every speed of a sweep reuses it. A
sweep runs its cases in parallel processes on this machine, or on a Dask cluster when a
scheduler address is given (``pip install 'catenary-toolkit[cluster]'``). Never more
processes x BLAS threads than cores (:func:`solvers.threads.sweep_layout`): a worker runs
one case at a time with one BLAS thread, and ``--workers`` above the cores is capped.

Outputs per case (``<name>_<speed>kmh``): an HDF5 file of the time histories, a PNG of
the contact force and the uplift, and a JSON of the statistics.
"""

from __future__ import annotations

import json
import logging
import re
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from catenary_io import atomic
from catenary_io.contact import InteractionResult, InteractionSettings, Pan
from catenary_io.errors import InputError, Problem
from catenary_io.model import Model
from catenary_io.pantograph import read_pantograph
from solvers import threads
from solvers.dynamics import LinearLine, linearise
from solvers.engine import InteractionLine
from solvers.interaction import make_engine, simulate
from solvers.statistics import ContactStatistics, lowpass, statistics

log = logging.getLogger(__name__)


def prepare_line(model: Model, *, damping_ratio: float | None = None) -> LinearLine:
    """Static equilibrium (form-found when the model has targets) and linearisation."""
    from solvers.formfinding import equilibrium

    t0 = time.perf_counter()
    model, static = equilibrium(model)
    line = linearise(model, static, damping_ratio=damping_ratio)
    log.info("line %s prepared in %.1f s (%d free DOF)", model.name, time.perf_counter() - t0,
             line.n)
    return line


def parse_pans(specs: tuple[str, ...] | list[str]) -> list[Pan]:
    """``NAME[@DISTANCE]``: a preset or TOML file, DISTANCE [m] behind the leading one."""
    pans = []
    for spec in specs:
        name, _, dist = spec.partition("@")
        try:
            behind = float(dist) if dist else 0.0
        except ValueError:
            raise InputError(Problem(f"'{spec}': expected PANTOGRAPH[@METRES_BEHIND]",
                                     field="pantograph")) from None
        pans.append(Pan(read_pantograph(name), behind, label=f"{Path(name).stem}@{behind:g}m"
                        if len(specs) > 1 else ""))
    return pans


def parse_speeds(values: tuple[str, ...] | list[str]) -> list[float]:
    """Speeds [km/h]: numbers or ranges ``START:STOP:STEP`` (STOP included)."""
    out = []
    for v in values:
        m = re.fullmatch(r"\s*([\d.]+)\s*:\s*([\d.]+)\s*:\s*([\d.]+)\s*", v)
        try:
            if m:
                a, b, step = map(float, m.groups())
                if step <= 0 or b < a:
                    raise ValueError
                out += list(np.round(np.arange(a, b + 1e-9 * max(b, 1), step), 9))
            else:
                out.append(float(v))
        except ValueError:
            raise InputError(Problem(f"'{v}': expected a speed in km/h or START:STOP:STEP",
                                     field="--speed")) from None
    if not out or any(s <= 0 for s in out):
        raise InputError(Problem("speeds must be positive", field="--speed"))
    return out


@dataclass
class Case:
    speed_kmh: float
    result: InteractionResult
    stats: list[ContactStatistics]
    files: list[Path]


def _run_one(line: InteractionLine, pans: list[Pan], settings: InteractionSettings, engine=None):
    result = simulate(line, pans, settings, engine=engine)
    return result, [statistics(result, i) for i in range(len(pans))]


def _run_on_worker(line: InteractionLine, pans: list[Pan], settings: InteractionSettings,
                   blas_threads: int):
    """A case on a Dask worker: its task threads share the process, so the BLAS limit is
    the process's, set once rather than around each case (one case ending would restore
    it under another)."""
    threads.pin_worker(blas_threads)
    return _run_one(line, pans, settings)


def _pool(layout: threads.SweepLayout) -> ProcessPoolExecutor:
    """The sweep's worker processes, each with ``layout.threads`` BLAS threads."""
    return ProcessPoolExecutor(max_workers=layout.workers, initializer=threads.pin_worker,
                               initargs=(layout.threads,))


def run_cases(line: InteractionLine, pans: list[Pan], settings: InteractionSettings,
              speeds: list[float], *, workers: int | None = None,
              scheduler: str | None = None):
    """``[(result, stats)]`` per speed: in this process for one speed, else in parallel
    (processes here, or the Dask cluster at ``scheduler``). With an engine in modes (the
    modal engine, or any on a reduced body or chain) and no scheduler the speeds share one
    engine and run here, one after the other: its set-up (the modes) is most of the cost
    and its compiled loop takes about a second a speed."""
    cases = [replace(settings, speed_kmh=float(v)) for v in speeds]
    if line.in_modes(settings.engine) and not scheduler and len(cases) > 1:
        engine = make_engine(line, settings)
        return [_run_one(line, pans, c, engine) for c in cases]
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("a Dask scheduler was given but dask.distributed is not "
                             "installed (pip install 'catenary-toolkit[cluster]')") from None
        client = scheduler if not isinstance(scheduler, str) else Client(scheduler)
        try:
            line_f = client.scatter(line, broadcast=True)
            per_task = threads.user_threads() or threads.LATENCY_BOUND
            futures = [client.submit(_run_on_worker, line_f, pans, c, per_task, pure=False)
                       for c in cases]
            return client.gather(futures)
        finally:
            if isinstance(scheduler, str):
                client.close()
    layout = threads.sweep_layout(len(cases), workers)
    if layout.workers == 1:
        return [_run_one(line, pans, c) for c in cases]
    pool = _pool(layout)
    try:
        out = list(pool.map(_run_one, [line] * len(cases), [pans] * len(cases), cases))
    except BaseException:
        # interrupted (or a case failed): stop the other cases now, not when they end
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return out


def write_case(folder: Path, stem: str, result: InteractionResult,
               stats: list[ContactStatistics]) -> list[Path]:
    """HDF5 time histories, a PNG and a JSON of the statistics (all atomic)."""
    from catenary_io.contact import InteractionRecord
    from catenary_io.interaction_file import write_interaction
    from converters.plots import plot_interaction

    atomic.output_folder(folder)  # and the temporaries a killed earlier run left
    filtered = [lowpass(p.force, result.settings.dt, result.settings.filter_hz)
                for p in result.pans]
    record = InteractionRecord(result, tuple(stats), tuple(filtered))
    files = [write_interaction(folder / f"{stem}.h5", record),
             plot_interaction(folder / f"{stem}.png", result, filtered),
             atomic.write_text(folder / f"{stem}.json", json.dumps(
                 {"settings": asdict(result.settings), "info": result.info,
                  "statistics": [s.as_dict() for s in stats]}, indent=2, default=float))]
    return files


def stats_table(stats: list[ContactStatistics]) -> list[str]:
    """Text lines: one row per pantograph and speed."""
    head = (f"{'pantograph':<28} {'km/h':>6} {'Fm':>7} {'sigma':>7} {'Fm+3s':>7} {'Fm-3s':>7} "
            f"{'max':>7} {'min':>7} {'uplift':>7} {'loss%':>6}")
    rows = [head]
    for s in stats:
        rows.append(f"{s.pantograph[:28]:<28} {s.speed_kmh:6.0f} {s.mean:7.1f} {s.std:7.1f} "
                    f"{s.stat_max:7.1f} {s.stat_min:7.1f} {s.max:7.1f} {s.min:7.1f} "
                    f"{s.uplift_mm:6.1f}mm {s.loss_percent:6.2f}")
    return rows


def run_line(result: InteractionResult) -> str:
    """One line on what a run cost: steps, model size, wall time against simulated time."""
    i = result.info
    size = f"{i['dof']} {'DOF' if i['engine'] == 'full' else 'modes'}"
    return (f"{result.settings.speed_kmh:g} km/h: {i['steps']} steps of {i['dt'] * 1e3:g} ms, "
            f"{size}, {i['wall_s']:.1f} s wall for {i['simulated_s']:.2f} s simulated")


def load_body(path: Path):
    """A reduced body file (with its ``/track``) or a chain folder (``chain.json`` and
    ``track.h5``) as the :class:`solvers.body_engine.BodyLine` a pantograph runs on."""
    from catenary_io.track import read_track
    from solvers.body_engine import body_line

    if path.is_dir():
        from catenary_io.chain_file import TRACK_FILE, read_chain

        chain = read_chain(path)
        return body_line(chain, read_track(path / TRACK_FILE), name=str(path))
    from catenary_io.flexbody import read_body

    body = read_body(path)
    if not body.checks.get("attachment", 0):
        log.warning("%s has no attachment vectors: a contact between its modes' reach is "
                    "too stiff (EN 50318 at 250 km/h, modes to 50 Hz: sigma of the contact "
                    "force 39 %% above the full engine's); reduce with --attachment "
                    "dropper,steady_arm", path)
    return body_line(body, read_track(path), name=str(path))


def is_body(catenary: str) -> bool:
    """Whether ``catenary`` names a reduced body file or a chain folder."""
    from catenary_io.hdf5 import file_format

    p = Path(catenary)
    if p.is_dir():
        return (p / "chain.json").is_file()
    return p.suffix.lower() in (".h5", ".hdf5") and p.is_file() and \
        file_format(p) == "catenary-flexbody"


def load_line(catenary: str, *, element_length: float | None = None) -> InteractionLine:
    """The linearised line of ``catenary`` (a file or preset name; a body file or a chain
    folder: the body it holds, see :func:`load_body`); ``element_length`` remeshes a
    preset."""
    from catenary_io.formats import read_model

    if is_body(catenary):
        if element_length:
            raise InputError(Problem("a reduced body has its mesh", str(catenary),
                                     field="--element-length"))
        return load_body(Path(catenary))
    if element_length:
        from catenary_io.design import generate
        from catenary_io.mesh import build_model
        from catenary_io.presets import line_names, named_design

        design = None if Path(catenary).exists() else named_design(catenary)
        if design is None:
            raise InputError(Problem("applies to a named catenary "
                                     f"({', '.join(line_names())}); a survey file has its "
                                     "mesh", field="--element-length"))
        model = build_model(generate(design.with_changes(element_length=element_length)))
    else:
        model = read_model(catenary)
    return prepare_line(model)


@dataclass
class Sweep:
    """A sweep's cases ``[(result, stats)]`` and the files written."""

    cases: list
    files: list[Path]

    @property
    def stats(self) -> list[ContactStatistics]:
        return [s for _, st in self.cases for s in st]


def sweep(catenary: str, pans: list[Pan], settings: InteractionSettings,
          speeds: list[float], *, element_length: float | None = None,
          workers: int | None = None, scheduler: str | None = None,
          output: Path | None = None) -> Sweep:
    """``catenary simulate``: every speed on ``catenary``, with outputs in ``output``."""
    line = load_line(catenary, element_length=element_length)
    cases = run_cases(line, pans, settings, speeds, workers=workers, scheduler=scheduler)
    out = Sweep(cases, [])
    if output:
        from converters.plots import plot_sweep

        stem = Path(catenary).stem
        for result, st in cases:
            out.files += write_case(output, f"{stem}_{result.settings.speed_kmh:g}kmh",
                                    result, st)
        if len(cases) > 1:
            out.files.append(plot_sweep(output / f"{stem}_sweep.png", out.stats))
    return out


def sweep_json(outcome: Sweep) -> dict:
    return {"statistics": [s.as_dict() for s in outcome.stats],
            "runs": [r.info for r, _ in outcome.cases],
            "files": [str(f) for f in outcome.files]}


def sweep_text(outcome: Sweep) -> list[str]:
    """The statistics table, the analysis section, one line per run and the files."""
    lines = stats_table(outcome.stats)
    a, b = outcome.cases[0][0].analysis
    lines.append(f"analysis section {a:.1f}-{b:.1f} m; {outcome.stats[0].filter}")
    lines += [run_line(r) for r, _ in outcome.cases]
    if outcome.files:
        lines.append(f"wrote {len(outcome.files)} files to {outcome.files[0].parent}")
    return lines

