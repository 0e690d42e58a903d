"""The ``catenary`` command: a thin click layer, one command -> one library call.

User mistakes (any :class:`catenary_io.errors.CatenaryError`) print one line on stderr
and exit with status 1; click usage errors exit with 2.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import click
import numpy as np

from catenary_io import __version__
from catenary_io.errors import CatenaryError

log = logging.getLogger("catenary")


def json_text(data) -> str:
    """``data`` as JSON (RFC 8259, which has no NaN or Infinity): a number that is not
    finite becomes null, and ``non_finite`` (added at the top) lists where, as JSON
    pointers, with what it was ("nan", "inf", "-inf"), so a reader knows the null is not
    a missing value. Numpy scalars and arrays become numbers and lists."""
    found: dict[str, str] = {}

    def clean(value, where: str):
        if isinstance(value, np.ndarray | np.generic):
            value = value.tolist()
        if isinstance(value, dict):
            return {k: clean(v, f"{where}/{str(k).replace('~', '~0').replace('/', '~1')}")
                    for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v, f"{where}/{i}") for i, v in enumerate(value)]
        if isinstance(value, float) and not np.isfinite(value):
            found[where or "/"] = str(value)
            return None
        return value

    out = clean(data, "")
    if found and isinstance(out, dict):
        out["non_finite"] = found
    return json.dumps(out, indent=2, default=str, allow_nan=False)


def _echo_json(data) -> None:
    click.echo(json_text(data))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="catenary")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr.")
def cli(quiet: bool) -> None:
    """Railway overhead contact lines and pantographs: survey to model, decks, solver."""
    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO,
                        format="%(message)s", stream=sys.stderr)


@cli.command()
@click.argument("file")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable summary.")
def info(file: str, as_json: bool) -> None:
    """Summarize FILE: a model (survey .csv, design .toml, deck .bdf, preset name) or results
    (.op2, .h5: tables, subcases, load steps, modes and frequencies, matrices)."""
    suffix = Path(file).suffix.lower()
    if suffix in (".op2", ".op4", ".h5", ".hdf5"):
        from converters.results_info import format_results_info, results_info

        data = results_info(file)
        click.echo(json_text(data) if as_json else format_results_info(data))
        return
    from catenary_io.formats import read_model
    from catenary_io.summary import format_summary, summarize

    summary = summarize(read_model(file))
    if as_json:
        _echo_json(summary)
    else:
        click.echo(format_summary(summary))


@cli.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Survey file (.csv) to write.")
@click.option("--spans", help="Span list, e.g. 60x10 or 63,65x3,45 [m].")
@click.option("--sections", "n_sections", type=int, help="Number of tension sections.")
@click.option("--overlap-spans", type=int, default=3, show_default=True,
              help="Spans shared by consecutive sections.")
@click.option("--stagger", type=float, help="Contact-wire stagger [m] (0 gives a 2D line).")
@click.option("--element-length", type=float, help="Mesh size [m].")
@click.option("--name", help="Line name.")
def design(source, output, spans, n_sections, overlap_spans, stagger, element_length,
           name) -> None:
    """Write the survey file of a designed line.

    SOURCE is a preset (en50318, benchmark, re200, re250, re330) or a design file (.toml).
    """
    from catenary_io.design import generate, layout_sections, parse_spans
    from catenary_io.design_file import read_design
    from catenary_io.mesh import build_model
    from catenary_io.presets import PRESETS, preset
    from catenary_io.survey import write_survey

    if source in PRESETS:
        line = preset(source)
    else:
        line = read_design(source)
    changes = {}
    if spans:
        changes["spans"] = parse_spans(spans)
    if stagger is not None:
        changes["stagger"] = stagger
    if element_length is not None:
        changes["element_length"] = element_length
    if name:
        changes["name"] = name
    line = line.with_changes(**changes)
    if n_sections:
        line = line.with_changes(sections=layout_sections(len(line.spans), n_sections,
                                                          overlap_spans))
    survey = generate(line)
    model = build_model(survey)  # the written file must load: check before writing
    write_survey(survey, output)
    click.echo(f"wrote {output}: {len(line.spans)} spans, {len(model.sections)} section(s), "
               f"{len(survey.points)} points, {len(survey.droppers)} droppers")


def _eigrl(text: str | None):
    from solvers.modes import EigenRequest

    if text is None:
        return EigenRequest()
    if text.lower() in ("none", "off", "no"):
        return None
    parts = (text.split(",") + ["", "", ""])[:3]
    try:
        v1 = float(parts[0]) if parts[0] else 0.0
        v2 = float(parts[1]) if parts[1] else None
        nd = int(parts[2]) if parts[2] else None
    except ValueError:
        raise click.BadParameter(f"'{text}' is not V1,V2,ND (e.g. 0,30 or 0,,50)") from None
    return EigenRequest(v1, v2, nd)


def _nlparm(pairs: tuple[str, ...]):
    from solvers.statics import NonlinearSettings

    s = NonlinearSettings()
    changes = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        key = key.strip().lower()
        if key not in s.__dataclass_fields__ or not value:
            raise click.BadParameter(f"'{pair}': expected KEY=VALUE with KEY one of "
                                     f"{', '.join(s.__dataclass_fields__)}")
        kind = type(getattr(s, key))
        changes[key] = (value.upper() in ("YES", "TRUE", "1")) if kind is bool else kind(value)
    return s.with_changes(**changes)


@cli.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for results.op2, results.h5, results.f06.txt and plots.")
@click.option("--modes", "eigrl", help="EIGRL V1,V2,ND [Hz] (default 0,30; 'none' for no "
              "modes).")
@click.option("--form-find", is_flag=True, help="Find dropper lengths that reproduce the "
              "target geometry first.")
@click.option("--nlparm", multiple=True, help="NLPARM field, e.g. --nlparm NINC=5.")
@click.option("--mass", type=click.Choice(["mixed", "consistent", "lumped"]), default="mixed",
              show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Machine-readable summary.")
def solve(source, output, eigrl, form_find, nlparm, mass, as_json) -> None:
    """Reference solver: nonlinear static (and form-finding) plus prestressed modes."""
    from catenary_io.formats import read_model
    from converters.solve import solve_line

    out = solve_line(read_model(source), Path(output), form_find=form_find,
                     eigen=_eigrl(eigrl), settings=_nlparm(nlparm), mass=mass)
    u = out.static.final
    data = {"max_uz_m": float(np.abs(u[:, 2]).max()),
            "newton_iterations": sum(h.iterations for h in out.static.history),
            "modes": len(out.modes) if out.modes is not None else 0,
            "frequencies_hz": out.modes.frequencies.tolist() if out.modes is not None else [],
            "seconds": out.seconds, "files": [str(f) for f in out.files]}
    if out.formfinding is not None:
        data["max_deviation_m"] = out.formfinding.report.max_deviation
    if as_json:
        _echo_json(data)
        return
    click.echo(f"static: max |uz| {data['max_uz_m'] * 1e3:.2f} mm, "
               f"{data['newton_iterations']} Newton iterations")
    if out.formfinding is not None:
        click.echo("\n".join(out.formfinding.report.lines()))
    if out.modes is not None and len(out.modes):
        f = out.modes.frequencies
        click.echo(f"modes: {len(f)} from {f[0]:.4f} to {f[-1]:.4f} Hz")
    click.echo(f"wrote {len(out.files)} files to {output}")


@cli.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for the decks.")
@click.option("--variant", "variants", multiple=True,
              type=click.Choice(["sol106", "restart103", "sol106modes", "sol103preload",
                                 "linear", "all"]), default=("all",), show_default=True)
@click.option("--eigrl", help="EIGRL V1,V2,ND [Hz] (default 0,30; the linear variant: "
              "0,,50, its 50 lowest modes).")
@click.option("--nlparm", multiple=True, help="NLPARM field, e.g. --nlparm NINC=12 (default "
              "the seed's settings, EPSU/EPSP/EPSW 1e-4 above 10 000 beams).")
@click.option("--form-find", is_flag=True, help="Form-find first: the decks carry the found "
              "dropper lengths (pre-strain) and support preloads (FORCE).")
@click.option("--matrices", is_flag=True, help="Make Nastran write KGG and MGG to the OP2 "
              "(for `catenary reduce KGG.op2 --deck ... --preload`: the differential "
              "stiffness comes from the run's element forces).")
@click.option("--dialect", type=click.Choice(["msc", "nx"]), default="msc", show_default=True,
              help="Nastran whose MALTER label --matrices uses.")
@click.option("--slack-droppers", is_flag=True, help="Tension-only droppers in the SOL 106 "
              "decks (MATS1 NLELAST); unconfirmed with a thermal pre-strain in MSC, see README.")
def deck(source, output, variants, eigrl, nlparm, form_find, matrices, dialect,
         slack_droppers) -> None:
    """Write Nastran decks of a line (SOURCE: survey, design, deck or preset)."""
    from catenary_io.bdf import SEED_NLPARM, VARIANTS, DeckSettings, write_deck
    from catenary_io.formats import read_model

    model = read_model(source)
    if form_find:
        from solvers.formfinding import form_find as find

        model = find(model).model
    nl = {}
    for pair in nlparm:
        key, _, value = pair.partition("=")
        key = key.strip().lower()
        if key not in SEED_NLPARM or not value:
            raise click.BadParameter(f"'{pair}': expected KEY=VALUE, KEY one of "
                                     f"{', '.join(k.upper() for k in SEED_NLPARM)}")
        kind = type(SEED_NLPARM[key])
        try:
            nl[key] = value.upper() if kind is str else kind(value)
        except ValueError:
            raise click.BadParameter(f"'{pair}': {key.upper()} must be a {kind.__name__}") \
                from None
    eig = None
    if eigrl is not None:
        request = _eigrl(eigrl)
        eig = (request.v1, request.v2, request.nd) if request else None
    chosen = VARIANTS if "all" in variants else variants
    settings = DeckSettings(nl, eig, matrices, dialect, slack_droppers)
    for variant in chosen:
        path = write_deck(model, Path(output) / f"{variant}.bdf", variant, settings,
                          source=source)
        click.echo(f"wrote {path}")


@cli.command()
@click.argument("project", required=False)
@click.option("-o", "--output", default="catenary-run", show_default=True,
              type=click.Path(file_okay=False), help="Output folder.")
def run(project, output) -> None:
    """Run the main job on PROJECT (default: the built-in 2.2 km example line)."""
    from converters.run import run_project

    result = run_project(project, Path(output))
    for stage in result.stages:
        click.echo(f"{stage.name:<12} {stage.status:<8} {stage.summary}")
    click.echo(f"outputs in {result.folder}")


@cli.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(),
              help="Body file (.h5) to write; with --max-coordinates the chain's folder.")
@click.option("--fmax", type=float, default=30.0, show_default=True,
              help="Frequency band the body must reproduce [Hz].")
@click.option("--max-coordinates", type=click.IntRange(min=10), help="Cut the line into a "
              "chain of bodies of at most this many coordinates each (a multibody code's "
              "cap, e.g. 2000 for SIMPACK's FEMBS), joined at shared cut nodes: a folder with "
              "chain.json and each body's HDF5, SID_FEM and MBDyn .fem; attachment vectors at "
              "every contact-wire survey point unless --attachment says otherwise.")
@click.option("--cuts", "cuts_at", type=click.Choice(["mid-span", "support"]),
              default="mid-span", show_default=True, help="With --max-coordinates: where "
              "the line may be cut.")
@click.option("--mode-factor", type=float, default=2.5, show_default=True,
              help="Fixed-interface modes are kept up to mode-factor x fmax.")
@click.option("--interface", "interface_roles", default="support,steady_arm",
              show_default=True, help="Survey point roles whose nodes' vertical DOF are the "
              "interface (vertical attachment; axial motion stays modal, which converges "
              "much faster than fixing ux there).")
@click.option("--attachment", "attachment_roles", default="", help="Contact-wire survey "
              "point roles (e.g. dropper,steady_arm) whose vertical loads get residual "
              "attachment vectors (exact static response there, for a moving contact).")
@click.option("--tension-range", help="Tension scale factors the body must stay right "
              "at, e.g. 0.5,2: the line's fixed-interface modes at those tensions join the "
              "basis (a larger body; without it rescaling to 0.5 T is off by a few %).")
@click.option("--regulated", is_flag=True, help="With --tension-range: the body follows "
              "the line regulated at those tensions (the line form-found again at samples "
              "over the range: sag and dropper lengths change with the tension), as a full "
              "run at another tension gives; without it the geometry at T is kept (the "
              "affine K_E + T K_G form, right within about 1 % for +-10 % on a sagging "
              "line). The samples live in the .h5 body; SID_FEM and MBDyn carry the affine "
              "form.")
@click.option("--mbdyn", type=click.Path(dir_okay=False), help="Also write an MBDyn modal "
              "element database (.fem).")
@click.option("--mbdyn-nodes", "--export-nodes", "mbdyn_nodes",
              type=click.Choice(["points", "interface", "all"]), default="points",
              show_default=True, help="Nodes the .fem / SID_FEM files export: the interface, "
              "the survey points (supports, droppers, steady arms) or all (the .fem then also "
              "lists every node's mass, MBDyn's record group 11, for a body on a moving "
              "modal node; otherwise its rigid-body inertia, group 12, for a clamped line).")
@click.option("--deck", type=click.Path(dir_okay=False), help="With SOURCE an OP2/OP4 "
              "holding Nastran's KGG and MGG: the deck with their grids and SPCs.")
@click.option("--interface-grids", help="With Nastran matrices: interface grid ids "
              "(comma-separated).")
@click.option("--interface-components", default="3", show_default=True,
              help="With Nastran matrices: interface components (1-6), e.g. 3 or 13.")
@click.option("--preload", type=click.Path(exists=True, dir_okay=False),
              help="With Nastran matrices: the OP2 of the line's nonlinear static (SOL 106, "
              "FORCE=ALL; may be SOURCE itself). Its final displacements and element forces "
              "give the differential stiffness, added to KGG and kept per tension group.")
@click.option("--sid-fem", "sid", type=click.Path(dir_okay=False), help="Also write a "
              "SID_FEM file (Standard Input Data, for SIMPACK-style codes).")
@click.option("--damping", type=float, default=0.02, show_default=True,
              help="Rayleigh damping ratio of the exported damping matrix, exact at the two "
              "frequencies of --damping-band and lower between (printed).")
@click.option("--damping-band", help="F1,F2 [Hz] where the damping ratio holds (default: "
              "the line's first mode and --fmax).")
def reduce(source, output, fmax, max_coordinates, cuts_at, mode_factor, interface_roles,
           attachment_roles, tension_range, regulated, mbdyn, mbdyn_nodes, deck,
           interface_grids, interface_components, preload, sid, damping, damping_band) -> None:
    """Craig-Bampton body of a form-found, prestressed line (HDF5 body file), or a chain
    of bodies within a size cap (--max-coordinates); or of Nastran's KGG/MGG (SOURCE
    .op2/.op4 with --deck and --interface-grids)."""
    from catenary_io.formats import read_model
    from converters.reduce import damping_text, reduce_line, reduce_nastran, summary

    if max_coordinates is not None:
        _reduce_chain(source, output, fmax, max_coordinates, cuts_at, mode_factor,
                      interface_roles, attachment_roles, tension_range, mbdyn, sid,
                      mbdyn_nodes, damping, damping_band)
        return

    if Path(source).suffix.lower() in (".op2", ".op4"):
        if not deck or not interface_grids:
            raise click.BadParameter("Nastran matrices need --deck and --interface-grids")
        if regulated:
            raise click.BadParameter("--regulated form-finds the line again at other "
                                     "tensions: give the line (survey, design, preset), "
                                     "not Nastran matrices")
        try:
            grids = [int(g) for g in interface_grids.split(",") if g.strip()]
            comps = [int(c) for c in interface_components]
        except ValueError:
            raise click.BadParameter("--interface-grids: integers separated by commas; "
                                     "--interface-components: digits 1-6") from None
        body = reduce_nastran(Path(source), Path(deck), Path(output), interface_grids=grids,
                              components=comps, fmax=fmax, mode_factor=mode_factor,
                              preload=Path(preload) if preload else None,
                              tension_range=_scales(tension_range))
        c = body.checks
        click.echo(f"body: {c['interface_dof']} interface DOF + {c['modes']} modes = "
                   f"{body.size} coordinates (of {c['full_free_dof']} DOF)"
                   + (f"; tension groups {', '.join(body.groups)}" if body.groups else
                      "; KGG taken as the whole tangent (no --preload)"))
        click.echo(f"wrote {output}")
        return

    scales = _scales(tension_range)
    if regulated and not scales:
        raise click.BadParameter("--regulated needs --tension-range (e.g. 0.5,2)")
    roles = tuple(r.strip() for r in interface_roles.split(",") if r.strip())
    body = reduce_line(read_model(source), Path(output), fmax=fmax, mode_factor=mode_factor,
                       roles=roles, mbdyn=Path(mbdyn) if mbdyn else None,
                       mbdyn_nodes=mbdyn_nodes, damping=damping, sid=Path(sid) if sid else None,
                       attachment_roles=tuple(r.strip() for r in attachment_roles.split(",")
                                              if r.strip()), tension_range=scales,
                       regulated=regulated, damping_band=_damping_band(damping_band))
    click.echo(f"body: {summary(body)}")
    click.echo(damping_text(body.checks))
    click.echo("wrote " + ", ".join(str(p) for p in (output, mbdyn, sid) if p))


def _reduce_chain(source, output, fmax, cap, cuts_at, mode_factor, interface_roles,
                  attachment_roles, tension_range, mbdyn, sid, mbdyn_nodes, damping,
                  damping_band) -> None:
    from catenary_io.formats import read_model
    from converters.chain import CHAIN_ATTACHMENT_ROLES, chain_summary, reduce_line_chain
    from converters.reduce import damping_text

    if Path(source).suffix.lower() in (".op2", ".op4"):
        raise click.BadParameter("--max-coordinates cuts a line (survey, design, deck, "
                                 "preset), not Nastran matrices")
    if tension_range:
        raise click.BadParameter("--tension-range is not available for a chain yet (each "
                                 "body keeps K_G per tension group: rescale with it)")
    if mbdyn or sid:
        raise click.BadParameter("with --max-coordinates every body's SID_FEM and MBDyn "
                                 ".fem are written into the chain folder: drop --mbdyn and "
                                 "--sid-fem")
    roles = tuple(r.strip() for r in interface_roles.split(",") if r.strip())
    attach = tuple(r.strip() for r in attachment_roles.split(",") if r.strip())
    chain = reduce_line_chain(read_model(source), Path(output), cap, fmax=fmax,
                              mode_factor=mode_factor, roles=roles,
                              attachment_roles=attach or CHAIN_ATTACHMENT_ROLES, sid=True,
                              mbdyn=True, mbdyn_nodes=mbdyn_nodes, damping=damping,
                              damping_band=_damping_band(damping_band), cuts_at=cuts_at)
    click.echo(f"chain: {chain_summary(chain)}")
    click.echo(damping_text(chain.checks))
    click.echo(f"wrote {Path(output) / 'chain.json'} and {len(chain.bodies)} bodies beside it")


def _damping_band(text: str | None):
    return _pair(text, ",", "F1,F2 in Hz, e.g. 1,20")


def _pair(text: str | None, sep: str, expected: str):
    """Two numbers ``a<sep>b`` of an option, None when not given."""
    if not text:
        return None
    try:
        a, b = (float(v) for v in text.split(sep))
    except ValueError:
        raise click.BadParameter(f"'{text}': expected {expected}") from None
    return a, b


def _scales(text: str | None) -> tuple:
    try:
        return tuple(float(x) for x in text.split(",")) if text else ()
    except ValueError:
        raise click.BadParameter("--tension-range: numbers separated by commas, e.g. "
                                 "0.5,2") from None


@cli.group()
def pantograph() -> None:
    """Pantograph models: transfer functions, test bench, identification."""


def _contact(kind, kc, cc):
    from solvers.pantograph import Contact

    return Contact(kind, kc, cc)


_contact_options = [
    click.option("--contact", type=click.Choice(["rigid", "bilateral", "unilateral"]),
                 default="rigid", show_default=True),
    click.option("--kc", type=float, default=5e5, show_default=True,
                 help="Contact stiffness [N/m]."),
    click.option("--cc", type=float, default=500.0, show_default=True,
                 help="Contact damping [N s/m]."),
]


def _with_contact(fn):
    for option in reversed(_contact_options):
        fn = option(fn)
    return fn


def _band(fmin, fmax, n):
    if not 0 < fmin < fmax or n < 2:
        raise click.BadParameter("need 0 < fmin < fmax and n >= 2")
    return np.geomspace(fmin, fmax, n)


@cli.command()
@click.argument("sources", nargs=-1, required=True)
@click.option("--modes", "eigrl", help="EIGRL V1,V2,ND for sources solved on the fly.")
@click.option("--unprestressed", is_flag=True, help="Solve model sources stress-free (for "
              "comparisons with solvers that ignore preload, e.g. MYSTRAN).")
@click.option("--mass", type=click.Choice(["mixed", "consistent", "lumped"]), default="mixed",
              show_default=True, help="Mass matrix for sources solved on the fly.")
@click.option("--report", type=click.Path(file_okay=False), help="Folder for PNG plots.")
@click.option("--json", "as_json", is_flag=True)
def compare(sources, eigrl, unprestressed, mass, report, as_json) -> None:
    """Compare results: frequencies, MAC-paired modes, displacements, forces (against the first)."""
    from converters import compare as cmp

    if len(sources) < 2:
        raise click.UsageError("give at least two results to compare")
    loaded = [cmp.load_source(s, eigen=_eigrl(eigrl), unprestressed=unprestressed, mass=mass)
              for s in sources]
    result = cmp.compare(loaded)
    if report:
        files = cmp.write_report(result, loaded, Path(report))
    if as_json:
        _echo_json(cmp.json_ready(result))
        return
    click.echo(cmp.text_report(result))
    if report:
        click.echo(f"wrote {len(files)} plots to {report}")


@pantograph.command("tf")
@click.argument("model")
@_with_contact
@click.option("--fmin", type=float, default=0.1, show_default=True)
@click.option("--fmax", type=float, default=30.0, show_default=True)
@click.option("-n", "n_points", type=int, default=100, show_default=True)
@click.option("--plot", type=click.Path(dir_okay=False), help="PNG of magnitude and phase.")
@click.option("--json", "as_json", is_flag=True)
def pantograph_tf(model, contact, kc, cc, fmin, fmax, n_points, plot, as_json) -> None:
    """Analytic transfer function of MODEL (en50318, dsa380, benchmark or a .toml file)."""
    from catenary_io.pantograph import read_pantograph
    from solvers.pantograph import frequency_response

    p = read_pantograph(model)
    tf = frequency_response(p, _band(fmin, fmax, n_points), _contact(contact, kc, cc))
    if plot:
        from converters.plots import plot_transfer

        plot_transfer([tf], plot, p.name)
    if as_json:
        _echo_json({"pantograph": p.name, "contact": contact,
                    "frequency_hz": tf.frequency.tolist(),
                    "force_per_displacement_real": tf.value.real.tolist(),
                    "force_per_displacement_imag": tf.value.imag.tolist(),
                    "apparent_mass_real": tf.apparent_mass.real.tolist(),
                    "apparent_mass_imag": tf.apparent_mass.imag.tolist()})
        return
    click.echo(f"{p.name}: {contact} contact")
    click.echo("  f [Hz]      |F/z| [N/m]   phase [deg]   |apparent mass| [kg]")
    for fk, h, m in zip(tf.frequency, tf.value, tf.apparent_mass, strict=True):
        click.echo(f"  {fk:8.3f}  {abs(h):13.5g}  {np.degrees(np.angle(h)):11.2f}  {abs(m):12.4g}")


@pantograph.command("bench")
@click.argument("model")
@_with_contact
@click.option("--excitation", type=click.Choice(["1", "2"]), default="1", show_default=True)
@click.option("--fmin", type=float, default=0.2, show_default=True)
@click.option("--fmax", type=float, default=25.0, show_default=True)
@click.option("-n", "n_points", type=int, default=30, show_default=True)
@click.option("--start", type=click.Choice(["fade", "switch"]), default="fade",
              show_default=True, help="Sine faded in over 5-6 s, or switched on at 5 s.")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False))
def pantograph_bench(model, contact, kc, cc, excitation, fmin, fmax, n_points, start,
                     output) -> None:
    """Simulate the test bench (stepped sine) and compare with the analytic function."""
    from catenary_io.pantograph import read_pantograph, write_transfer_csv
    from converters.plots import plot_transfer
    from solvers.pantograph import BenchSettings, bench, frequency_response

    p = read_pantograph(model)
    c = _contact(contact, kc, cc)
    f = _band(fmin, fmax, n_points)
    run = bench(p, f, BenchSettings(contact=c, excitation=int(excitation), start=start))
    exact = frequency_response(p, f, c, label=f"{p.name}: analytic")
    out = Path(output)
    write_transfer_csv(out / "bench_transfer.csv", f, run.transfer.value)
    plot_transfer([run.transfer, exact], out / "bench_transfer.png", p.name)
    ratio = run.transfer.value / exact.value
    click.echo(f"bench vs analytic over {fmin:g}-{fmax:g} Hz: max magnitude error "
               f"{np.abs(np.abs(ratio) - 1).max() * 100:.3f} %, max phase error "
               f"{np.abs(np.degrees(np.angle(ratio))).max():.3f} deg; minimum contact force "
               f"{run.contact_force[:, run.time > 7].min():.1f} N")
    click.echo(f"wrote {out / 'bench_transfer.csv'} and {out / 'bench_transfer.png'}")


@pantograph.command("fit")
@click.argument("measured", type=click.Path(dir_okay=False))
@click.option("--masses", "n_masses", type=int, required=True)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Parameter file (.toml) to write.")
@_with_contact
@click.option("--start", help="Initial pantograph (preset or file) instead of a neutral guess.")
@click.option("--static-force", type=float, default=0.0, help="Uplift to store [N].")
@click.option("--plot", type=click.Path(dir_okay=False))
def pantograph_fit(measured, n_masses, output, contact, kc, cc, start, static_force,
                   plot) -> None:
    """Identify lumped parameters from a measured transfer function (CSV)."""
    from catenary_io.pantograph import read_pantograph, read_transfer_csv, write_pantograph
    from solvers.pantograph import TransferFunction, fit, frequency_response

    f, h = read_transfer_csv(measured)
    initial = read_pantograph(start) if start else None
    c = _contact(contact, kc, cc)
    r = fit(f, h, n_masses, initial=initial, contact=c, static_force=static_force,
            name=Path(output).stem)
    write_pantograph(r.pantograph, output)
    if plot:
        from converters.plots import plot_transfer

        plot_transfer([TransferFunction(f, h, "measured"),
                       frequency_response(r.pantograph, f, c, label="fit")], plot,
                      f"fit of {Path(measured).name}")
    q = r.pantograph
    click.echo(f"fit: rms relative error {r.relative_rms * 100:.2f} %, max "
               f"{r.max_relative * 100:.2f} %, R^2 {r.r_squared:.5f}")
    for key in ("masses", "stiffness", "damping"):
        click.echo(f"  {key:<10} " + ", ".join(f"{v:.5g}" for v in getattr(q, key)))
    weak = [k for k, v in r.sensitivity.items() if v < 1e-2]
    if weak:
        click.echo("  not determined by this band: " + ", ".join(weak))
    click.echo(f"wrote {output}")


def _interaction_options(fn):
    opts = [
        click.option("--dt", type=float, help="Time step [s] (default 0.5 ms)."),
        click.option("--alpha", type=float, default=-0.05, show_default=True,
                     help="HHT alpha in [-1/3, 0] (0: Newmark average acceleration)."),
        click.option("--contact-stiffness", type=float, default=5e4, show_default=True,
                     help="Penalty contact stiffness [N/m]."),
        click.option("--engine", type=click.Choice(["full", "modal"]), default="full",
                     show_default=True,
                     help="Full FE, or modal superposition with residual flexibility "
                          "(compiled loop; on EN 50318 with modes to 80 Hz: 12x faster "
                          "than real time after the modes, statistics within 0.4 %)."),
        click.option("--f-cut", type=float, default=80.0, show_default=True,
                     help="Modal engine: modes kept below this frequency [Hz]."),
        click.option("--json", "as_json", is_flag=True, help="Machine-readable statistics."),
        click.option("-o", "--output", type=click.Path(file_okay=False),
                     help="Folder for HDF5 time histories, plots and JSON."),
    ]
    for opt in reversed(opts):
        fn = opt(fn)
    return fn


def _settings(speed, dt, alpha, contact_stiffness, engine, f_cut, **extra):
    from solvers.interaction import DEFAULT_DT, InteractionSettings

    return InteractionSettings(speed_kmh=speed, dt=dt or DEFAULT_DT, alpha=alpha,
                               contact_stiffness=contact_stiffness, engine=engine,
                               f_cut=f_cut, **extra)


def _analysis(text):
    return _pair(text, ":", "START:END in metres")


@cli.command()
@click.argument("catenary")
@click.argument("pantographs", nargs=-1, required=True)
@click.option("--speed", "speeds", multiple=True, required=True,
              help="Speed [km/h] or a sweep START:STOP:STEP; repeatable.")
@click.option("--analysis", help="Analysis section START:END [m] (default: without the "
              "run-in and run-out spans).")
@click.option("--run-in", type=int, default=2, show_default=True,
              help="Spans at the start left out of the statistics.")
@click.option("--run-out", type=int, default=2, show_default=True,
              help="Spans at the end left out of the statistics.")
@click.option("--element-length", type=float, help="Mesh size [m] for a preset catenary "
              "(default: the preset's; 0.25 m gives converged statistics).")
@click.option("--workers", type=int, help="Parallel processes for a sweep (default: cores).")
@click.option("--scheduler", help="Dask scheduler address (tcp://host:port) to run the "
              "sweep on a cluster.")
@_interaction_options
def simulate(catenary, pantographs, speeds, analysis, run_in, run_out, element_length, workers,
             scheduler, dt, alpha, contact_stiffness, engine, f_cut, as_json, output) -> None:
    """Pantograph-catenary interaction: PANTOGRAPH is a preset (en50318, dsa380, benchmark)
    or a TOML file, NAME@METRES for one running that far behind the first."""
    from converters.simulate import parse_pans, parse_speeds, sweep, sweep_json, sweep_text

    speed_list = parse_speeds(speeds)
    base = _settings(speed_list[0], dt, alpha, contact_stiffness, engine, f_cut,
                     analysis=_analysis(analysis), run_in=run_in, run_out=run_out)
    outcome = sweep(catenary, parse_pans(pantographs), base, speed_list,
                    element_length=element_length, workers=workers, scheduler=scheduler,
                    output=Path(output) if output else None)
    if as_json:
        _echo_json(sweep_json(outcome))
    else:
        click.echo("\n".join(sweep_text(outcome)))


@cli.command("en50318")
@click.option("--element-length", type=float, help="Mesh size of the reference catenary [m] "
              "(default 0.25).")
@_interaction_options
def en50318_cmd(element_length, dt, alpha, contact_stiffness, engine, f_cut, as_json,
                output) -> None:
    """EN 50318:2002 reference case at 250 and 300 km/h against the acceptance ranges."""
    from converters.en50318 import reference_case

    settings = _settings(250.0, dt, alpha, contact_stiffness, engine, f_cut)
    report = reference_case(settings, element_length=element_length,
                            output=Path(output) if output else None)
    if as_json:
        _echo_json(report)
        return
    click.echo("\n".join(report["lines"]))


def main() -> None:
    """Entry point: turns our errors into one line and a non-zero exit status. SIGTERM
    stops like Ctrl-C, so files being written are removed rather than left half done."""
    from converters import signals

    signals.install()
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except CatenaryError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
