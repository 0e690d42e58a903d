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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from catenary_io import atomic
from catenary_io.errors import CatenaryError, InputError, Problem
from converters import signals

if TYPE_CHECKING:
    import numpy as np

    from catenary_io.model import Model
    from converters.solve import SolveOutputs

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
    """One stage's record in ``run.json``: status, one-line summary, files, wall time [s]."""

    name: str
    status: str = "pending"
    summary: str = ""
    outputs: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass
class RunResult:
    folder: Path
    stages: list[Stage]


@dataclass(frozen=True)
class Project:
    """A checked project (:func:`read_project`): what the main job runs and writes.

    ``line`` is an example or preset name or a file relative to ``base``; ``pantographs``
    are ``NAME[@METRES_BEHIND]`` (a file resolved to an absolute path); ``speeds`` [km/h];
    ``fmax`` [Hz]; ``interaction_range`` ``[start, end]`` [m], ``"overlap"`` or None (the
    whole line); ``outputs`` the optional stages' outputs (keys of ``OUTPUTS``);
    ``max_coordinates`` the cap of a chain of bodies (None: one body)."""

    name: str
    line: str | None
    base: Path
    fmax: float | None
    pantographs: list[str]
    speeds: list[float]
    interaction_range: list[float] | str | None
    outputs: list[str]
    max_coordinates: int | None

    def __getitem__(self, key: str):
        """Read a setting by name, as from the mapping ``read_project`` once returned."""
        if key not in self.__dataclass_fields__:
            raise KeyError(key)
        return getattr(self, key)


def _load_line(spec: str, base: Path):
    """``(survey, model)`` of an example or preset name or a line file under ``base``."""
    from catenary_io.design import generate
    from catenary_io.formats import read_model
    from catenary_io.mesh import build_model, model_to_survey
    from catenary_io.presets import named_design

    design = named_design(spec)
    if design is not None:
        survey = generate(design)
        return survey, build_model(survey)
    model = read_model(base / spec)
    return model_to_survey(model), model


def read_project(path: str | Path | None) -> Project:
    """The project settings, every one checked up front (types, stated ranges, a line
    and pantographs that resolve, the interaction range inside the line where its length
    is known without meshing); ``None`` gives the built-in default project. Every
    problem names the project file and the line of its key; all are raised at once."""
    if path is None:
        return Project(name="default project (built-in La-Ka example)", line=DEFAULT_LINE,
                       base=Path.cwd(), fmax=DEFAULT_FMAX,
                       pantographs=list(DEFAULT_PANTOGRAPHS), speeds=list(DEFAULT_SPEEDS),
                       interaction_range="overlap", outputs=list(OUTPUTS),
                       max_coordinates=None)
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

    def settings(self) -> Project:
        for key in self.data:
            if key not in PROJECT_KEYS:
                self.bad(f"unknown key '{key}' (known: {', '.join(PROJECT_KEYS)})", key)
        name = self.data.get("name", Path(self.toml.src).stem)
        if not isinstance(name, str):
            self.bad("expected text (in quotes)", "name")
        line, extent = self._line()
        return Project(name=name, line=line, base=self.base, fmax=self._fmax(),
                       pantographs=self._pantographs(), speeds=self._speeds(),
                       interaction_range=self._range(extent), outputs=self._outputs(),
                       max_coordinates=self._cap())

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
        from catenary_io.presets import line_names, named_design

        design = named_design(spec)
        if design is not None:
            return spec, _design_extent(design)
        file = self.base / spec
        if not _is_file(file):
            self.bad(f"'{spec}' is neither an example or preset ({', '.join(line_names())}) nor a "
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


@dataclass
class RunContext:
    """What the stages made so far, for the later stages: the model, the solver's
    outputs, the report's pieces and the figures (section -> ``[(png, caption)]``)."""

    folder: Path
    stages: list[Stage] = field(default_factory=list)
    figures: dict[str, list[tuple[Path, str]]] = field(default_factory=dict)
    model: Model | None = None              # the line as loaded
    summary: dict | None = None             # catenary_io.summary.summarize(model)
    solved: SolveOutputs | None = None      # the solver stage's (its model form-found)
    frequencies: np.ndarray | None = None   # the solver's natural frequencies [Hz]
    reduction: dict | None = None        # the body's (or chain's) numeric checks
    interaction: dict | None = None      # statistics rows and a note, for the report
    en50318: dict | None = None          # converters.en50318.reference_case's report


@dataclass
class StageOutput:
    """A stage's one-line summary, the files it wrote and its figures for the report."""

    summary: str
    files: list
    figures: dict[str, list[tuple[Path, str]]] = field(default_factory=dict)


def model_stage(project: Project, ctx: RunContext) -> StageOutput:
    """The line: its survey file, the model summary (JSON and text)."""
    from catenary_io.summary import format_summary, summarize
    from catenary_io.survey import write_survey

    survey, ctx.model = _load_line(project.line, project.base)
    ctx.summary = summary = summarize(ctx.model)
    folder = ctx.folder
    out = [write_survey(survey, folder / "line.survey.csv"),
           atomic.write_text(folder / "model.json", json.dumps(summary, indent=2)),
           atomic.write_text(folder / "model.txt", format_summary(summary) + "\n")]
    return StageOutput(f"{summary['nodes']} nodes, {summary['elements']} elements, "
                       f"{summary['dof']} DOF, {len(summary['sections'])} sections", out)


def drawing_stage(project: Project, ctx: RunContext) -> StageOutput:
    """The elevation of the whole line and of its first spans, and the tension sections."""
    from converters.plots import plot_elevation, plot_sections, span_window

    model, folder = ctx.model, ctx.folder
    items = [
        (plot_elevation(model, folder / "elevation.png"), "elevation of the whole line"),
        (plot_elevation(model, folder / "elevation_first_spans.png",
                        x_range=span_window(model, 3), title=f"{model.name}: first spans"),
         "the first spans: wires, droppers and supports"),
        (plot_sections(model, folder / "sections.png"), "tension sections and overlaps")]
    return StageOutput(f"{len(items)} drawings", [p for p, _ in items], {"line": items})


def solver_stage(project: Project, ctx: RunContext) -> StageOutput:
    """Form-finding, the nonlinear static and the prestressed modes to ``fmax``."""
    from converters.plots import plot_mode_shapes
    from converters.solve import solve_line
    from solvers.modes import EigenRequest

    sdir = ctx.folder / "solver"
    ctx.solved = out = solve_line(ctx.model, sdir, form_find=True,
                                  eigen=EigenRequest(0.0, project.fmax))
    files = list(out.files)
    figures = {"static": [(sdir / "static_shape.png", "equilibrium against the target"),
                          (sdir / "dropper_forces.png", "dropper forces at equilibrium")]}
    if out.modes is not None and len(out.modes):
        ctx.frequencies = out.modes.frequencies
        figures["modes"] = [(sdir / "frequencies.png", "natural frequencies"),
                            (plot_mode_shapes(out.model, out.modes, sdir / "mode_shapes.png"),
                             "the first mode shapes")]
        files.append(sdir / "mode_shapes.png")
    r = out.formfinding.report
    return StageOutput(f"form-found to {r.max_deviation * 1e3:.3f} mm (was "
                       f"{r.initial_max_deviation * 1e3:.1f} mm), {len(out.modes)} modes "
                       f"0-{project.fmax:g} Hz", files, figures)


def reduction_stage(project: Project, ctx: RunContext) -> StageOutput:
    """The Craig-Bampton body of the solved line (or a chain of bodies under the cap)
    with its SID_FEM and MBDyn files."""
    from converters.reduce import reduce_line, summary

    solved, body_dir = ctx.solved, ctx.folder / "body"
    if project.max_coordinates:
        from converters.chain import chain_summary, reduce_line_chain

        chain = reduce_line_chain(solved.model, body_dir / "chain", project.max_coordinates,
                                  fmax=project.fmax, static=solved.static,
                                  full_modes=solved.modes, sid=True, mbdyn=True)
        ctx.reduction = _numbers(chain.checks)
        return StageOutput(chain_summary(chain),
                           sorted(str(p) for p in (body_dir / "chain").iterdir()))
    files = [body_dir / f"line_body{ext}" for ext in (".h5", ".sid", ".fem")]
    body = reduce_line(solved.model, files[0], fmax=project.fmax, static=solved.static,
                       full_modes=solved.modes, sid=files[1], mbdyn=files[2])
    ctx.reduction = _numbers(body.checks)
    return StageOutput(summary(body), files)


def _numbers(checks: dict) -> dict:
    """The scalar checks (the report's table)."""
    return {k: v for k, v in checks.items() if isinstance(v, int | float)}


def deck_stage(project: Project, ctx: RunContext) -> StageOutput:
    """Every Nastran deck variant of the form-found line (Nastran reproduces that
    equilibrium), with EIGRL to ``fmax`` except the linear one."""
    from catenary_io.bdf import VARIANTS, DeckSettings, write_deck

    model = ctx.solved.model if ctx.solved is not None else ctx.model
    out = [write_deck(model, ctx.folder / "decks" / f"{v}.bdf", v,
                      DeckSettings(eigrl=None if v == "linear" else (0.0, project.fmax, None)),
                      source=project.line) for v in VARIANTS]
    return StageOutput(f"{len(out)} Nastran decks", out)


def _interaction_settings(project: Project, line):
    """The first speed's settings over the project's interaction range."""
    from catenary_io.contact import InteractionSettings

    rng = project.interaction_range
    if rng == "overlap":
        rng = _overlap_range(line)
    start, end = (rng if rng else (None, None))
    return InteractionSettings(speed_kmh=project.speeds[0], start=start, end=end,
                               analysis=(start, end) if rng else None)


def interaction_stage(project: Project, ctx: RunContext) -> StageOutput:
    """The project's pantographs at its speeds on the solved line."""
    from converters.simulate import parse_pans, run_cases, run_line, write_case
    from solvers.dynamics import linearise

    line = linearise(ctx.solved.model, ctx.solved.static)
    pans = parse_pans(project.pantographs)
    cases = run_cases(line, pans, _interaction_settings(project, line), project.speeds)
    out, stats, figures = [], [], []
    for result, st in cases:
        speed = f"{result.settings.speed_kmh:g}"
        files = write_case(ctx.folder / "interaction", f"contact_{speed}kmh", result, st)
        out += files
        stats += st
        figures.append((files[1], f"contact force and uplift at {speed} km/h"))
    a, b = cases[0][0].analysis
    ctx.interaction = {
        "statistics": [s.as_dict() for s in stats],
        "note": f"analysis section {a:.1f}-{b:.1f} m; {stats[0].filter}; "
                + "; ".join(run_line(r) for r, _ in cases)}
    worst = max(stats, key=lambda s: s.std)
    return StageOutput(f"{len(cases)} speed(s) x {len(pans)} pantograph(s); highest sigma "
                       f"{worst.std:.1f} N ({worst.pantograph}, {worst.speed_kmh:g} km/h), "
                       f"mean {worst.mean:.1f} N", out, {"interaction": figures})


def en50318_stage(project: Project, ctx: RunContext) -> StageOutput:
    """The EN 50318:2002 reference case against its ranges."""
    from catenary_io.contact import InteractionSettings
    from converters.en50318 import reference_case

    folder = ctx.folder / "en50318"
    ctx.en50318 = rep = reference_case(InteractionSettings(speed_kmh=250), output=folder)
    pngs = [Path(f) for f in rep["files"] if f.endswith(".png")]
    out = atomic.write_text(folder / "en50318.txt", "\n".join(rep["lines"]) + "\n")
    return StageOutput(f"{rep['inside']} of 16 quantities inside the EN 50318:2002 ranges",
                       rep["files"] + [out],
                       {"en50318": [(p, f"reference case: {p.stem}") for p in pngs]})


def report_stage(project: Project, ctx: RunContext) -> StageOutput:
    """``report.html``: every earlier stage's record, numbers and figures on one page."""
    from converters.report import build_report

    report = {"title": f"{project.name}: {ctx.model.name}",
              "stages": [asdict(st) for st in ctx.stages if st.name != "report"],
              "figures": ctx.figures, "model": ctx.summary, "frequencies": ctx.frequencies,
              "reduction": ctx.reduction, "interaction": ctx.interaction,
              "en50318": ctx.en50318}
    path = build_report(ctx.folder / "report.html", report)
    n = sum(len(v) for v in ctx.figures.values())
    return StageOutput(f"report.html with {n} figures", [path])


# in order; "model", "drawings" and "solver" always run, the others by the project's outputs
STAGES = [("model", model_stage), ("drawings", drawing_stage), ("solver", solver_stage),
          ("reduction", reduction_stage), ("decks", deck_stage),
          ("interaction", interaction_stage), ("en50318", en50318_stage),
          ("report", report_stage)]
ALWAYS = ("model", "drawings", "solver")


def run_project(project: str | Path | None, folder: Path) -> RunResult:
    """Run every stage ``project`` (a project file, None for the default) asks for into
    ``folder``; ``run.json`` there records each stage as it starts and ends."""
    project = read_project(project)
    folder.mkdir(parents=True, exist_ok=True)
    atomic.remove_stale(folder)
    ctx = RunContext(folder)
    wanted = set(ALWAYS) | {OUTPUTS[o] for o in project.outputs}
    for name, fn in STAGES:
        if name in wanted:
            _run_stage(project, ctx, name, fn)
    _manifest(folder, project, ctx.stages)
    return RunResult(folder, ctx.stages)


def _run_stage(project: Project, ctx: RunContext, name: str, fn) -> None:
    """Run one stage, recording it in ``run.json`` as it starts and ends: ``done``,
    ``failed`` (a CatenaryError: raised again as :class:`StageFailed`) or ``interrupted``."""
    st = Stage(name, status="running")
    ctx.stages.append(st)
    _manifest(ctx.folder, project, ctx.stages)
    log.info("[%s] running", name)
    t0 = time.perf_counter()
    try:
        out = fn(project, ctx)
        st.summary, st.outputs = out.summary, [str(f) for f in out.files]
        signals.check()  # a SIGTERM swallowed inside a finalizer still stops the run
    except CatenaryError as exc:
        st.status, st.summary = "failed", str(exc)
        st.seconds = time.perf_counter() - t0
        _manifest(ctx.folder, project, ctx.stages)
        raise StageFailed(name, exc, RunResult(ctx.folder, ctx.stages)) from exc
    except BaseException:
        st.status = "interrupted"
        st.seconds = time.perf_counter() - t0
        _manifest(ctx.folder, project, ctx.stages)
        raise
    st.status = "done"
    for section, items in out.figures.items():
        ctx.figures.setdefault(section, []).extend(items)
    st.seconds = time.perf_counter() - t0
    _manifest(ctx.folder, project, ctx.stages)
    log.info("[%s] %s in %.1f s", name, st.summary, st.seconds)


def _manifest(folder: Path, project: Project, stages: list[Stage]) -> None:
    manifest = {"project": project.name, "line": project.line,
                "stages": [asdict(st) for st in stages]}
    atomic.write_text(folder / "run.json", json.dumps(manifest, indent=2, default=str))


class StageFailed(CatenaryError):
    """A stage of the main job failed; earlier outputs are complete."""

    def __init__(self, stage: str, cause: Exception, result: RunResult):
        super().__init__(f"stage '{stage}' failed: {cause} (earlier outputs kept in "
                         f"{result.folder})")
        self.result = result
