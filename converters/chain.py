"""The ``reduce --max-coordinates`` pipeline: form-found line -> chain of bodies, each
within the cap, with their consumers' files and the chain's checks.

The chain is a folder (:mod:`catenary_io.chain_file`): ``chain.json``, a body file per
body, ``track.h5`` (the line as a pantograph sees it, :mod:`catenary_io.track`) and,
where asked, each body's SID_FEM and MBDyn ``.fem`` and the MBDyn main-input
fragment that joins them. The checks (the joined chain against the full model: frequencies
paired by MAC, static deflection at the contact wire's survey points, mass) are stored in
``chain.json`` and in every body's file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from catenary_io.chain_file import TRACK_FILE
from catenary_io.errors import InputError
from catenary_io.model import Model
from converters.consumers import DEFAULT_ROLES, line_track, write_consumers
from solvers.body_engine import CONTACT_POINT_ROLES, interaction_attachment
from solvers.formfinding import equilibrium

#: the chain's attachment vectors by default (:func:`interaction_attachment`)
CHAIN_ATTACHMENT_ROLES = CONTACT_POINT_ROLES
__all__ = ["CHAIN_ATTACHMENT_ROLES", "interaction_attachment", "reduce_line_chain",
           "chain_summary", "write_line_track"]


def reduce_line_chain(model: Model, folder: Path, max_coordinates: int, *,
                      fmax: float = 30.0, mode_factor: float = 2.5, roles=DEFAULT_ROLES,
                      attachment_roles=CHAIN_ATTACHMENT_ROLES, static=None, full_modes=None,
                      sid: bool = False, mbdyn: bool = False, mbdyn_nodes: str = "points",
                      damping: float = 0.02, damping_band=None, cuts_at: str = "mid-span",
                      check: bool = True, progress=None, exact_contact_wire: bool = False):
    """Reduce ``model`` to a chain of Craig-Bampton bodies of at most ``max_coordinates``
    each (fixed-interface modes to ``mode_factor * fmax``) and write it into ``folder``.
    ``check``: join the chain and compare it with the full model below ``fmax`` (needs
    the full model's modes: ``full_modes`` when already solved; with
    ``exact_contact_wire``, those of the line with the exact bending, as the checks then
    are). Returns the chain."""
    from catenary_io.chain_file import body_file, write_chain
    from solvers.assembly import prepare
    from solvers.body_checks import contact_wire_points
    from solvers.chain import checked_chain, reduce_chain
    from solvers.dynamics import bending_change_at
    from solvers.modes import EigenRequest, solve_modes

    model, static = equilibrium(model, static)
    pts = model.points
    interface = np.unique(pts.node[np.isin(pts.role, list(roles))])
    attach = interaction_attachment(model, attachment_roles) if len(attachment_roles) \
        else np.zeros(0, np.int64)
    if len(attachment_roles) and not len(attach):
        raise InputError(f"no contact-wire survey points with roles "
                         f"{', '.join(attachment_roles)} for attachment vectors")
    asm = prepare(model)
    chain = reduce_chain(model, static, mode_factor * fmax, max_coordinates,
                         interface_nodes=interface, attachment_nodes=attach, assembly=asm,
                         cuts_at=cuts_at, progress=progress,
                         exact_contact_wire=exact_contact_wire)
    full = change = None
    if check:
        change = bending_change_at(model, asm, static) if exact_contact_wire else None
        full = (full_modes if full_modes is not None
                else solve_modes(model, static, EigenRequest(0.0, fmax), assembly=asm,
                                 stiffness_change=change))
    chain = checked_chain(chain, model, asm, static, fmax, full=full, mode_factor=mode_factor,
                          load_nodes=contact_wire_points(model, attach), damping=damping,
                          band=damping_band, stiffness_change=change)
    band = chain.checks["damping_band_hz"]
    files = {}
    folder = Path(folder)
    for k, body in enumerate(chain.bodies):
        stem = Path(body_file(k)).stem
        names = {}
        if sid or mbdyn:
            D = body.rayleigh_damping(damping, *band)
            if sid:
                names["sid"] = f"{stem}.sid"
            if mbdyn:
                names["mbdyn"] = f"{stem}.fem"
            write_consumers(model, body, D, mbdyn=folder / names["mbdyn"] if mbdyn else None,
                            sid=folder / names["sid"] if sid else None, nodes=mbdyn_nodes,
                            title=f"{model.name} body {k + 1}")
        files[k] = names
    write_chain(folder, chain, model.name, files)
    write_line_track(folder / TRACK_FILE, model, static)
    return chain


def write_line_track(path: Path, model: Model, static) -> Path:
    """The line's track (:func:`converters.consumers.line_track`) into ``path``."""
    from catenary_io.track import save_track

    return save_track(path, line_track(model, static))


def chain_summary(chain) -> str:
    """The chain and its checks in words."""
    c = chain.checks
    sizes = [b.size for b in chain.bodies]
    text = (f"{len(chain.bodies)} bodies of {min(sizes)}-{max(sizes)} coordinates (cap "
            f"{c['max_coordinates']}), {chain.size} joined, {c['cut_nodes']} cut nodes shared")
    if "chain_max_frequency_error" in c:
        text += (f"; {c['chain_full_modes_below_fmax']} modes below {c['fmax_hz']:g} Hz "
                 f"within {100 * c['chain_max_frequency_error']:.2f} % (pairs by MAC; each "
                 f"full mode {100 * c['chain_subspace_min']:.2f} % in the chain's span)")
    if "chain_static_deflection_error" in c:
        text += (f"; static deflection at {c['chain_static_load_points']} contact-wire points "
                 f"within {100 * c['chain_static_deflection_error']:.2g} %")
    if "chain_mass_error" in c:
        text += f"; mass {c['chain_mass']:.1f} kg ({c['chain_mass_error']:.1e} from the model's)"
    return text
