"""The results file: the reference solver's results in HDF5, our documented layout (h5py).

Every dataset carries ``units`` and ``description`` attributes (the tables in
:mod:`catenary_io.h5layout`, the complete list); large arrays are gzip-compressed, so any
HDF5 tool reads them. Layout, format ``catenary-results`` version 1 (SI units; datasets
entity-major)::

    /                         attrs: format, version, title, created_by
    /model/node_ids           (n,)      int64
    /model/xyz                (n, 3)    reference coordinates [m]
    /model/element_ids        (m,)      int64
    /model/element_nodes      (m, 2)    node ids
    /model/element_role       (m,)      str (contact_wire, messenger_wire, stitch_wire, dropper)
    /model/unstressed_length  (m,)      [m] (present after form-finding)
    /static/displacements     (s, n, 6) [m, rad] per stored load step
    /static/load_factors      (s,)
    /static/axial_force       (s, m)    [N]
    /static/axial_stress      (s, m)    [Pa] N / A
    /static/residual          (i,)      relative load error of every Newton iteration
    /static/increment         (i,)      the increment each iteration belongs to
    /modes/eigenvalues        (k,)      [rad^2/s^2]
    /modes/frequencies        (k,)      [Hz]
    /modes/shapes             (k, n, 6) mass-normalised
    /modes/participation      (k, 6)    phi^T M r for x, y, z, rx, ry, rz
    /modes/effective_mass     (k, 6)    [kg, kg m^2]
    /modes/node_ids, /modes/generalized_mass (k,), /static/node_ids, /static/element_ids,
    /static/increment_load_factor, /static/increment_converged,
    /static/increment_iterations, /static/increment_bisections (per increment),
    /static/displacement_error, /static/displacement_error_increment (per iteration);
    /static and /modes carry a title attribute
    /formfinding              attrs: max_deviation_m, rms_deviation_m,
                              initial_max_deviation_m, untargeted_max_deviation_m;
                              datasets dropper_force (d,) [N], dropper_length (d,) [m],
                              dropper_inclination (d,) [m], dropper_name (d,),
                              iterations (largest deviation per step [m]), and per wire
                              wire_name, wire_tension_N, wire_min_N, wire_max_N,
                              wire_T_over_A_MPa, wire_max_dev

The file is written from and read back as one :class:`catenary_io.results.Results`
(:func:`write_results`, :func:`read_results`), each dataset read checked
(:mod:`catenary_io.hdf5`).
"""


from __future__ import annotations

from pathlib import Path

import numpy as np

from catenary_io import __version__
from catenary_io.atomic import atomic_path
from catenary_io.hdf5 import (
    attribute,
    dataset,
    group,
    has,
    ids,
    number_attribute,
    open_checked,
    refuse_unless,
    same_length,
    text,
)
from catenary_io.results import (
    FormFindingReport,
    Increment,
    ModesResult,
    ResultMesh,
    Results,
    StaticResult,
)

FORMAT = "catenary-results"
VERSION = 1
# per wire in /formfinding: design tension, least and largest axial force [N], T/A [MPa] and
# the largest |N - N_design| / T (FormFindingReport.wire_stress)
WIRE_STRESS = ("tension_N", "min_N", "max_N", "T_over_A_MPa", "max_dev")


def write_results(path: str | Path, results: Results) -> Path:
    """Write ``results`` to ``path`` (atomically)."""
    import h5py

    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update(format=FORMAT, version=VERSION, title=results.title,
                       created_by=f"catenary-toolkit {__version__}")
        if results.mesh is not None:
            _write_mesh(f.create_group("model"), results.mesh)
        if results.static is not None:
            _write_static(f.create_group("static"), results.static)
        if results.modes is not None:
            _write_modes(f.create_group("modes"), results.modes)
        if results.formfinding is not None:
            _write_formfinding(f.create_group("formfinding"), results.formfinding)
    return Path(path)


def _write_mesh(g, mesh: ResultMesh) -> None:
    from catenary_io.h5layout import RESULTS, put

    put(g, "node_ids", mesh.node_ids, RESULTS)
    put(g, "xyz", mesh.xyz, RESULTS)
    put(g, "element_ids", mesh.element_ids, RESULTS)
    put(g, "element_nodes", mesh.element_nodes, RESULTS)
    put(g, "element_role", np.array(mesh.element_roles, dtype="S16"), RESULTS)
    if mesh.unstressed_length is not None:
        put(g, "unstressed_length", mesh.unstressed_length, RESULTS)


def _write_static(g, static: StaticResult) -> None:
    from catenary_io.h5layout import RESULTS, put

    put(g, "node_ids", static.node_ids, RESULTS)
    put(g, "displacements", static.displacements, RESULTS)
    put(g, "load_factors", static.load_factors, RESULTS)
    put(g, "element_ids", static.element_ids, RESULTS)
    put(g, "axial_force", static.axial_force, RESULTS)
    put(g, "axial_stress", static.axial_stress, RESULTS)
    history = static.history
    put(g, "residual", np.array([r for h in history for r in h.residual], dtype=float),
        RESULTS)
    put(g, "increment", np.array([k for k, h in enumerate(history) for _ in h.residual],
                                 dtype=np.int64), RESULTS)
    put(g, "increment_load_factor", np.array([h.load_factor for h in history]), RESULTS)
    put(g, "increment_converged", np.array([h.converged for h in history]), RESULTS)
    put(g, "increment_iterations", np.array([h.iterations for h in history], dtype=np.int64),
        RESULTS)
    put(g, "increment_bisections", np.array([h.bisections for h in history], dtype=np.int64),
        RESULTS)
    put(g, "displacement_error", np.array([e for h in history for e in h.displacement_error],
                                          dtype=float), RESULTS)
    put(g, "displacement_error_increment", np.array(
        [k for k, h in enumerate(history) for _ in h.displacement_error], dtype=np.int64),
        RESULTS)
    g.attrs["title"] = static.title


def _write_modes(g, modes: ModesResult) -> None:
    from catenary_io.h5layout import RESULTS, put

    g.attrs["title"] = modes.title
    for name in ("node_ids", "eigenvalues", "frequencies", "shapes", "generalized_mass",
                 "participation", "effective_mass"):
        put(g, name, getattr(modes, name), RESULTS)


def _write_formfinding(g, r: FormFindingReport) -> None:
    from catenary_io.h5layout import RESULTS, put

    g.attrs.update(max_deviation_m=r.max_deviation, rms_deviation_m=r.rms_deviation,
                   initial_max_deviation_m=r.initial_max_deviation,
                   untargeted_max_deviation_m=r.untargeted_max_deviation)
    put(g, "dropper_force", r.dropper_force, RESULTS)
    put(g, "dropper_length", r.dropper_length, RESULTS)
    put(g, "dropper_inclination", r.dropper_inclination, RESULTS)
    put(g, "dropper_name", np.array(r.dropper_names, dtype="S32"), RESULTS)
    put(g, "iterations", np.array(r.iterations, dtype=float), RESULTS)
    put(g, "wire_name", np.array(list(r.wire_stress), dtype="S32"), RESULTS)
    for key in WIRE_STRESS:
        put(g, f"wire_{key}", np.array([w[key] for w in r.wire_stress.values()], dtype=float),
            RESULTS)


def read_results(path: str | Path) -> Results:
    """The :class:`Results` of a results file (the groups it holds). A missing,
    unreadable, misshapen or non-finite dataset, or datasets that disagree in size, raise
    FormatError naming the file and the dataset."""
    with open_checked(path, FORMAT, VERSION) as f:
        return Results(
            title=text(attribute(f, "title", "")),
            mesh=_read_mesh(f) if has(f, "model") else None,
            static=_read_static(f) if has(f, "static") else None,
            modes=_read_modes(f) if has(f, "modes") else None,
            formfinding=_read_formfinding(f) if has(f, "formfinding") else None)


def _read_mesh(f) -> ResultMesh:
    node_ids, xyz = ids(f, "model/node_ids"), dataset(f, "model/xyz", 2)
    eids, ends = ids(f, "model/element_ids"), dataset(f, "model/element_nodes", 2, "i")
    roles = dataset(f, "model/element_role", 1, "S")
    same_length(f, ["model/node_ids", "model/xyz"], [node_ids, xyz], [0, 0])
    same_length(f, ["model/element_ids", "model/element_nodes", "model/element_role"],
                [eids, ends, roles], [0, 0, 0])
    refuse_unless(f, xyz.shape[1] == 3, "model/xyz", f"is {xyz.shape}, expected (nodes, 3)")
    refuse_unless(f, ends.shape[1] == 2 and np.all(np.isin(ends, node_ids)),
                  "model/element_nodes", "must hold two node ids of /model/node_ids a row")
    length = None
    if has(f, "model/unstressed_length"):
        length = dataset(f, "model/unstressed_length", 1)
        same_length(f, ["model/element_ids", "model/unstressed_length"], [eids, length],
                    [0, 0])
        refuse_unless(f, np.all(length > 0), "model/unstressed_length",
                      "holds a length not above 0")
    return ResultMesh(node_ids, xyz, eids, ends, tuple(text(r) for r in roles), length)


def _read_static(f) -> StaticResult:
    def d(name, ndim, kind="f", finite=True):
        return dataset(f, f"static/{name}", ndim, kind, finite)

    inc, res = d("increment", 1, "i"), d("residual", 1, finite=False)
    lf, ok = d("increment_load_factor", 1), d("increment_converged", 1, "b")
    node_ids, u = ids(f, "static/node_ids"), d("displacements", 3)
    steps, eids, force = d("load_factors", 1), ids(f, "static/element_ids"), d("axial_force", 2)
    stress = d("axial_stress", 2, finite="nan") if has(f, "static/axial_stress") \
        else np.zeros((0, 0))
    same_length(f, ["static/increment_load_factor", "static/increment_converged"],
                 [lf, ok], [0, 0])
    same_length(f, ["static/node_ids", "static/displacements"], [node_ids, u], [0, 1])
    same_length(f, ["static/load_factors", "static/displacements"], [steps, u], [0, 0])
    refuse_unless(f, u.shape[0] >= 1 and u.shape[2] == 6, "static/displacements",
                  f"is {u.shape}, expected (load steps >= 1, nodes, 6)")
    refuse_unless(f, not force.size or force.shape == (len(steps), len(eids)),
                  "static/axial_force", f"is {force.shape}, expected (load steps "
                  f"{len(steps)}, elements {len(eids)})")
    refuse_unless(f, not stress.size or stress.shape == force.shape, "static/axial_stress",
                  f"is {stress.shape}, /static/axial_force {force.shape}")
    refuse_unless(f, not np.any(np.isnan(res)) and not np.any(res < 0), "static/residual",
                  "holds NaN or a negative load error")
    residuals = _per_increment(f, ("static/increment", "static/residual"), inc, res, len(lf))
    counts = [len(r) for r in residuals]
    iterations = _optional_counts(f, "static/increment_iterations", counts)
    bisections = _optional_counts(f, "static/increment_bisections", [0] * len(lf))
    du = ([()] * len(lf) if not has(f, "static/displacement_error") else _per_increment(
        f, ("static/displacement_error_increment", "static/displacement_error"),
        d("displacement_error_increment", 1, "i"), d("displacement_error", 1, finite=False),
        len(lf)))
    history = tuple(Increment(float(x), iterations[k], bool(c), residuals[k], du[k],
                              bisections[k])
                    for k, (x, c) in enumerate(zip(lf, ok, strict=True)))
    return StaticResult(node_ids=node_ids, displacements=u, load_factors=steps,
                        element_ids=eids, axial_force=force, history=history,
                        axial_stress=stress, title=text(attribute(group(f, "static"),
                                                                  "title", "")))


def _per_increment(f, names: tuple[str, str], index: np.ndarray, values: np.ndarray,
                   n: int) -> list:
    """``values`` (dataset ``names[1]``) split by their increment ``index`` (dataset
    ``names[0]``, counting up from 0 to below ``n``)."""
    name = names[0]
    same_length(f, list(names), [index, values], [0, 0])
    refuse_unless(f, not len(index) or (index.min() >= 0 and index.max() < n
                                        and np.all(np.diff(index) >= 0)), name,
                  f"must count up from 0 to below {n} increments")
    per = np.bincount(index, minlength=n) if len(index) else np.zeros(n, int)
    starts = np.concatenate([[0], np.cumsum(per)])
    return [tuple(float(r) for r in values[starts[k]:starts[k + 1]]) for k in range(n)]


def _optional_counts(f, name: str, default: list[int]) -> list[int]:
    """Whole numbers >= 0, one per increment (``default`` for files without them)."""
    if not has(f, name):
        return default
    value = dataset(f, name, 1, "i")
    refuse_unless(f, len(value) == len(default), name, f"holds {len(value)} counts, "
                  f"/static/increment_load_factor {len(default)} increments")
    refuse_unless(f, np.all(value >= 0), name, "holds a negative count")
    return [int(v) for v in value]


def _read_modes(f) -> ModesResult:
    def d(name, ndim):
        return dataset(f, f"modes/{name}", ndim, "f")

    node_ids, lam, shapes = ids(f, "modes/node_ids"), d("eigenvalues", 1), d("shapes", 3)
    gm, part, eff = d("generalized_mass", 1), d("participation", 2), d("effective_mass", 2)
    same_length(f, ["modes/eigenvalues", "modes/shapes", "modes/generalized_mass",
                     "modes/participation", "modes/effective_mass"],
                 [lam, shapes, gm, part, eff], [0, 0, 0, 0, 0])
    same_length(f, ["modes/node_ids", "modes/shapes"], [node_ids, shapes], [0, 1])
    refuse_unless(f, shapes.shape[2] == 6, "modes/shapes", f"is {shapes.shape}, expected "
                  "(modes, nodes, 6)")
    for name, value in (("participation", part), ("effective_mass", eff)):
        refuse_unless(f, value.shape[1] == 6, f"modes/{name}", f"is {value.shape}, expected "
                      "(modes, 6)")
    refuse_unless(f, np.all(gm > 0), "modes/generalized_mass", "holds a mass not above 0")
    refuse_unless(f, np.all(eff >= 0), "modes/effective_mass", "holds a negative mass")
    return ModesResult(node_ids=node_ids, eigenvalues=lam, shapes=shapes, generalized_mass=gm,
                       participation=part, effective_mass=eff,
                       title=text(attribute(group(f, "modes"), "title", "")))


FORMFINDING_ATTRS = ("max_deviation_m", "rms_deviation_m", "initial_max_deviation_m")
DROPPER_ARRAYS = ("dropper_force", "dropper_length", "dropper_inclination")


def _read_formfinding(f) -> FormFindingReport:
    g = group(f, "formfinding")
    scalars = {k: number_attribute(g, k, minimum=0.0) for k in FORMFINDING_ATTRS}
    untargeted = (number_attribute(g, "untargeted_max_deviation_m", minimum=0.0)
                  if attribute(g, "untargeted_max_deviation_m") is not None else float("nan"))
    arrays = {k: dataset(f, f"formfinding/{k}", 1, "f") for k in DROPPER_ARRAYS}
    names = dataset(f, "formfinding/dropper_name", 1, "S")
    same_length(f, [f"formfinding/{k}" for k in (*DROPPER_ARRAYS, "dropper_name")],
                [*arrays.values(), names], [0, 0, 0, 0])
    refuse_unless(f, np.all(arrays["dropper_length"] > 0), "formfinding/dropper_length",
                  "holds a length not above 0")
    iterations = (dataset(f, "formfinding/iterations", 1) if has(f, "formfinding/iterations")
                  else np.zeros(0))
    return FormFindingReport(
        max_deviation=scalars["max_deviation_m"], rms_deviation=scalars["rms_deviation_m"],
        initial_max_deviation=scalars["initial_max_deviation_m"],
        untargeted_max_deviation=untargeted, dropper_force=arrays["dropper_force"],
        dropper_length=arrays["dropper_length"],
        dropper_inclination=arrays["dropper_inclination"],
        dropper_names=tuple(text(n) for n in names), wire_stress=_wire_stress(f),
        iterations=tuple(float(x) for x in iterations))


def _wire_stress(f) -> dict:
    """Per wire its form-found axial force (FormFindingReport.wire_stress); files written
    before it was stored hold none."""
    if not has(f, "formfinding/wire_name"):
        return {}
    names = [text(n) for n in dataset(f, "formfinding/wire_name", 1, "S")]
    columns = {k: dataset(f, f"formfinding/wire_{k}", 1) for k in WIRE_STRESS}
    same_length(f, ["formfinding/wire_name"] + [f"formfinding/wire_{k}" for k in WIRE_STRESS],
                [np.array(names), *columns.values()], [0] * (len(WIRE_STRESS) + 1))
    return {name: {k: float(columns[k][i]) for k in WIRE_STRESS}
            for i, name in enumerate(names)}
