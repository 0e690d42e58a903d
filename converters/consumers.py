"""A reduced body's files for its consumers besides the body file: the multibody codes'
(MBDyn's ``.fem``, SID_FEM) at the exported nodes, with the tension anchors SID_FEM names,
and the line's track a pantograph run on the body needs. Shared by the single body's
pipeline (:mod:`converters.reduce`) and the chain's (:mod:`converters.chain`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from catenary_io.errors import InputError
from catenary_io.model import Model, id_positions

#: survey point roles whose nodes' vertical DOF are a line body's interface by default
DEFAULT_ROLES = ("support", "steady_arm")


def line_track(model: Model, static):
    """The track of the line at ``static`` (what a pantograph run on its body needs:
    contact wires, droppers, steady arms, damping)."""
    from solvers.body_engine import track_of
    from solvers.dynamics import linearise

    return track_of(linearise(model, static))


def write_consumers(model: Model, body, damping: np.ndarray, *, mbdyn: Path | None = None,
                    sid: Path | None = None, nodes: str = "points", title: str = "") -> None:
    """A body's files for the multibody codes: MBDyn's ``.fem`` and SID_FEM, at the
    exported ``nodes`` (:func:`export_nodes`), with the damping matrix ``damping``."""
    pos = export_nodes(model, body, nodes)
    if mbdyn is not None:
        from catenary_io.mbdyn import write_mbdyn_fem

        # every node's mass (group 11, for a moving modal node) only when all are exported:
        # otherwise the rigid-body inertia (group 12), right for a clamped line; in the
        # body's free-interface modes, where M, K and D are diagonal (MBDyn notes that
        # the Craig-Bampton ones are not, and its modal damping options assume diagonal)
        write_mbdyn_fem(mbdyn, body, body.node_ids[pos], body.xyz[pos], damping=damping,
                        title=title, all_masses=nodes == "all", coordinates="normal")
    if sid is not None:
        from catenary_io.sid import write_sid

        anchors = tension_anchors(model, body)
        pos = np.union1d(pos, [p for items in anchors.values() for p, _ in items]).astype(int)
        write_sid(sid, body, pos, anchors, damping, title=title)


def tension_anchors(model: Model, body) -> dict:
    """``{group index: [(node position in the body, unit pull direction)]}``: where each
    tension group of the body is pulled (the model's tension forces on the body's nodes;
    a body of a chain holds some of them, or none)."""
    role_of = {}
    for i, w in enumerate(model.wires):
        for n in model.wire_nodes(i):
            role_of.setdefault(int(n), w.role)
    out: dict = {}
    pos = id_positions(body.node_ids, model.forces.node)
    for node, vec, p in zip(model.forces.node, model.forces.vector, pos, strict=True):
        role = role_of.get(int(node))
        norm = float(np.linalg.norm(vec))
        if role in body.groups and norm > 0 and p >= 0:
            out.setdefault(body.groups.index(role), []).append((int(p), vec / norm))
    return out


def export_nodes(model: Model, body, which: str) -> np.ndarray:
    """Node positions to export: ``interface``, ``points`` (interface plus every survey
    point: supports, droppers, steady arms, clamps) or ``all``."""
    inter = np.unique(body.interface_dofs // 6)
    if which == "interface":
        return inter
    if which == "points":  # (positions in the body: a chain's body holds part of the line)
        pts = id_positions(body.node_ids, model.points.node)
        return np.union1d(inter, pts[pts >= 0])
    if which == "all":
        return np.arange(len(body.node_ids))
    raise InputError(f"export nodes must be interface, points or all, not {which!r}")
