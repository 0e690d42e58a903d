"""The interaction file: an interaction run's time histories, settings and statistics in
HDF5, written from and read back as one :class:`catenary_io.contact.InteractionRecord`.

Layout, format ``catenary-interaction`` version 1 (SI units)::

    /                          attrs: format, version, speed_kmh, engine, dt, alpha,
                               analysis_start, analysis_end, filter, complete, info (JSON),
                               created_by
    /settings                  attrs: every InteractionSettings field that is set
    /time                      (t,)   [s]
    /pantographs/<k>/x         (t,)   contact point [m]
    /pantographs/<k>/force     (t,)   contact force, unfiltered [N]
    /pantographs/<k>/force_filtered (t,) low-passed as the statistics [N]
    /pantographs/<k>/head      (t,)   head height [m]
    /pantographs/<k>/contacts  (t,)   contact wires touched
    /pantographs/<k>/wire_uplift (t,) dynamic uplift of the wire under the contact [m]
                               (NaN where no wire is under it; where the run recorded it)
                               attrs: name, behind_m, static_force_N and the statistics
    /supports/x                (s,)   steady-arm positions [m]
    /supports/name             (s,)
    /supports/uplift           (t, s) dynamic contact-wire uplift [m]

Files written before ``/settings`` and ``info`` existed read with the settings' defaults
for what they do not hold.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from catenary_io import __version__
from catenary_io.atomic import atomic_path
from catenary_io.contact import (
    ContactStatistics,
    InteractionRecord,
    InteractionResult,
    InteractionSettings,
    PanTrace,
)
from catenary_io.errors import CatenaryError, FormatError, Problem
from catenary_io.hdf5 import (
    attribute,
    attributes,
    dataset,
    group,
    has,
    members,
    number_attribute,
    open_checked,
    refuse_unless,
    same_length,
    text,
)

INTERACTION_FORMAT = "catenary-interaction"
INTERACTION_VERSION = 1
PANTOGRAPH_ARRAYS = ("x", "force", "force_filtered", "head", "contacts")
STATISTICS = ("mean", "std", "stat_max", "stat_min", "max", "min", "uplift_mm", "loss_percent")


def write_interaction(path: str | Path, record: InteractionRecord) -> Path:
    """Write ``record`` to ``path`` (atomically)."""
    import h5py

    from catenary_io.h5layout import INTERACTION, put

    result, stats = record.result, record.statistics
    s = result.settings
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(format=INTERACTION_FORMAT, version=INTERACTION_VERSION,
                       speed_kmh=s.speed_kmh, engine=result.engine, dt=s.dt, alpha=s.alpha,
                       analysis_start=result.analysis[0], analysis_end=result.analysis[1],
                       filter=stats[0].filter if stats else "", complete=result.complete,
                       info=json.dumps(result.info, default=float),
                       created_by=f"catenary-toolkit {__version__}")
        f.create_group("settings").attrs.update(
            {k: v for k, v in dataclasses.asdict(s).items() if v is not None})
        put(f, "time", result.t, INTERACTION)
        for k, (p, st, ff) in enumerate(zip(result.pans, stats, record.filtered, strict=True)):
            g = f.create_group(f"pantographs/{k}")
            for name, data in (("x", p.x), ("force", p.force), ("force_filtered", ff),
                               ("head", p.head), ("contacts", p.contacts),
                               ("wire_uplift", p.wire_uplift)):
                if data is not None:
                    put(g, name, data, INTERACTION)
            g.attrs.update(name=p.name, behind_m=p.behind, static_force_N=p.static_force)
            g.attrs.update({key: value for key, value in st.as_dict().items()
                            if isinstance(value, int | float)})
        g = f.create_group("supports")
        put(g, "x", result.support_x, INTERACTION)
        put(g, "name", np.array(result.support_names, dtype="S48"), INTERACTION)
        put(g, "uplift", result.support_uplift, INTERACTION)
    return Path(path)


def read_interaction(path: str | Path) -> InteractionRecord:
    """The :class:`InteractionRecord` of an interaction file. A missing, unreadable,
    non-finite or misshapen dataset or attribute, a time that does not increase, a contact
    count that is not a whole number or settings out of their range raise FormatError
    naming the file and the dataset."""
    with open_checked(path, INTERACTION_FORMAT, INTERACTION_VERSION) as f:
        pan_keys = members(f, "pantographs") if has(f, "pantographs") else []
        if not pan_keys or not all(k.isdigit() for k in pan_keys):
            raise FormatError(Problem("group '/pantographs/<k>' is missing or misnamed",
                                      str(path), field="pantographs"))
        time = dataset(f, "time", 1)
        refuse_unless(f, len(time) and np.all(np.diff(time) > 0), "time",
                      "must hold increasing times")
        settings = _settings(f)
        analysis = (number_attribute(f, "analysis_start"), number_attribute(f, "analysis_end"))
        filter_name = text(attribute(f, "filter", ""))
        pans, stats, filtered = [], [], []
        for k in sorted(pan_keys, key=int):
            trace, st, ff = _pantograph(f, k, time, settings, analysis, filter_name)
            pans.append(trace)
            stats.append(st)
            filtered.append(ff)
        names = dataset(f, "supports/name", 1, "S")
        x, uplift = dataset(f, "supports/x", 1), dataset(f, "supports/uplift", 2)
        same_length(f, ["supports/x", "supports/name", "supports/uplift"],
                    [x, names, uplift], [0, 0, 1])
        same_length(f, ["time", "supports/uplift"], [time, uplift], [0, 0])
        result = InteractionResult(
            settings, text(attribute(f, "engine", "")), time, pans, x,
            tuple(text(n) for n in names), uplift, analysis, _info(f),
            bool(attribute(f, "complete", True)))
    return InteractionRecord(result, tuple(stats), tuple(filtered))


def _settings(f) -> InteractionSettings:
    """The run's settings: ``/settings``, or the root's speed, step and alpha."""
    fields = {fl.name: fl for fl in dataclasses.fields(InteractionSettings)}
    if has(f, "settings"):
        raw = attributes(group(f, "settings"))
    else:
        raw = {k: attribute(f, k) for k in ("speed_kmh", "dt", "alpha")}
    values = {}
    for name, value in raw.items():
        if name not in fields or value is None:
            continue
        value = value.item() if isinstance(value, np.generic) else value
        if name == "analysis":
            value = tuple(float(v) for v in np.asarray(value).ravel())
        elif isinstance(value, bytes | np.ndarray):
            value = text(value)
        values[name] = value
    try:
        return InteractionSettings(**values)
    except (CatenaryError, TypeError, ValueError) as exc:
        raise FormatError(Problem(f"group '/settings' does not hold valid settings ({exc})",
                                  str(f.filename), field="settings")) from None


def _pantograph(f, k: str, time, settings, analysis, filter_name):
    """One pantograph's trace, statistics and filtered force."""
    where = f"pantographs/{k}"
    arrays = {name: dataset(f, f"{where}/{name}", 1) for name in PANTOGRAPH_ARRAYS}
    if has(f, f"{where}/wire_uplift"):
        arrays["wire_uplift"] = dataset(f, f"{where}/wire_uplift", 1, finite="nan")
    same_length(f, ["time"] + [f"{where}/{n}" for n in arrays],
                [time, *arrays.values()], [0] * (len(arrays) + 1))
    contacts = arrays["contacts"]
    refuse_unless(f, np.all(contacts >= 0) and np.all(contacts == np.round(contacts)),
                  f"{where}/contacts", "must hold whole numbers >= 0")
    g = group(f, where)
    name = text(attribute(g, "name", ""))
    trace = PanTrace(name, number_attribute(g, "behind_m"), arrays["x"], arrays["force"],
                     arrays["head"], contacts, number_attribute(g, "static_force_N"),
                     arrays.get("wire_uplift"))
    st = ContactStatistics(
        pantograph=name, speed_kmh=settings.speed_kmh,
        **{q: number_attribute(g, q) for q in STATISTICS}, analysis=analysis,
        samples=int(number_attribute(g, "samples", minimum=0)), filter=filter_name)
    return trace, st, arrays["force_filtered"]


def _info(f) -> dict:
    """The run's ``info`` (engine, DOF, steps, timings): JSON in a root attribute."""
    raw = text(attribute(f, "info", "{}"))
    try:
        info = json.loads(raw)
    except ValueError:
        info = None
    if not isinstance(info, dict):
        raise FormatError(Problem(f"attribute 'info' of '/' is {raw[:60]!r}, expected a "
                                  "JSON object", str(f.filename), field="info"))
    return info
