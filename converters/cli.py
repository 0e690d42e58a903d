"""The ``catenary`` command: a thin click layer, one command -> one library call.

Each command reads its options (the parsers: :mod:`converters.options`), calls one
library function and prints what it returns. User mistakes (any
:class:`catenary_io.errors.CatenaryError`) print one line on stderr and exit with status
1; click usage errors exit with 2. The rationale and accuracy figures behind the options
are in the README.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import click

from catenary_io import __version__
from catenary_io.errors import CatenaryError
from converters import options as opt
from converters.options import json_text  # noqa: F401  (the CLI's JSON, for its callers)

log = logging.getLogger("catenary")


def _echo(lines) -> None:
    click.echo("\n".join(lines))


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
    from converters.describe import describe, describe_text

    data = describe(file)
    click.echo(opt.json_text(data) if as_json else describe_text(file, data))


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
def design(source, output, **changes) -> None:
    """Write the survey file of a designed line.

    SOURCE is a preset (en50318, benchmark, re200, re250, re330) or a design file (.toml).
    """
    from converters.line_files import design_survey

    click.echo(design_survey(source, output, **changes))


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
    from converters.solve_report import solve_summary, solve_text

    out = solve_line(read_model(source), Path(output), form_find=form_find,
                     eigen=opt.eigrl(eigrl), settings=opt.solver_nlparm(nlparm), mass=mass)
    if as_json:
        click.echo(opt.json_text(solve_summary(out)))
    else:
        _echo(solve_text(out, output))


@cli.command()
@click.argument("source")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Folder for the decks.")
@opt.with_deck_options
def deck(source, output, variants, eigrl, nlparm, form_find, matrices, dialect,
         slack_droppers) -> None:
    """Write Nastran decks of a line (SOURCE: survey, design, deck or preset)."""
    from catenary_io.bdf import DeckSettings
    from converters.line_files import write_decks

    settings = DeckSettings(opt.deck_nlparm(nlparm), opt.eigrl_fields(eigrl), matrices,
                            dialect, slack_droppers)
    for path in write_decks(source, output, variants, settings, form_find=form_find):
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
@opt.with_reduce_options
def reduce(source, output, **given) -> None:
    """Craig-Bampton body of a form-found, prestressed line (HDF5 body file), or a chain
    of bodies within a size cap (--max-coordinates); or of Nastran's KGG/MGG (SOURCE
    .op2/.op4 with --deck and --interface-grids)."""
    from converters.reduce import reduce_source

    _echo(reduce_source(opt.reduce_request(source, output, **given)))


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
    loaded = [cmp.load_source(s, eigen=opt.eigrl(eigrl), unprestressed=unprestressed,
                              mass=mass) for s in sources]
    result = cmp.compare(loaded)
    files = cmp.write_report(result, loaded, Path(report)) if report else []
    if as_json:
        click.echo(opt.json_text(cmp.json_ready(result)))
        return
    click.echo(cmp.text_report(result))
    if report:
        click.echo(f"wrote {len(files)} plots to {report}")


@cli.group()
def pantograph() -> None:
    """Pantograph models: transfer functions, test bench, identification."""


@pantograph.command("tf")
@click.argument("model")
@opt.with_contact
@click.option("--fmin", type=float, default=0.1, show_default=True)
@click.option("--fmax", type=float, default=30.0, show_default=True)
@click.option("-n", "n_points", type=int, default=100, show_default=True)
@click.option("--plot", type=click.Path(dir_okay=False), help="PNG of magnitude and phase.")
@click.option("--json", "as_json", is_flag=True)
def pantograph_tf(model, contact, kc, cc, fmin, fmax, n_points, plot, as_json) -> None:
    """Analytic transfer function of MODEL (en50318, dsa380, benchmark or a .toml file)."""
    from converters.pantographs import transfer_data, transfer_function, transfer_text

    p, tf = transfer_function(model, opt.band(fmin, fmax, n_points),
                              opt.contact(contact, kc, cc))
    if plot:
        from converters.plots import plot_transfer

        plot_transfer([tf], plot, p.name)
    if as_json:
        click.echo(opt.json_text(transfer_data(p, contact, tf)))
    else:
        _echo(transfer_text(p, contact, tf))


@pantograph.command("bench")
@click.argument("model")
@opt.with_contact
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
    from converters.pantographs import bench_report

    _echo(bench_report(model, opt.band(fmin, fmax, n_points), opt.contact(contact, kc, cc),
                       excitation=int(excitation), start=start, output=Path(output)))


@pantograph.command("fit")
@click.argument("measured", type=click.Path(dir_okay=False))
@click.option("--masses", "n_masses", type=int, required=True)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Parameter file (.toml) to write.")
@opt.with_contact
@click.option("--start", help="Initial pantograph (preset or file) instead of a neutral guess.")
@click.option("--static-force", type=float, default=0.0, help="Uplift to store [N].")
@click.option("--plot", type=click.Path(dir_okay=False))
def pantograph_fit(measured, n_masses, output, contact, kc, cc, start, static_force,
                   plot) -> None:
    """Identify lumped parameters from a measured transfer function (CSV)."""
    from converters.pantographs import fit_report

    _echo(fit_report(measured, n_masses, output, opt.contact(contact, kc, cc), start=start,
                     static_force=static_force, plot=plot))


@cli.command()
@click.argument("catenary")
@click.argument("pantographs", nargs=-1, required=True)
@opt.with_sweep_options
@opt.with_interaction
def simulate(catenary, pantographs, speeds, analysis, run_in, run_out, element_length, workers,
             scheduler, dt, alpha, contact_stiffness, engine, f_cut, as_json, output) -> None:
    """Pantograph-catenary interaction: PANTOGRAPH is a preset (en50318, dsa380, benchmark)
    or a TOML file, NAME@METRES for one running that far behind the first."""
    from converters.simulate import parse_pans, parse_speeds, sweep, sweep_json, sweep_text

    speed_list = parse_speeds(speeds)
    base = opt.interaction_settings(speed_list[0], dt, alpha, contact_stiffness, engine,
                                    f_cut, analysis=opt.analysis(analysis), run_in=run_in,
                                    run_out=run_out)
    outcome = sweep(catenary, parse_pans(pantographs), base, speed_list,
                    element_length=element_length, workers=workers, scheduler=scheduler,
                    output=Path(output) if output else None)
    if as_json:
        click.echo(opt.json_text(sweep_json(outcome)))
    else:
        _echo(sweep_text(outcome))


@cli.command("en50318")
@click.option("--element-length", type=float, help="Mesh size of the reference catenary [m] "
              "(default 0.25).")
@opt.with_interaction
def en50318_cmd(element_length, dt, alpha, contact_stiffness, engine, f_cut, as_json,
                output) -> None:
    """EN 50318:2002 reference case at 250 and 300 km/h against the acceptance ranges."""
    from converters.en50318 import reference_case

    settings = opt.interaction_settings(250.0, dt, alpha, contact_stiffness, engine, f_cut)
    report = reference_case(settings, element_length=element_length,
                            output=Path(output) if output else None)
    click.echo(opt.json_text(report) if as_json else "\n".join(report["lines"]))


def main(argv: list[str] | None = None) -> None:
    """Entry point (``argv``: the arguments, default the command line's): turns our errors
    into one line and a non-zero exit status. SIGTERM stops like Ctrl-C, so files being
    written are removed rather than left half done."""
    from converters import signals

    signals.install()
    try:
        cli.main(args=argv, prog_name="catenary", standalone_mode=False)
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
