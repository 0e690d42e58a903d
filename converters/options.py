"""The ``catenary`` command's option parsers: option text -> the library's settings.

The CLI floor, beside :mod:`converters.cli`: a malformed option is a
:class:`click.BadParameter` (usage error, exit status 2), so only the CLI imports this.
One parser per kind of option, shared by every command that takes it (``--nlparm`` of
``solve`` and ``deck``, ``--modes``/``--eigrl``, number pairs and lists).
"""

from __future__ import annotations

import json

import click
import numpy as np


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


def eigrl(text: str | None):
    """``V1,V2,ND`` [Hz] -> an EigenRequest (the default one when not given; None for
    ``none``/``off``/``no``)."""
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


def eigrl_fields(text: str | None) -> tuple | None:
    """``--eigrl`` of a deck: ``(V1, V2, ND)``, None for each variant's default."""
    if text is None:
        return None
    request = eigrl(text)
    return (request.v1, request.v2, request.nd) if request else None


def nlparm(pairs: tuple[str, ...], defaults: dict) -> dict:
    """``KEY=VALUE`` NLPARM fields over ``defaults`` (field -> default value, whose type
    each value takes: YES/TRUE/1 for a flag, upper case for a word)."""
    changes = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        key = key.strip().lower()
        if key not in defaults or not value:
            raise click.BadParameter(f"'{pair}': expected KEY=VALUE, KEY one of "
                                     f"{', '.join(k.upper() for k in defaults)}")
        kind = type(defaults[key])
        if kind is bool:
            changes[key] = value.upper() in ("YES", "TRUE", "1")
            continue
        try:
            changes[key] = value.upper() if kind is str else kind(value)
        except ValueError:
            raise click.BadParameter(f"'{pair}': {key.upper()} must be a {kind.__name__}") \
                from None
    return changes


def solver_nlparm(pairs: tuple[str, ...]):
    """``--nlparm`` of the reference solver -> its NonlinearSettings."""
    from dataclasses import asdict

    from solvers.statics import NonlinearSettings

    s = NonlinearSettings()
    return s.with_changes(**nlparm(pairs, asdict(s)))


def deck_nlparm(pairs: tuple[str, ...]) -> dict:
    """``--nlparm`` of a deck -> NLPARM fields over the seed's."""
    from catenary_io.bdf import SEED_NLPARM

    return nlparm(pairs, SEED_NLPARM)


def pair(text: str | None, sep: str, expected: str):
    """Two numbers ``a<sep>b`` of an option, None when not given."""
    if not text:
        return None
    try:
        a, b = (float(v) for v in text.split(sep))
    except ValueError:
        raise click.BadParameter(f"'{text}': expected {expected}") from None
    return a, b


def damping_band_of(text: str | None):
    return pair(text, ",", "F1,F2 in Hz, e.g. 1,20")


def analysis(text: str | None):
    return pair(text, ":", "START:END in metres")


def scales(text: str | None) -> tuple:
    """``--tension-range``: tension scale factors."""
    try:
        return tuple(float(x) for x in text.split(",")) if text else ()
    except ValueError:
        raise click.BadParameter("--tension-range: numbers separated by commas, e.g. "
                                 "0.5,2") from None


def names(text: str) -> tuple[str, ...]:
    """A comma-separated list of names (roles), blanks dropped."""
    return tuple(r.strip() for r in text.split(",") if r.strip())


def band(fmin: float, fmax: float, n: int) -> np.ndarray:
    """``n`` frequencies [Hz] spaced geometrically from ``fmin`` to ``fmax``."""
    if not 0 < fmin < fmax or n < 2:
        raise click.BadParameter("need 0 < fmin < fmax and n >= 2")
    return np.geomspace(fmin, fmax, n)


def contact(kind: str, kc: float, cc: float):
    from solvers.pantograph import Contact

    return Contact(kind, kc, cc)


def interaction_settings(speed, dt, alpha, contact_stiffness, engine, f_cut, **extra):
    """The interaction options -> InteractionSettings at ``speed`` [km/h]."""
    from catenary_io.contact import DEFAULT_DT, InteractionSettings

    return InteractionSettings(speed_kmh=speed, dt=dt or DEFAULT_DT, alpha=alpha,
                               contact_stiffness=contact_stiffness, engine=engine,
                               f_cut=f_cut, **extra)


def decorated(options: list):
    """A decorator adding ``options`` (click options) to a command, in order."""
    def add(fn):
        for option in reversed(options):
            fn = option(fn)
        return fn
    return add


with_contact = decorated([
    click.option("--contact", type=click.Choice(["rigid", "bilateral", "unilateral"]),
                 default="rigid", show_default=True),
    click.option("--kc", type=float, default=5e5, show_default=True,
                 help="Contact stiffness [N/m]."),
    click.option("--cc", type=float, default=500.0, show_default=True,
                 help="Contact damping [N s/m]."),
])

with_interaction = decorated([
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
])


with_reduce_options = decorated([  # catenary reduce's, after SOURCE and -o
    click.option("--fmax", type=float, default=30.0, show_default=True,
                 help="Frequency band the body must reproduce [Hz]."),
    click.option("--max-coordinates", type=click.IntRange(min=10), help="Cut the line into a "
                 "chain of bodies of at most this many coordinates each, joined at shared cut "
                 "nodes (a folder with chain.json and each body's HDF5, SID_FEM and MBDyn .fem)."),
    click.option("--cuts", "cuts_at", type=click.Choice(["mid-span", "support"]),
                 default="mid-span", show_default=True, help="With --max-coordinates: where "
                 "the line may be cut."),
    click.option("--mode-factor", type=float, default=2.5, show_default=True,
                 help="Fixed-interface modes are kept up to mode-factor x fmax."),
    click.option("--interface", "interface_roles", default="support,steady_arm",
                 show_default=True, help="Survey point roles whose nodes' vertical DOF are the "
                 "interface."),
    click.option("--attachment", "attachment_roles", default="", help="Contact-wire survey "
                 "point roles (e.g. dropper,steady_arm) whose vertical loads get residual "
                 "attachment vectors; dropper: both ends of every dropper; contact_wire: "
                 "every contact-wire node (what modes to 2.5 x 20 Hz need at 300 km/h)."),
    click.option("--exact-contact-wire", is_flag=True, help="The contact wire's bending by "
                 "the exact tensioned-beam element, as the interaction's line has it (for a "
                 "body a pantograph runs on)."),
    click.option("--tension-range", help="Tension scale factors the body must stay right "
                 "at, e.g. 0.5,2 (their fixed-interface modes join the basis)."),
    click.option("--regulated", is_flag=True, help="With --tension-range: the body follows "
                 "the line form-found again at those tensions (else the affine K_E + T K_G)."),
    click.option("--mbdyn", type=click.Path(dir_okay=False), help="Also write an MBDyn modal "
                 "element database (.fem)."),
    click.option("--mbdyn-nodes", "--export-nodes", "mbdyn_nodes",
                 type=click.Choice(["points", "interface", "all"]), default="points",
                 show_default=True, help="Nodes the .fem / SID_FEM files export (all: with "
                 "every node's mass, for a body on a moving modal node)."),
    click.option("--deck", type=click.Path(dir_okay=False), help="With SOURCE an OP2/OP4 "
                 "holding Nastran's KGG and MGG: the deck with their grids and SPCs."),
    click.option("--interface-grids", help="With Nastran matrices: interface grid ids "
                 "(comma-separated)."),
    click.option("--interface-components", default="3", show_default=True,
                 help="With Nastran matrices: interface components (1-6), e.g. 3 or 13."),
    click.option("--preload", type=click.Path(exists=True, dir_okay=False),
                 help="With Nastran matrices: the OP2 of the line's nonlinear static (SOL 106, "
                 "FORCE=ALL; may be SOURCE itself), for the differential stiffness."),
    click.option("--sid-fem", "sid", type=click.Path(dir_okay=False), help="Also write a "
                 "SID_FEM file (Standard Input Data, for SIMPACK-style codes)."),
    click.option("--damping", type=float, default=0.02, show_default=True,
                 help="Rayleigh damping ratio of the exported damping matrix, exact at the two "
                 "frequencies of --damping-band and lower between (printed)."),
    click.option("--damping-band", help="F1,F2 [Hz] where the damping ratio holds (default: "
                 "the line's first mode and --fmax)."),
])


with_deck_options = decorated([  # catenary deck's, after SOURCE and -o
    click.option("--variant", "variants", multiple=True,
                 type=click.Choice(["sol106", "restart103", "sol106modes", "sol103preload",
                                    "linear", "all"]), default=("all",), show_default=True),
    click.option("--eigrl", help="EIGRL V1,V2,ND [Hz] (default 0,30; the linear variant: "
                 "0,,50, its 50 lowest modes)."),
    click.option("--nlparm", multiple=True, help="NLPARM field, e.g. --nlparm NINC=12 (default "
                 "the seed's settings, EPSU/EPSP/EPSW 1e-4 above 10 000 beams)."),
    click.option("--form-find", is_flag=True, help="Form-find first: the decks carry the found "
                 "dropper lengths (pre-strain) and support preloads (FORCE)."),
    click.option("--matrices", is_flag=True, help="Make Nastran write KGG and MGG to the OP2 "
                 "(for `catenary reduce KGG.op2 --deck ... --preload`)."),
    click.option("--dialect", type=click.Choice(["msc", "nx"]), default="msc", show_default=True,
                 help="Nastran whose MALTER label --matrices uses."),
    click.option("--slack-droppers", is_flag=True, help="Tension-only droppers in the SOL "
                 "106 decks (MATS1 NLELAST); unconfirmed with a thermal pre-strain in MSC, "
                 "see README."),
])


with_sweep_options = decorated([  # catenary simulate's, before the interaction options
    click.option("--speed", "speeds", multiple=True, required=True,
                 help="Speed [km/h] or a sweep START:STOP:STEP; repeatable."),
    click.option("--analysis", help="Analysis section START:END [m] (default: without the "
                 "run-in and run-out spans)."),
    click.option("--run-in", type=int, default=2, show_default=True,
                 help="Spans at the start left out of the statistics."),
    click.option("--run-out", type=int, default=2, show_default=True,
                 help="Spans at the end left out of the statistics."),
    click.option("--element-length", type=float, help="Mesh size [m] for a preset catenary "
                 "(default: the preset's; 0.25 m gives converged statistics)."),
    click.option("--workers", type=int, help="Parallel processes for a sweep (default: cores)."),
    click.option("--scheduler", help="Dask scheduler address (tcp://host:port) to run the "
                 "sweep on a cluster."),
])


def reduce_request(source: str, output: str, *, max_coordinates, tension_range: str | None,
                   regulated: bool, mbdyn: str | None, sid: str | None, deck: str | None,
                   interface_grids: str | None, interface_components: str,
                   preload: str | None, damping_band: str | None, interface_roles: str,
                   attachment_roles: str, **same):
    """``catenary reduce``'s options -> a ReduceRequest, refusing the combinations its
    path (chain, Nastran matrices or line) cannot take. ``same``: fields passed as they
    are (fmax, mode_factor, mbdyn_nodes, damping, cuts_at)."""
    from pathlib import Path

    from converters.reduce import ReduceRequest, is_matrix_file
    from solvers.body_engine import check_attachment_roles

    check_attachment_roles(names(attachment_roles))
    common = dict(source=source, output=Path(output), max_coordinates=max_coordinates,
                  roles=names(interface_roles), attachment_roles=names(attachment_roles),
                  **same)
    if max_coordinates is not None:
        _chain_options(source, tension_range, mbdyn, sid)
        return ReduceRequest(**common, damping_band=damping_band_of(damping_band))
    if is_matrix_file(source):
        grids, comps = _nastran_options(deck, interface_grids, interface_components,
                                        regulated)
        return ReduceRequest(**common, deck=Path(deck), interface_grids=grids,
                             interface_components=comps, tension_range=scales(tension_range),
                             preload=Path(preload) if preload else None)
    tension = scales(tension_range)
    if regulated and not tension:
        raise click.BadParameter("--regulated needs --tension-range (e.g. 0.5,2)")
    if regulated and same.get("exact_contact_wire"):
        raise click.BadParameter("--regulated with --exact-contact-wire is not available "
                                 "yet: the regulated samples have the cubic bending")
    return ReduceRequest(**common, tension_range=tension, regulated=regulated,
                         mbdyn=Path(mbdyn) if mbdyn else None, sid=Path(sid) if sid else None,
                         damping_band=damping_band_of(damping_band))


def _chain_options(source: str, tension_range, mbdyn, sid) -> None:
    from converters.reduce import is_matrix_file

    if is_matrix_file(source):
        raise click.BadParameter("--max-coordinates cuts a line (survey, design, deck, "
                                 "preset), not Nastran matrices")
    if tension_range:
        raise click.BadParameter("--tension-range is not available for a chain yet (each "
                                 "body keeps K_G per tension group: rescale with it)")
    if mbdyn or sid:
        raise click.BadParameter("with --max-coordinates every body's SID_FEM and MBDyn "
                                 ".fem are written into the chain folder: drop --mbdyn and "
                                 "--sid-fem")


def _nastran_options(deck, interface_grids, interface_components, regulated):
    if not deck or not interface_grids:
        raise click.BadParameter("Nastran matrices need --deck and --interface-grids")
    if regulated:
        raise click.BadParameter("--regulated form-finds the line again at other "
                                 "tensions: give the line (survey, design, preset), "
                                 "not Nastran matrices")
    try:
        grids = tuple(int(g) for g in interface_grids.split(",") if g.strip())
        comps = tuple(int(c) for c in interface_components)
    except ValueError:
        raise click.BadParameter("--interface-grids: integers separated by commas; "
                                 "--interface-components: digits 1-6") from None
    return grids, comps
