"""Flexible-body files: a reduced catenary as HDF5 (documented, versioned schema).

Every dataset carries ``units`` and ``description`` attributes (the complete table is
:data:`catenary_io.h5layout.BODY`, with the units of the reduced coordinates); large
arrays are gzip-compressed, so any HDF5 tool reads them. Layout, format
``catenary-flexbody`` version 1 (SI units)::

    /                      attrs: format, version, created_by, model, groups (tension group
                           names), reduction ("Craig-Bampton")
    /nodes/ids             (n,)       node ids of the full model
    /nodes/xyz             (n, 3)     equilibrium positions [m]
    /nodes/mass            (n,)       lumped translational mass per node [kg]
    /free_dofs             (f,)       global DOF (6 * node position + component) of the rows
    /interface_dofs        (b,)       global DOF of the interface coordinates
    /basis                 (f, r)     reduced -> free-DOF displacements
    /M, /K, /K_E           (r, r)     reduced mass, stiffness at the reduction tensions, and
                                      its elastic part
    /K_G                   (g, r, r)  geometric stiffness per unit tension of each group
    /tensions              (g,)       [N] tensions the body was reduced at
    /fixed_interface_hz    (q,)       fixed-interface natural frequencies
    /checks                attrs: the checks computed with the reduction
    /track                 (optional) the line as a pantograph sees it: contact wires,
                           droppers, steady arms, damping (catenary_io/track.py)

Version 2 adds, for a body regulated over a tension range (optional group)::

    /regulated/scales      (s,)       tension scales of the samples, ascending, 1 among them
    /regulated/K, /regulated/M (s, r, r) reduced stiffness less the droppers' tangent, and
                                      mass, of the line regulated (form-found again) at
                                      each scale, on the same basis
    /regulated/droppers/C  (d, 3, r)  reduced end-translation differences of each dropper
    /regulated/droppers/EA, k_given (d,) [N], [N/m] (NaN: EA / L0 applies)
    /regulated/droppers/L0, length, N (s, d) unstressed length, length [m], force [N]
    /regulated/droppers/axis (s, d, 3) unit axis
      (between samples: see catenary_io/body.py; the droppers' tangent
       k e e^T + N / l (I - e e^T) is rebuilt from their interpolated state)

A version 1 file is a version 2 file without that group.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from catenary_io import __version__
from catenary_io.atomic import atomic_path
from catenary_io.body import Droppers, ReducedBody
from catenary_io.errors import FormatError, Problem

FORMAT = "catenary-flexbody"
VERSION = 2
ARRAYS = ("free_dofs", "interface_dofs", "basis", "M", "K", "K_E", "K_G", "tensions",
          "fixed_interface_hz")
DROPPER_ARRAYS = ("C", "EA", "k_given", "L0", "length", "N", "axis")


def write_body(path: str | Path, body: ReducedBody, model_name: str = "",
               track=None) -> Path:
    """Write a :class:`catenary_io.body.ReducedBody` (atomically), with the line's
    :class:`catenary_io.track.Track` as ``/track`` when given (what a pantograph run on
    the body needs besides its matrices)."""
    import h5py

    from catenary_io.h5layout import BODY, put

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(format=FORMAT, version=VERSION, model=model_name,
                       created_by=f"catenary-toolkit {__version__}",
                       groups=np.array(body.groups, dtype="S16"), reduction="Craig-Bampton")
        nodes = f.create_group("nodes")
        put(nodes, "ids", body.node_ids, BODY)
        if body.xyz is not None:
            put(nodes, "xyz", body.xyz, BODY)
            put(nodes, "mass", body.node_mass, BODY)
        for name in ARRAYS:
            put(f, name, getattr(body, name), BODY)
        if body.sample_scales is not None:
            reg = f.create_group("regulated")
            put(reg, "scales", body.sample_scales, BODY)
            put(reg, "K", body.K_samples, BODY)
            put(reg, "M", body.M_samples, BODY)
            drops = reg.create_group("droppers")
            for name in DROPPER_ARRAYS:
                put(drops, name, getattr(body.droppers, name), BODY)
        g = f.create_group("checks")
        for k, v in body.checks.items():
            g.attrs[k] = v
        if track is not None:
            from catenary_io.track import write_track

            write_track(f, track)
    return Path(path)


NDIM = {"free_dofs": 1, "interface_dofs": 1, "basis": 2, "M": 2, "K": 2, "K_E": 2, "K_G": 3,
        "tensions": 1, "fixed_interface_hz": 1}
DROPPER_NDIM = {"C": 3, "EA": 1, "k_given": 1, "L0": 2, "length": 2, "N": 2, "axis": 3}
SYMMETRY_RTOL = 1e-8  # of the largest entry: the projections are symmetric to rounding


def read_body(path: str | Path) -> ReducedBody:
    """Read a body file back into a :class:`catenary_io.body.ReducedBody`. A missing,
    unreadable, misshapen or non-finite dataset, arrays that disagree in size, DOF
    numbers outside the nodes, a mass that is not symmetric positive definite or a
    stiffness that is not symmetric raise FormatError naming the file and the dataset."""
    from catenary_io.hdf5 import (
        attribute,
        attributes,
        dataset,
        group,
        has,
        ids,
        open_checked,
        text,
    )
    with open_checked(path, FORMAT, VERSION) as f:
        data = {name: dataset(f, name, NDIM[name], "i" if name.endswith("dofs") else "f")
                for name in ARRAYS}
        groups = attribute(f, "groups")
        if groups is None:
            raise FormatError(Problem("attribute 'groups' (the tension groups) is missing",
                                      str(path), field="groups"))
        groups = tuple(text(g) for g in np.atleast_1d(groups))
        checks = attributes(group(f, "checks")) if has(f, "checks") else {}
        node_ids = ids(f, "nodes/ids")
        xyz = dataset(f, "nodes/xyz", 2) if has(f, "nodes/xyz") else None
        mass = dataset(f, "nodes/mass", 1) if has(f, "nodes/mass") else None
        problems = _body_problems(data, groups, node_ids, xyz, mass)
        if problems:
            raise FormatError(Problem("not a consistent body: " + "; ".join(problems),
                                      str(path)))
        if has(f, "regulated"):
            data.update(_regulated(f, data["M"].shape[0]))
    return ReducedBody(node_ids, groups=groups, checks=checks, xyz=xyz, node_mass=mass, **data)


def _asymmetric(a: np.ndarray) -> bool:
    """True unless ``a`` (..., r, r) equals its transpose to SYMMETRY_RTOL."""
    scale = float(np.abs(a).max()) if a.size else 0.0
    return bool(np.abs(a - np.swapaxes(a, -1, -2)).max(initial=0.0) > SYMMETRY_RTOL * scale)


def _positive_definite(a: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        return False
    return True


def _body_problems(data: dict, groups, node_ids, xyz, mass) -> list[str]:
    """What makes the arrays of a body file inconsistent (the file's own sizes)."""
    r = data["M"].shape[0]
    n_free = data["basis"].shape[0]
    free, interface = data["free_dofs"], data["interface_dofs"]
    problems = []
    for name in ("M", "K", "K_E"):
        if data[name].shape != (r, r):
            problems.append(f"/{name} is {data[name].shape}, expected ({r}, {r})")
    if r == 0 or data["basis"].shape[1] != r:
        problems.append(f"/basis has {data['basis'].shape[1]} columns, /M {r}")
    if len(free) != n_free:
        problems.append(f"/free_dofs has {len(free)} rows, /basis {n_free}")
    if data["K_G"].shape[1:] != (r, r) or len(data["K_G"]) != len(data["tensions"]) \
            or len(groups) != len(data["tensions"]):
        problems.append(f"/K_G {data['K_G'].shape}, /tensions {data['tensions'].shape} "
                        f"and {len(groups)} groups disagree")
    if xyz is not None and (xyz.shape != (len(node_ids), 3) or mass is None
                            or mass.shape != (len(node_ids),)):
        problems.append("/nodes/xyz and /nodes/mass must have one row per /nodes/ids")
    if len(free) and (free.min() < 0 or free.max() >= 6 * len(node_ids)):
        problems.append("/free_dofs points past the nodes' DOF")
    if len(np.unique(free)) != len(free) or len(np.unique(interface)) != len(interface):
        problems.append("/free_dofs or /interface_dofs repeats a DOF")
    if not np.all(np.isin(interface, free)) or len(interface) > r:
        problems.append("/interface_dofs must be free DOF, at most one per reduced coordinate")
    if problems:
        return problems  # the checks below need the sizes right
    for name in ("K", "K_E", "K_G"):
        if _asymmetric(data[name]):
            problems.append(f"/{name} is not symmetric")
    if _asymmetric(data["M"]) or not _positive_definite(data["M"]):
        problems.append("/M is not symmetric positive definite")
    for name, value in (("tensions", data["tensions"]),
                        ("fixed_interface_hz", data["fixed_interface_hz"]),
                        ("nodes/mass", mass if mass is not None else np.zeros(0))):
        if np.any(value < 0):
            problems.append(f"/{name} holds a negative value")
    return problems


def _regulated(f, r: int) -> dict:
    """The regulated samples (version 2), checked against the body's size ``r``."""
    from catenary_io.hdf5 import dataset, refuse_unless

    scales = dataset(f, "regulated/scales", 1)
    refuse_unless(f, np.all(scales > 0) and np.all(np.diff(scales) > 0)
                  and np.any(scales == 1.0), "regulated/scales",
                  "must be ascending positive scales with 1 among them")
    s = len(scales)
    K, M = dataset(f, "regulated/K", 3), dataset(f, "regulated/M", 3)
    for name, value in (("K", K), ("M", M)):
        refuse_unless(f, value.shape == (s, r, r), f"regulated/{name}",
                      f"is {value.shape}, expected ({s}, {r}, {r})")
        refuse_unless(f, not _asymmetric(value), f"regulated/{name}", "is not symmetric")
    refuse_unless(f, all(_positive_definite(m) for m in M), "regulated/M",
                  "holds a mass that is not positive definite")
    drop = {name: dataset(f, f"regulated/droppers/{name}", DROPPER_NDIM[name],
                          finite="nan" if name == "k_given" else True)
            for name in DROPPER_ARRAYS}
    d = len(drop["EA"])
    want = {"C": (d, 3, r), "EA": (d,), "k_given": (d,), "L0": (s, d), "length": (s, d),
            "N": (s, d), "axis": (s, d, 3)}
    for name, shape in want.items():
        refuse_unless(f, drop[name].shape == shape, f"regulated/droppers/{name}",
                      f"is {drop[name].shape}, expected {shape}")
    for name in ("EA", "L0", "length"):
        refuse_unless(f, np.all(drop[name] > 0), f"regulated/droppers/{name}",
                      "holds a value not above 0")
    refuse_unless(f, np.all(np.isnan(drop["k_given"]) | (drop["k_given"] > 0)),
                  "regulated/droppers/k_given", "holds a stiffness not above 0")
    return {"sample_scales": scales, "K_samples": K, "M_samples": M,
            "droppers": Droppers(**drop)}
