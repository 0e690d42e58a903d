"""What a pantograph sees of a line, whatever solves the line: the track.

The interaction needs more than a body's matrices: where the contact wires run and how
high they hang at equilibrium, the exact tensioned-beam elements a contact point moves
along, the droppers (which slacken), the steady arms whose uplift is recorded and the
damping. A :class:`Track` holds all of that with every degree of freedom named by a key
``6 * node id + component`` (component 0-5: ux uy uz rx ry rz), so the full line, a
reduced body and a chain of bodies each find their own rows for it. It is stored in a
body file (group ``/track``) or beside a chain (``track.h5``); layout, SI units::

    /track              attrs: model, rayleigh (a [1/s], b [s]: C = a M + b K)
    /track/wires/<i>    attrs: name, section
        x, z, slope     (m + 1,)   node abscissae, static height [m], slope [1]
        keys            (m + 1, 2) DOF keys of (uz, ry) per node, -1 where constrained
        shape, k, h, green         the exact elements (optional; see solvers.tension_beam):
                        (m, 4, 4), (m,) [1/m], (m,) [m], (m, G) [m/N]
    /track/droppers     keys, index, value (nnz,): elongation vectors as (DOF key, dropper,
                        coefficient) triplets; N0 (d,) [N] static force, k (d,) [N/m]
    /track/supports     keys (s,), x (s,) [m], names (s,)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catenary_io.errors import FormatError, Problem

TRACK = {
    "track/wires/*/x": ("m", "contact-wire node abscissae along the track, ascending"),
    "track/wires/*/z": ("m", "static height of each node"),
    "track/wires/*/slope": ("1", "static slope dz/dx at each node"),
    "track/wires/*/keys": ("none", "(node, 2) DOF keys 6 * node id + component of uz and "
                           "ry (-1: constrained)"),
    "track/wires/*/shape": ("1", "(element, 4, 4) exact tensioned-beam shape coefficients"),
    "track/wires/*/k": ("m^-1", "sqrt(N / EI) of each element"),
    "track/wires/*/h": ("m", "element length"),
    "track/wires/*/green": ("m/N", "(element, G) clamped element's deflection under a unit "
                            "load at G points along it"),
    "track/droppers/keys": ("none", "DOF key of each elongation-vector entry"),
    "track/droppers/index": ("none", "dropper of each elongation-vector entry"),
    "track/droppers/value": ("1", "elongation per unit displacement of that DOF"),
    "track/droppers/N0": ("N", "static dropper force"),
    "track/droppers/k": ("N/m", "axial stiffness of each dropper"),
    "track/supports/keys": ("none", "DOF key of the contact wire's uz at each steady arm"),
    "track/supports/x": ("m", "steady-arm abscissae"),
    "track/supports/names": ("none", "steady-arm names"),
}
EXACT = ("shape", "k", "h", "green")


@dataclass(frozen=True)
class WireTrack:
    """One contact wire: its nodes along x with (uz, ry) DOF keys, and its elements."""

    name: str
    section: str
    x: np.ndarray
    z: np.ndarray
    slope: np.ndarray
    keys: np.ndarray
    shape: np.ndarray | None = None
    k: np.ndarray | None = None
    h: np.ndarray | None = None
    green: np.ndarray | None = None


@dataclass(frozen=True)
class Track:
    """The line as the pantograph sees it (see the module docstring)."""

    model: str
    wires: tuple[WireTrack, ...]
    dropper_keys: np.ndarray
    dropper_index: np.ndarray
    dropper_value: np.ndarray
    N0: np.ndarray
    k_dropper: np.ndarray
    support_keys: np.ndarray
    support_x: np.ndarray
    support_names: tuple[str, ...]
    rayleigh: tuple[float, float]

    @property
    def extent(self) -> tuple[float, float]:
        """The contact wires' range along the track [m]."""
        return (min(float(w.x[0]) for w in self.wires), max(float(w.x[-1]) for w in self.wires))

    def keys(self) -> np.ndarray:
        """Every DOF key the track names (unique, sorted)."""
        parts = [w.keys.reshape(-1) for w in self.wires] + [self.dropper_keys,
                                                            self.support_keys]
        k = np.concatenate(parts)
        return np.unique(k[k >= 0])


def write_track(where, track: Track) -> None:
    """Write ``track`` into the open HDF5 file or group ``where`` as ``/track``."""
    from catenary_io.h5layout import put

    g = where.create_group("track")
    g.attrs.update(model=track.model, rayleigh=np.asarray(track.rayleigh, float))
    wires = g.create_group("wires")
    for i, w in enumerate(track.wires):
        wg = wires.create_group(str(i))
        wg.attrs.update(name=w.name, section=w.section)
        for name in ("x", "z", "slope", "keys") + EXACT:
            if getattr(w, name) is not None:
                put(wg, name, getattr(w, name), TRACK)
    d = g.create_group("droppers")
    for name, value in (("keys", track.dropper_keys), ("index", track.dropper_index),
                        ("value", track.dropper_value), ("N0", track.N0),
                        ("k", track.k_dropper)):
        put(d, name, value, TRACK)
    s = g.create_group("supports")
    put(s, "keys", track.support_keys, TRACK)
    put(s, "x", track.support_x, TRACK)
    put(s, "names", np.array(track.support_names, dtype="S"), TRACK)


def save_track(path: str | Path, track: Track) -> Path:
    """A file holding only ``track`` (beside a chain), written atomically."""
    import h5py

    from catenary_io.atomic import atomic_path

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(format="catenary-track", version=1)
        write_track(f, track)
    return Path(path)


def has_track(path: str | Path) -> bool:
    import h5py

    with h5py.File(path, "r") as f:
        return "track" in f


def read_track(path: str | Path) -> Track:
    """The ``/track`` group of a body file or a track file; FormatError naming the file
    and the dataset when it is missing or inconsistent."""
    from catenary_io.hdf5 import attribute, dataset, has, members, open_file, text

    with open_file(path) as f:
        if not has(f, "track"):
            raise FormatError(Problem("has no /track group: the body was written without "
                                      "its contact wires and droppers, so no pantograph "
                                      "can run on it (reduce the line again with this "
                                      "version)", str(path), field="/track"))
        wires = tuple(_wire(f, f"track/wires/{i}", path)
                      for i in sorted(members(f, "track/wires"), key=int))
        d = {n: dataset(f, f"track/droppers/{n}", 1, "i" if n in ("keys", "index") else "f")
             for n in ("keys", "index", "value", "N0", "k")}
        names = tuple(text(v) for v in dataset(f, "track/supports/names", 1, finite=False))
        track = Track(text(attribute(f["track"], "model", "")), wires, d["keys"], d["index"],
                      d["value"], d["N0"], d["k"],
                      dataset(f, "track/supports/keys", 1, "i"),
                      dataset(f, "track/supports/x", 1), names,
                      tuple(float(v) for v in np.asarray(attribute(f["track"], "rayleigh",
                                                                   (0.0, 0.0)), float)))
    _check(track, path)
    return track


def _wire(f, name: str, path) -> WireTrack:
    from catenary_io.hdf5 import attribute, dataset, has, text

    x = dataset(f, f"{name}/x", 1)
    parts = {n: dataset(f, f"{name}/{n}", 1) for n in ("z", "slope")}
    keys = dataset(f, f"{name}/keys", 2, "i")
    exact = {n: dataset(f, f"{name}/{n}", {"shape": 3, "green": 2}.get(n, 1))
             for n in EXACT if has(f, f"{name}/{n}")}
    m = len(x)
    bad = (m < 2 or np.any(np.diff(x) <= 0) or any(len(v) != m for v in parts.values())
           or keys.shape != (m, 2)
           or any(len(v) != m - 1 for v in exact.values()))
    if bad or (exact and len(exact) != len(EXACT)):
        raise FormatError(Problem("a contact wire's nodes must advance along x, with one "
                                  "z, slope and key pair per node and one exact element "
                                  "per interval", str(path), field=f"/{name}"))
    return WireTrack(text(attribute(f[name], "name", "")), text(attribute(f[name], "section",
                                                                          "")),
                     x, parts["z"], parts["slope"], keys, **exact)


def _check(t: Track, path) -> None:
    n_d = len(t.N0)
    problems = []
    if not t.wires:
        problems.append("no contact wire")
    if not (len(t.dropper_keys) == len(t.dropper_index) == len(t.dropper_value)):
        problems.append("/track/droppers keys, index and value differ in length")
    elif len(t.dropper_index) and (t.dropper_index.min() < 0 or t.dropper_index.max() >= n_d):
        problems.append("/track/droppers/index points past the droppers")
    if len(t.k_dropper) != n_d or np.any(t.k_dropper <= 0):
        problems.append("/track/droppers/k must hold one positive stiffness per dropper")
    if not (len(t.support_keys) == len(t.support_x) == len(t.support_names)):
        problems.append("/track/supports keys, x and names differ in length")
    if problems:
        raise FormatError(Problem("not a consistent track: " + "; ".join(problems),
                                  str(path), field="/track"))
