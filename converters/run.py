"""The main job: one command from a line (survey, design or built-in example) to results.

Stages run in order; each writes its outputs atomically, so a failure or a kill leaves
every earlier output complete (``run.json`` records each stage as it starts and ends):

``model``        load or generate the line, model checks, survey file and summary;
``drawings``     elevation (droppers, sections, overlaps) and tension-section plots;
``solver``       form-finding, nonlinear static, prestressed modes: OP2, HDF5, F06-like
                 summary, VTU and XDMF (results.xdmf + .xdmf.h5: modes as time steps), plots
                 (``solver/``);
``reduction``    the Craig-Bampton body of the same band (``body/``);
``decks``        the Nastran deck variants (``decks/``);
``interaction``  the pantographs at the project's speeds (``interaction/``);
``en50318``      the EN 50318:2002 reference case against its ranges (``en50318/``);
``report``       ``report.html``: one self-contained page with every figure.

A project file is TOML::

    name = "my study"
    line = "laka"              # an example or preset name, or a .csv/.toml/.bdf file
    fmax = 30                  # modes up to this frequency [Hz]
    pantographs = ["dsa380", "dsa380@200"]   # preset or TOML file, @ metres behind
    speeds = [200, 230]        # km/h
    interaction_range = [1000, 1400]   # where the rear pantograph runs [m]; or "overlap"
                                       # (the first overlap and a span either side)
    outputs = ["decks", "body", "interaction", "en50318", "report"]   # the default: all
    max_coordinates = 2000     # the body as a chain of bodies of at most this many
                               # coordinates each (a multibody code's cap); default: one body

The reduction stage writes the body (or the chain) with its consumers' files: our HDF5,
SID_FEM (SIMPACK) and MBDyn's ``.fem`` (and for a chain ``chain.json``).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from catenary_io import atomic
from catenary_io.errors import CatenaryError, InputError, Problem
from converters import signals

log = logging.getLogger(__name__)
DEFAULT_LINE = "laka"
PROJECT_KEYS = ("name", "line", "fmax", "pantographs", "speeds", "interaction_range",
                "outputs", "max_coordinates")
# optional stages by the output they make (model, drawings and solver always run)
OUTPUTS = {"body": "reduction", "decks": "decks", "interaction": "interaction",
           "en50318": "en50318", "report": "report"}
DEFAULT_FMAX = 5.0  # Hz: quick default; the seed used 0-30 Hz (set fmax = 30)
DEFAULT_PANTOGRAPHS = ("dsa380",)
DEFAULT_SPEEDS = (200.0,)  # km/h: the Re200 example's design speed
MAX_FMAX = 100.0  # Hz: pantograph models hold to 20-30 Hz, EN 50318 filters at 20 Hz
MAX_SPEED = 600.0  # km/h: above any railway's (the record is 574.8 km/h)
MAX_BEHIND = 1000.0  # m between pantographs: a train is at most about 400 m long
MAX_CAP = 1_000_000  # coordinates per body: far above any multibody code's (FEMBS: 2 000)


@dataclass
class Stage:
    name: str
    status: str = "pending"
    summary: str = ""
    outputs: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class RunResult:
    folder: Path
    stages: list[Stage]


def _load_line(spec: str, base: Path):
    from catenary_io.design import generate
    from catenary_io.formats import read_model
    from catenary_io.mesh import build_model
    from catenary_io.presets import EXAMPLES, PRESETS

    if spec in EXAMPLES:
        survey = generate(EXAMPLES[spec]())
        return survey, build_model(survey)
    if spec in PRESETS:
        survey = generate(PRESETS[spec]())
        return survey, build_model(survey)
    from catenary_io.mesh import model_to_survey

    model = read_model(base / spec)
    return model_to_survey(model), model


def read_project(path: str | Path | None) -> dict:
    """The project settings, every one checked up front (types, stated ranges, a line
    and pantographs that resolve, the interaction range inside the line where its length
    is known without meshing); ``None`` gives the built-in default project. Every
    problem names the project file and the line of its key; all are raised at once."""
    if path is None:
        return {"name": "default project (built-in La-Ka example)", "line": DEFAULT_LINE,
                "base": Path.cwd(), "fmax": DEFAULT_FMAX,
                "pantographs": list(DEFAULT_PANTOGRAPHS), "speeds": list(DEFAULT_SPEEDS),
                "interaction_range": "overlap", "outputs": list(OUTPUTS),
                "max_coordinates": None}
    from catenary_io.design_file import read_toml_located

    path = Path(path)
    toml = read_toml_located(path, "project file")
    check = _ProjectCheck(toml, path.parent)
    settings = check.settings()
    if check.problems:
        raise InputError(check.problems)
    return settings


class _ProjectCheck:
    """Reads a project file's keys into settings, collecting located problems."""

    def __init__(self, toml, base: Path):
        self.toml, self.base, self.data = toml, base, toml.data
        self.problems: list[Problem] = []

    def bad(self, message: str, *key) -> None:
        self.problems.append(self.toml.problem(message, *key))

    def settings(self) -> dict:
        for key in self.data:
            if key not in PROJECT_KEYS:
                self.bad(f"unknown key '{key}' (known: {', '.join(PROJECT_KEYS)})", key)
        name = self.data.get("name", Path(self.toml.src).stem)
        if not isinstance(name, str):
            self.bad("expected text (in quotes)", "name")
        line, extent = self._line()
        return {"name": name, "line": line, "base": self.base, "fmax": self._fmax(),
                "pantographs": self._pantographs(), "speeds": self._speeds(),
                "interaction_range": self._range(extent), "outputs": self._outputs(),
                "max_coordinates": self._cap()}

    def _cap(self) -> int | None:
        """The coordinate cap of a chain of bodies (None: one body)."""
        cap = self.data.get("max_coordinates")
        if cap is None:
            return None
        if isinstance(cap, bool) or not isinstance(cap, int) or not 10 <= cap <= MAX_CAP:
            self.bad(f"expected a whole number of coordinates, 10 to {MAX_CAP}, got {cap!r}",
                     "max_coordinates")
            return None
        return cap

    def _number(self, value, low: float, high: float, unit: str, *key) -> float | None:
        """``value`` as a float in (low, high], else None with a problem at ``key``."""
        from catenary_io.design import finite, shown

        if finite(value) and low < value <= high:
            return float(value)
        self.bad(f"expected a number above {low:g} and at most {high:g} {unit}, got "
                 f"{shown(value)}", *key)
        return None

    def _line(self) -> tuple[str | None, tuple[float, float] | None]:
        """The line spec, and the x range [m] of the line where it is known cheaply."""
        from catenary_io.formats import READERS
        from catenary_io.presets import EXAMPLES, PRESETS

        spec = self.data.get("line")
        if "line" not in self.data:
            first = min(self.toml.lines.values(), default=1)
            self.problems.append(Problem("missing key 'line' (an example, a preset, or a "
                                         ".csv/.toml/.bdf file)", self.toml.src, first,
                                         field="line"))
            return None, None
        if not isinstance(spec, str) or not spec.strip():
            self.bad("expected the name of an example or preset, or a file, in quotes",
                     "line")
            return None, None
        known = {**EXAMPLES, **PRESETS}
        if spec in known:
            return spec, _design_extent(known[spec]())
        file = self.base / spec
        if not _is_file(file):
            self.bad(f"'{spec}' is neither an example or preset ({', '.join(known)}) nor a "
                     f"file (looked for {file})", "line")
        elif file.suffix.lower() not in READERS:
            self.bad(f"'{spec}': unknown file type (known: {', '.join(READERS)})", "line")
        else:
            return spec, self._file_extent(file)
        return None, None

    def _file_extent(self, file: Path) -> tuple[float, float] | None:
        """Read a design or survey line file (its own problems join ours); a deck's
        length is not known before it is read in full (the model stage checks it)."""
        suffix = file.suffix.lower()
        try:
            if suffix == ".toml":
                from catenary_io.design_file import read_design

                return _design_extent(read_design(file))
            if suffix in (".csv", ".survey"):
                from catenary_io.survey import read_survey

                xs = [p.x for p in read_survey(file).points]
                return (min(xs), max(xs)) if xs else None
        except InputError as exc:
            self.problems += exc.problems
        return None

    def _fmax(self) -> float | None:
        return self._number(self.data.get("fmax", DEFAULT_FMAX), 0.0, MAX_FMAX, "Hz", "fmax")

    def _pantographs(self) -> list[str]:
        specs = self.data.get("pantographs", list(DEFAULT_PANTOGRAPHS))
        if isinstance(specs, str):
            specs = [specs]
        if not (isinstance(specs, list) and specs and all(isinstance(p, str) for p in specs)):
            self.bad("expected a list of pantograph names or files (NAME[@METRES_BEHIND])",
                     "pantographs")
            return []
        return [spec for spec in map(self._pantograph, specs) if spec is not None]

    def _pantograph(self, spec: str) -> str | None:
        """One ``NAME[@METRES]``: a file relative to the project (resolved, and read to
        check it) or a preset."""
        from catenary_io.pantograph import PRESET_FILES, read_pantograph

        name, at, behind = spec.partition("@")
        if at:
            try:
                distance = float(behind) if behind else 0.0
            except ValueError:
                distance = math.nan
            if not (math.isfinite(distance) and 0 <= distance <= MAX_BEHIND):
                self.bad(f"'{spec}': the distance behind the leading pantograph must be 0 to "
                         f"{MAX_BEHIND:g} m", "pantographs")
                return None
        file = self.base / name
        if _is_file(file):
            try:
                read_pantograph(file)
            except InputError as exc:
                self.bad(f"pantograph '{name}' cannot be used: {exc}", "pantographs")
                return None
            return f"{file.resolve()}{at}{behind}"
        if name in PRESET_FILES:
            return spec
        self.bad(f"pantograph '{name}' is neither a preset ({', '.join(PRESET_FILES)}) nor "
                 f"a file (looked for {file})", "pantographs")
        return None

    def _speeds(self) -> list[float]:
        speeds = self.data.get("speeds", list(DEFAULT_SPEEDS))
        if not isinstance(speeds, list):
            speeds = [speeds]
        if not speeds:
            self.bad("expected at least one speed [km/h]", "speeds")
        values = [self._number(v, 0.0, MAX_SPEED, "km/h", "speeds") for v in speeds]
        return [v for v in values if v is not None]

    def _range(self, extent: tuple[float, float] | None):
        rng = self.data.get("interaction_range")
        if rng is None or rng == "overlap":
            return rng
        if not (isinstance(rng, list) and len(rng) == 2):
            self.bad("expected [start, end] in metres or 'overlap'", "interaction_range")
            return None
        from catenary_io.design import finite

        low, high = extent if extent else (-math.inf, math.inf)
        if not (all(finite(v) for v in rng) and low <= rng[0] < rng[1] <= high):
            inside = f" inside the line, {low:g} to {high:g} m" if extent else ""
            self.bad(f"expected [start, end] with start < end{inside}, got {rng}",
                     "interaction_range")
            return None
        return [float(v) for v in rng]

    def _outputs(self) -> list[str]:
        outputs = self.data.get("outputs", list(OUTPUTS))
        if not isinstance(outputs, list) or any(o not in OUTPUTS for o in outputs):
            self.bad(f"outputs must be a list of {', '.join(OUTPUTS)}", "outputs")
            return []
        return outputs


def _is_file(path: Path) -> bool:
    """``path.is_file()``, False for a name the system cannot look up (too long)."""
    try:
        return path.is_file()
    except OSError:
        return False


def _design_extent(design) -> tuple[float, float]:
    """The x range [m] a design's line covers (its sections cover every span)."""
    xs = design.support_x
    return float(xs[0]), float(xs[-1])


def _overlap_range(line) -> tuple[float, float] | None:
    """The first overlap of two contact wires, with a span either side."""
    from solvers.interaction import span_bounds

    ws = sorted(line.wires, key=lambda w: w.x[0])
    for a, b in zip(ws, ws[1:], strict=False):
        lo, hi = max(a.x[0], b.x[0]), min(a.x[-1], b.x[-1])
        if hi > lo:
            bounds = span_bounds(line)
            before = bounds[bounds < lo - 1.0]
            after = bounds[bounds > hi + 1.0]
            return (float(before[-1]) if len(before) else lo,
                    float(after[0]) if len(after) else hi)
    return None


def run_project(project: str | Path | None, folder: Path) -> RunResult:
    """Run every stage for ``project`` into ``folder``."""
    settings = read_project(project)
    folder.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(folder)
    stages: list[Stage] = []
    state: dict = {"figures": {}}

    def stage(name, fn):
        st = Stage(name, status="running")
        stages.append(st)
        _manifest(folder, settings, stages)
        log.info("[%s] running", name)
        t0 = time.perf_counter()
        try:
            st.summary, st.outputs = fn()
            signals.check()  # a SIGTERM swallowed inside a finalizer still stops the run
            st.status = "done"
        except CatenaryError as exc:
            st.status = "failed"
            st.summary = str(exc)
            st.seconds = time.perf_counter() - t0
            _manifest(folder, settings, stages)
            raise StageFailed(name, exc, RunResult(folder, stages)) from exc
        except BaseException:
            st.status = "interrupted"
            st.seconds = time.perf_counter() - t0
            _manifest(folder, settings, stages)
            raise
        st.seconds = time.perf_counter() - t0
        _manifest(folder, settings, stages)
        log.info("[%s] %s in %.1f s", name, st.summary, st.seconds)

    def figures(section, items):
        state["figures"].setdefault(section, []).extend(items)
        return [p for p, _ in items]

    def model_stage():
        from catenary_io.summary import format_summary, summarize
        from catenary_io.survey import write_survey

        survey, model = _load_line(settings["line"], settings["base"])
        state["model"] = model
        summary = summarize(model)
        state["summary"] = summary
        out = [write_survey(survey, folder / "line.survey.csv"),
               atomic.write_text(folder / "model.json", json.dumps(summary, indent=2)),
               atomic.write_text(folder / "model.txt", format_summary(summary) + "\n")]
        return (f"{summary['nodes']} nodes, {summary['elements']} elements, "
                f"{summary['dof']} DOF, {len(summary['sections'])} sections",
                [str(p) for p in out])

    def drawing_stage():
        from converters.plots import plot_elevation, plot_sections, span_window

        model = state["model"]
        out = figures("line", [
            (plot_elevation(model, folder / "elevation.png"), "elevation of the whole line"),
            (plot_elevation(model, folder / "elevation_first_spans.png",
                            x_range=span_window(model, 3), title=f"{model.name}: first spans"),
             "the first spans: wires, droppers and supports"),
            (plot_sections(model, folder / "sections.png"), "tension sections and overlaps")])
        return f"{len(out)} drawings", [str(p) for p in out]

    def solve_stage():
        from converters.plots import plot_mode_shapes
        from converters.solve import solve_line
        from solvers.modes import EigenRequest

        out = solve_line(state["model"], folder / "solver", form_find=True,
                         eigen=EigenRequest(0.0, settings["fmax"]))
        state["solved"] = out
        files = [str(f) for f in out.files]
        sdir = folder / "solver"
        figures("static", [(sdir / "static_shape.png", "equilibrium against the target"),
                           (sdir / "dropper_forces.png", "dropper forces at equilibrium")])
        if out.modes is not None and len(out.modes):
            state["frequencies"] = out.modes.frequencies
            figures("modes", [(sdir / "frequencies.png", "natural frequencies"),
                              (plot_mode_shapes(out.model, out.modes, sdir / "mode_shapes.png"),
                               "the first mode shapes")])
            files.append(str(sdir / "mode_shapes.png"))
        r = out.formfinding.report
        return (f"form-found to {r.max_deviation * 1e3:.3f} mm (was "
                f"{r.initial_max_deviation * 1e3:.1f} mm), {len(out.modes)} modes "
                f"0-{settings['fmax']:g} Hz", files)

    def reduction_stage():
        from converters.reduce import reduce_line, summary

        solved = state["solved"]
        body_dir = folder / "body"
        if settings.get("max_coordinates"):
            from converters.chain import chain_summary, reduce_line_chain

            chain = reduce_line_chain(solved.model, body_dir / "chain",
                                      settings["max_coordinates"], fmax=settings["fmax"],
                                      static=solved.static, full_modes=solved.modes,
                                      sid=True, mbdyn=True)
            state["reduction"] = {k: v for k, v in chain.checks.items()
                                  if isinstance(v, int | float)}
            return chain_summary(chain), sorted(str(p) for p in (body_dir / "chain").iterdir())
        files = [body_dir / f"line_body{ext}" for ext in (".h5", ".sid", ".fem")]
        body = reduce_line(solved.model, files[0], fmax=settings["fmax"], static=solved.static,
                           full_modes=solved.modes, sid=files[1], mbdyn=files[2])
        state["reduction"] = {k: v for k, v in body.checks.items()
                              if isinstance(v, int | float)}
        return summary(body), [str(f) for f in files]

    def deck_stage():
        from catenary_io.bdf import VARIANTS, DeckSettings, write_deck

        # the form-found line the solver stage solved: Nastran reproduces that equilibrium
        model = state["solved"].model if "solved" in state else state["model"]
        out = [write_deck(model, folder / "decks" / f"{v}.bdf", v,
                          DeckSettings(eigrl=None if v == "linear" else
                                       (0.0, settings["fmax"], None)),
                          source=settings["line"]) for v in VARIANTS]
        return f"{len(out)} Nastran decks", [str(p) for p in out]

    def interaction_stage():
        from converters.simulate import parse_pans, run_cases, run_line, write_case
        from solvers.dynamics import linearise
        from solvers.interaction import InteractionSettings

        solved = state["solved"]
        line = linearise(solved.model, solved.static)
        rng = settings["interaction_range"]
        if rng == "overlap":
            rng = _overlap_range(line)
        start, end = (rng if rng else (None, None))
        base = InteractionSettings(speed_kmh=settings["speeds"][0], start=start, end=end,
                                   analysis=(start, end) if rng else None)
        pans = parse_pans(settings["pantographs"])
        cases = run_cases(line, pans, base, settings["speeds"])
        out, stats = [], []
        idir = folder / "interaction"
        for result, st in cases:
            stem = f"contact_{result.settings.speed_kmh:g}kmh"
            files = write_case(idir, stem, result, st)
            out += files
            stats += st
            figures("interaction", [(files[1], f"contact force and uplift at "
                                               f"{result.settings.speed_kmh:g} km/h")])
        a, b = cases[0][0].analysis
        state["interaction"] = {
            "statistics": [s.as_dict() for s in stats],
            "note": f"analysis section {a:.1f}-{b:.1f} m; {stats[0].filter}; "
                    + "; ".join(run_line(r) for r, _ in cases)}
        worst = max(stats, key=lambda s: s.std)
        return (f"{len(cases)} speed(s) x {len(pans)} pantograph(s); highest sigma "
                f"{worst.std:.1f} N ({worst.pantograph}, {worst.speed_kmh:g} km/h), mean "
                f"{worst.mean:.1f} N", [str(p) for p in out])

    def en50318_stage():
        from converters.en50318 import reference_case
        from solvers.interaction import InteractionSettings

        rep = reference_case(InteractionSettings(speed_kmh=250), output=folder / "en50318")
        state["en50318"] = rep
        pngs = [Path(f) for f in rep["files"] if f.endswith(".png")]
        figures("en50318", [(p, f"reference case: {p.stem}") for p in pngs])
        out = atomic.write_text(folder / "en50318" / "en50318.txt", "\n".join(rep["lines"]) + "\n")
        return (f"{rep['inside']} of 16 quantities inside the EN 50318:2002 ranges",
                rep["files"] + [str(out)])

    def report_stage():
        from converters.report import build_report

        ctx = {"title": f"{settings['name']}: {state['model'].name}",
               "stages": [st.__dict__ for st in stages if st.name != "report"],
               "figures": state["figures"], "model": state.get("summary"),
               "frequencies": state.get("frequencies"), "reduction": state.get("reduction"),
               "interaction": state.get("interaction"), "en50318": state.get("en50318")}
        path = build_report(folder / "report.html", ctx)
        n = sum(len(v) for v in state["figures"].values())
        return f"report.html with {n} figures", [str(path)]

    stage("model", model_stage)
    stage("drawings", drawing_stage)
    stage("solver", solve_stage)
    optional = {"reduction": reduction_stage, "decks": deck_stage,
                "interaction": interaction_stage, "en50318": en50318_stage,
                "report": report_stage}
    wanted = {OUTPUTS[o] for o in settings["outputs"]}
    for name, fn in optional.items():
        if name in wanted:
            stage(name, fn)
    _manifest(folder, settings, stages)
    return RunResult(folder, stages)


def _manifest(folder: Path, settings: dict, stages: list[Stage]) -> None:
    manifest = {"project": settings["name"], "line": settings["line"],
                "stages": [st.__dict__ for st in stages]}
    atomic.write_text(folder / "run.json", json.dumps(manifest, indent=2, default=str))


class StageFailed(CatenaryError):
    """A stage of the main job failed; earlier outputs are complete."""

    def __init__(self, stage: str, cause: Exception, result: RunResult):
        super().__init__(f"stage '{stage}' failed: {cause} (earlier outputs kept in "
                         f"{result.folder})")
        self.result = result
