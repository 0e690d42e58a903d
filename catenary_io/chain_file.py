"""The chain description: which bodies make the line and how they join (JSON, SI units).

A chain of reduced bodies (:class:`catenary_io.body.Chain`) is a folder: one body file per body
(``body_01.h5`` ... in :mod:`catenary_io.flexbody`'s layout, plus the consumers' files
written beside it) and ``chain.json``, which any JSON reader takes::

    {"format": "catenary-chain", "version": 1,
     "units": {"length": "m", "mass": "kg", "frequency": "Hz", "force": "N"},
     "model": "...", "fixed_interface_cutoff_hz": 75.0, "max_coordinates": 2000,
     "bodies": [{"index": 0, "file": "body_01.h5", "section": "S1",
                 "extent_m": [x0, x1], "coordinates": 1890,
                 "interface": [{"node": 1234, "component": "uz", "xyz_m": [x, y, z]}, ...],
                 "files": {"sid": "body_01.sid", "mbdyn": "body_01.fem"}}, ...],
     "files": {"mbdyn": "chain.mbd"},
     "joints": [{"bodies": [0, 1], "nodes": [{"node": 1234, "xyz_m": [...],
                 "components": ["ux", "uz", "ry"]}, ...]}, ...],
     "checks": {...}}

A body's interface coordinate *is* the displacement of the DOF it names (Craig-Bampton),
so two bodies join by making their coordinates of the same (node, component) one: the
``joints`` list says which; in a multibody code that is a rigid joint of the two bodies'
nodes there, in all the components listed (``chain.mbd``, MBDyn's main input of the
chain, does that: :func:`catenary_io.mbdyn.chain_cards`). Components: ux, uy, uz
(translations [m]), rx, ry, rz (rotations [rad]). Numbers that are not finite are
written as null.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from catenary_io.atomic import write_text
from catenary_io.body import Chain
from catenary_io.errors import FormatError, Problem

FORMAT = "catenary-chain"
VERSION = 1
COMPONENTS = ("ux", "uy", "uz", "rx", "ry", "rz")
MBDYN_INPUT = "chain.mbd"  # the MBDyn main input joining the bodies
TRACK_FILE = "track.h5"  # the line as a pantograph sees it (catenary_io.track)


def body_file(k: int) -> str:
    return f"body_{k + 1:02d}.h5"


def _plain(value):
    """JSON-ready: numpy scalars and arrays to lists, non-finite numbers to None."""
    if isinstance(value, Mapping):  # a dict, or a chain's Checks
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def chain_description(chain: Chain, model_name: str = "", files: dict | None = None) -> dict:
    """The ``chain.json`` content of a :class:`catenary_io.body.Chain`; ``files``: per body
    index, the consumers' files written beside it (``{"sid": name, ...}``)."""
    bodies = []
    for k, b in enumerate(chain.bodies):
        keys = chain.interface_keys(k)
        pos = {int(n): i for i, n in enumerate(b.node_ids)}
        bodies.append({
            "index": k, "file": body_file(k), "section": chain.sections[k],
            "extent_m": chain.extents[k], "coordinates": int(b.size),
            "interface": [{"node": int(n), "component": COMPONENTS[int(c)],
                           "xyz_m": b.xyz[pos[int(n)]] if b.xyz is not None else None}
                          for n, c in keys],
            "files": (files or {}).get(k, {})})
    joints = []
    for j in chain.joints():
        a, c = j["bodies"]
        keys = chain.interface_keys(a)
        other = {tuple(x) for x in chain.interface_keys(c).tolist()}
        pos = {int(n): i for i, n in enumerate(chain.bodies[a].node_ids)}
        nodes = []
        for n in j["nodes"]:
            comps = [COMPONENTS[int(cc)] for nn, cc in keys if nn == n and (nn, cc) in other]
            nodes.append({"node": int(n), "components": comps,
                          "xyz_m": chain.bodies[a].xyz[pos[int(n)]]})
        joints.append({"bodies": [int(a), int(c)], "nodes": nodes})
    return _plain({"format": FORMAT, "version": VERSION,
                   "units": {"length": "m", "mass": "kg", "frequency": "Hz", "force": "N"},
                   "model": model_name, "bodies": bodies, "joints": joints,
                   "fixed_interface_cutoff_hz": chain.checks.get("fixed_interface_cutoff_hz"),
                   "max_coordinates": chain.checks.get("max_coordinates"),
                   "checks": chain.checks})


def write_chain(folder: str | Path, chain: Chain, model_name: str = "",
                files: dict | None = None) -> Path:
    """Write every body's file and ``chain.json`` into ``folder`` (each atomically; the
    description last, so a folder with a ``chain.json`` has all its bodies). Where every
    body has its MBDyn ``.fem`` (``files[k]["mbdyn"]``, written already), also
    ``chain.mbd``, the MBDyn main input that joins them
    (:func:`catenary_io.mbdyn.chain_main_input`: no loads, one step; the description
    names it under ``files``)."""
    from catenary_io.flexbody import write_body

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for k, b in enumerate(chain.bodies):
        write_body(folder / body_file(k), b, f"{model_name} body {k + 1}")
    description = chain_description(chain, model_name, files)
    if all("mbdyn" in (files or {}).get(k, {}) for k in range(len(chain.bodies))):
        from catenary_io.mbdyn import chain_main_input

        write_text(folder / MBDYN_INPUT, chain_main_input(description, folder))
        description["files"] = {"mbdyn": MBDYN_INPUT}
    text = json.dumps(description, indent=1, allow_nan=False)
    return write_text(folder / "chain.json", text + "\n")


def read_chain(path: str | Path) -> Chain:
    """A chain from its folder or its ``chain.json``: the :class:`catenary_io.body.Chain`
    with every body read back; a description that does not match its bodies raises
    FormatError naming the file and the entry."""
    from catenary_io.flexbody import read_body

    path = Path(path)
    if path.is_dir():
        path = path / "chain.json"
    src = str(path)
    try:
        data = json.loads(path.read_text("utf-8"))
    except FileNotFoundError:
        raise FormatError(Problem("chain description not found", src)) from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(Problem(f"not a chain description ({exc})", src)) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise FormatError(Problem(f"not a {FORMAT} file", src, field="format"))
    if data.get("version") != VERSION:
        raise FormatError(Problem(f"version {data.get('version')!r}, this reader takes "
                                  f"{VERSION}", src, field="version"))
    entries = data.get("bodies")
    if not isinstance(entries, list) or not entries:
        raise FormatError(Problem("no bodies listed", src, field="bodies"))
    bodies, extents, sections = [], [], []
    for k, e in enumerate(entries):
        try:
            body = read_body(path.parent / str(e["file"]))
            extents.append([float(x) for x in e["extent_m"]])
            sections.append(str(e["section"]))
        except (KeyError, TypeError, ValueError):
            raise FormatError(Problem("needs file, extent_m [x0, x1] and section", src,
                                      field="bodies", entity=f"body {k}")) from None
        if body.size != e.get("coordinates"):
            raise FormatError(Problem(f"{e['file']} has {body.size} coordinates, the "
                                      f"description {e.get('coordinates')}", src,
                                      field="bodies", entity=f"body {k}"))
        bodies.append(body)
    checks = {k: np.asarray(v) if isinstance(v, list) else v
              for k, v in (data.get("checks") or {}).items()}
    return Chain(tuple(bodies), np.array(extents, float), tuple(sections), checks)
