"""The binary readers under generated damage (#22): OP2, OP4 and our HDF5 files (results,
interaction runs, reduced bodies), each from small valid files of our own writers (and
the shared Nastran files where ../shared is present), mutated byte by byte
(:func:`tests.fuzz.byte_mutation`). Each reader must refuse a damaged file with a
CatenaryError naming it, or return a result whose invariants hold: finite numbers,
sizes that agree, physical ranges. ``catenary info --json`` on the accepted files must
print valid JSON (RFC 8259 has no NaN or Infinity)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

from catenary_io.flexbody import read_body
from catenary_io.interaction_file import read_interaction
from catenary_io.op2 import read_op2
from catenary_io.op4 import read_op4
from catenary_io.results_file import read_results
from tests.conftest import EXAMPLES, shared_file
from tests.fuzz import FUZZ, byte_mutation, refused_or_valid


# ------------------------------------------------------------------ the starting files
def build_line():
    """The one-span example at 6 m elements, form-found, with its modes to 3 Hz."""
    from catenary_io.mesh import build_model
    from catenary_io.survey import read_survey
    from solvers.formfinding import form_find
    from solvers.modes import EigenRequest, solve_modes

    survey = read_survey(EXAMPLES / "one_span.csv")
    ff = form_find(build_model(dataclasses.replace(survey, element_length=6.0)))
    return ff, solve_modes(ff.model, ff.static, EigenRequest(0.0, 3.0))


def build_starts(line, out) -> dict:
    """name -> valid files (bytes) per reader: small, so that 1000 cases run fast."""
    from catenary_io.flexbody import write_body
    from catenary_io.interaction_file import write_interaction
    from catenary_io.op2 import write_op2
    from catenary_io.op4 import write_op4
    from catenary_io.results import ResultMesh, Results
    from catenary_io.results_file import write_results
    from solvers.reduction import craig_bampton, interface_dofs

    ff, modes = line
    s = ff.static
    last_two = dataclasses.replace(s, displacements=s.displacements[-2:],
                                   load_factors=s.load_factors[-2:],
                                   axial_force=s.axial_force[-2:],
                                   axial_stress=s.axial_stress[-2:])
    pts = ff.model.points
    interface = interface_dofs(ff.model, np.unique(pts.node[pts.role == "dropper"])[:2], (2,))
    body = craig_bampton(ff.model, s, interface, 4.0, tension_scales=(0.9,), regulated=True)
    files = {
        "op2": [write_op2(out / "ours.op2", last_two, modes)],
        "op4": [write_op4(out / "ours.op4", {"KAA": body.K, "MAA": body.M,
                                             "PHI": body.basis[:12]})],
        "results": [write_results(out / "results.h5", Results(
            "fuzz", ResultMesh.of(ff.model), s, modes, ff.report))],
        "interaction": [write_interaction(out / "run.h5", _interaction_run())],
        "body": [write_body(out / "body.h5", body, "one span")],
    }
    try:  # a Nastran OP2 with DMAP matrices and a FATAL marker, where ../shared is present
        files["op2"].append(shared_file("data", "nastran", "matrix", "mymatrix.op2"))
    except pytest.skip.Exception:
        pass  # our own OP2 alone
    return {k: [p.read_bytes() for p in v] for k, v in files.items()}


@pytest.fixture(scope="module")
def line():
    return build_line()


class Starts(dict):
    """The starting files; a short repr, as hypothesis prints a failing case's arguments."""

    def __repr__(self) -> str:
        return "Starts(" + ", ".join(f"{k}: {len(v)} file(s)" for k, v in self.items()) + ")"


@pytest.fixture(scope="module")
def starts(line, tmp_path_factory):
    return Starts(build_starts(line, tmp_path_factory.mktemp("starts")))


@pytest.fixture(autouse=True)
def small_read_budget(monkeypatch):
    """256 MiB per dataset and per pyNastran read (not 4 GiB): a damaged size in a file
    must not take the test machine's memory (one mutated OP2 took 12 GB before the cap)."""
    monkeypatch.setenv("CATENARY_MAX_ARRAY_BYTES", str(256 * 2**20))


def _interaction_run():
    """A short interaction record (two steel arms, one pantograph) for write_interaction."""
    from catenary_io.contact import (
        InteractionRecord,
        InteractionResult,
        InteractionSettings,
        PanTrace,
    )
    from solvers.statistics import statistics

    t = np.arange(400) * 2e-3
    x = 20.0 + 25.0 * t
    force = 120.0 + 20.0 * np.sin(2 * np.pi * 3.0 * t)
    pan = PanTrace("en50318", 0.0, x, force, 5.3 + 0.01 * np.sin(t), np.ones(len(t)), 120.0)
    uplift = np.column_stack([0.01 * np.sin(t), 0.02 * np.cos(t)])
    result = InteractionResult(InteractionSettings(speed_kmh=90.0, dt=2e-3), "fuzz", t, [pan],
                               np.array([20.0, 30.0]), ("S1", "S2"), uplift, (20.5, 29.5))
    stats = [statistics(result)]
    from solvers.statistics import lowpass

    return InteractionRecord(result, tuple(stats),
                             (lowpass(force, 2e-3, result.settings.filter_hz),))


def _mutated(data, tmp_path, blobs: list[bytes], suffix: str):
    blob = data.draw(st.sampled_from(blobs)) if len(blobs) > 1 else blobs[0]
    path = tmp_path / f"mutated{suffix}"
    path.write_bytes(data.draw(byte_mutation(blob)))
    return path


# ------------------------------------------------------------------ invariants
def finite(name: str, a, nan_ok: bool = False) -> None:
    a = np.asarray(a, dtype=float)
    ok = ~np.isinf(a) if nan_ok else np.isfinite(a)
    assert np.all(ok), f"{name} holds non-finite values"


def ids_ok(name: str, ids) -> None:
    ids = np.asarray(ids)
    assert ids.ndim == 1 and ids.dtype.kind in "iu", f"{name}: {ids.dtype} {ids.shape}"
    assert len(np.unique(ids)) == len(ids), f"{name} repeats an id"
    assert not len(ids) or ids.min() > 0, f"{name} holds an id below 1"


def check_static(s) -> None:
    steps, n = s.displacements.shape[:2]
    assert s.displacements.shape == (steps, n, 6) and steps >= 1, s.displacements.shape
    ids_ok("node_ids", s.node_ids)
    assert len(s.node_ids) == n and s.load_factors.shape == (steps,)
    finite("displacements", s.displacements)
    finite("load_factors", s.load_factors)
    ids_ok("element_ids", s.element_ids)
    if s.axial_force.size:
        assert s.axial_force.shape in ((steps, len(s.element_ids)),
                                       (1, len(s.element_ids))), s.axial_force.shape
        finite("axial_force", s.axial_force)
    if s.axial_stress.size:  # NaN: no stress in the file for that element
        assert s.axial_stress.shape == s.axial_force.shape, s.axial_stress.shape
        finite("axial_stress", s.axial_stress, nan_ok=True)
    for inc in s.history:
        assert np.isfinite(inc.load_factor) and inc.iterations == len(inc.residual)
        assert not np.any(np.isnan(inc.residual)) and min(inc.residual, default=0) >= 0


def check_modes(m) -> None:
    k, n = m.shapes.shape[:2]
    assert m.shapes.shape == (k, n, 6) and m.eigenvalues.shape == (k,), m.shapes.shape
    ids_ok("mode node_ids", m.node_ids)
    assert len(m.node_ids) == n
    finite("eigenvalues", m.eigenvalues)
    finite("shapes", m.shapes)
    for name in ("generalized_mass", "participation", "effective_mass"):
        value = getattr(m, name)
        if value.size:
            assert len(value) == k, name
            finite(name, value)
    if m.generalized_mass.size:
        assert np.all(m.generalized_mass > 0), "a generalized mass not above 0"
    if m.effective_mass.size:
        assert np.all(m.effective_mass >= 0), "a negative effective mass"


def check_matrix(name: str, m) -> None:
    import scipy.sparse as sp

    assert sp.issparse(m) and m.ndim == 2 and min(m.shape) >= 1, (name, type(m))
    finite(name, m.data)


def check_op2(r) -> None:
    assert r.statics or r.modes or r.matrices
    for s in r.statics.values():
        check_static(s)
    for m in r.modes.values():
        check_modes(m)
    for name, m in r.matrices.items():
        check_matrix(name, m)


def check_op4(matrices) -> None:
    assert matrices and all(isinstance(k, str) and k.strip() for k in matrices)
    for name, m in matrices.items():
        check_matrix(name, m)


def check_results(r) -> None:
    assert isinstance(r.title, str)
    if r.mesh is not None:
        ids_ok("model/node_ids", r.mesh.node_ids)
        finite("model/xyz", r.mesh.xyz)
        assert np.isin(r.mesh.element_nodes, r.mesh.node_ids).all()
        assert len(r.mesh.element_roles) == len(r.mesh.element_ids)
    if r.static is not None:
        check_static(r.static)
    if r.modes is not None:
        check_modes(r.modes)
    if r.formfinding is not None:
        ff = r.formfinding
        sizes = {len(ff.dropper_force), len(ff.dropper_length), len(ff.dropper_inclination),
                 len(ff.dropper_names)}
        assert len(sizes) == 1, sizes
        for k in ("dropper_force", "dropper_length", "dropper_inclination"):
            finite(k, getattr(ff, k))
        assert np.all(ff.dropper_length > 0)
        for k in ("max_deviation", "rms_deviation", "initial_max_deviation"):
            assert np.isfinite(getattr(ff, k)) and getattr(ff, k) >= 0, k


def check_interaction(record) -> None:
    r = record.result
    t = r.t
    assert t.ndim == 1 and len(t) >= 1
    finite("time", t)
    assert np.all(np.diff(t) > 0), "time does not increase"
    assert r.pans and len(record.statistics) == len(record.filtered) == len(r.pans)
    for p, ff in zip(r.pans, record.filtered, strict=True):
        for k, a in (("x", p.x), ("force", p.force), ("force_filtered", ff), ("head", p.head),
                     ("contacts", p.contacts)):
            assert a.shape == t.shape, k
            finite(k, a)
        assert np.all(p.contacts >= 0) and np.all(p.contacts == np.round(p.contacts))
    for stats in record.statistics:
        for q in ("mean", "std", "max", "min", "uplift_mm", "loss_percent"):
            finite(q, getattr(stats, q))
    assert r.support_x.ndim == 1 and len(r.support_names) == len(r.support_x)
    assert r.support_uplift.shape == (len(t), len(r.support_x))
    finite("supports/x", r.support_x)
    finite("supports/uplift", r.support_uplift)


def check_body(b) -> None:
    r = b.size
    n_free = len(b.free_dofs)
    ids_ok("nodes/ids", b.node_ids)
    for name in ("M", "K", "K_E"):
        value = getattr(b, name)
        assert value.shape == (r, r), name
        finite(name, value)
        assert np.allclose(value, value.T, rtol=0, atol=1e-9 * np.abs(value).max()), \
            f"{name} is not symmetric"
    assert r >= 1 and b.basis.shape == (n_free, r)
    finite("basis", b.basis)
    for name in ("free_dofs", "interface_dofs"):
        dofs = getattr(b, name)
        assert dofs.dtype.kind in "iu" and len(np.unique(dofs)) == len(dofs), name
    assert np.all((b.free_dofs >= 0) & (b.free_dofs < 6 * len(b.node_ids)))
    assert np.all(np.isin(b.interface_dofs, b.free_dofs))
    assert len(b.interface_dofs) <= r
    np.linalg.cholesky(b.M)  # positive definite: a mass
    g = len(b.groups)
    assert b.K_G.shape == (g, r, r) and b.tensions.shape == (g,)
    finite("K_G", b.K_G)
    finite("tensions", b.tensions)
    assert np.all(b.tensions >= 0)
    finite("fixed_interface_hz", b.fixed_interface_hz)
    assert np.all(b.fixed_interface_hz >= 0)
    if b.xyz is not None:
        assert b.xyz.shape == (len(b.node_ids), 3) and b.node_mass.shape == (len(b.node_ids),)
        finite("xyz", b.xyz)
        finite("node_mass", b.node_mass)
        assert np.all(b.node_mass >= 0)
    if b.sample_scales is not None:
        s = b.sample_scales
        finite("scales", s)
        assert s.ndim == 1 and np.all(s > 0) and np.all(np.diff(s) > 0) and np.any(s == 1.0)
        assert b.K_samples.shape == b.M_samples.shape == (len(s), r, r)
        finite("regulated/K", b.K_samples)
        finite("regulated/M", b.M_samples)
        d = b.droppers
        n_d = len(d.EA)
        assert d.C.shape == (n_d, 3, r) and d.k_given.shape == (n_d,)
        for name in ("L0", "length", "N"):
            assert getattr(d, name).shape == (len(s), n_d), name
        assert d.axis.shape == (len(s), n_d, 3)
        for name in ("C", "EA", "L0", "length", "N", "axis"):
            finite(f"droppers/{name}", getattr(d, name))
        finite("droppers/k_given", d.k_given, nan_ok=True)  # NaN: EA / L0 applies
        assert np.all(d.EA > 0) and np.all(d.L0 > 0) and np.all(d.length > 0)
        assert np.all(np.isnan(d.k_given) | (d.k_given > 0))


def strict_json(text: str):
    """JSON as RFC 8259 has it: NaN, Infinity and -Infinity are not JSON."""
    def refuse(name):
        raise AssertionError(f"{name} in the JSON output")

    return json.loads(text, parse_constant=refuse)


def info_json(path) -> None:
    """``catenary info --json FILE`` prints valid JSON, or one error line naming FILE."""
    from converters.cli import cli

    res = CliRunner().invoke(cli, ["info", "--json", str(path)])
    if res.exit_code == 0:
        strict_json(res.stdout)
    else:
        assert res.exit_code == 1 and not isinstance(res.exception, AssertionError), \
            res.exception
        assert path.name in res.stderr and len(res.stderr.strip().splitlines()) == 1, \
            res.stderr


# ------------------------------------------------------------------ the properties
READERS = {  # kind: (suffix, reader, invariants, also through ``catenary info --json``)
    "op2": (".op2", read_op2, check_op2, False),
    "op4": (".op4", read_op4, check_op4, False),
    "results": (".h5", read_results, check_results, True),
    "interaction": (".h5", read_interaction, check_interaction, False),
    "body": (".h5", read_body, check_body, True),
}


@pytest.mark.parametrize("kind", list(READERS))
@FUZZ
@given(data=st.data())
def test_damaged_files_are_refused_by_name_or_read_consistently(kind, starts, tmp_path, data):
    suffix, read, check, through_info = READERS[kind]
    path = _mutated(data, tmp_path, starts[kind], suffix)
    result = refused_or_valid(read, path)
    if result is not None:
        check(result)
        if through_info:
            info_json(path)


# ------------------------------------------------------------------ the defects found
def _copy(starts, kind: str, tmp_path, name: str = "edited.h5"):
    path = tmp_path / name
    path.write_bytes(starts[kind][0])
    return path


def _refused(read, path, *words):
    from catenary_io.errors import CatenaryError

    with pytest.raises(CatenaryError) as err:
        read(path)
    for w in (path.name, *words):
        assert w in str(err.value), str(err.value)
    return err.value


def test_zero_sized_global_heap_object_is_refused_without_hanging(starts, tmp_path):
    """HDF5 1.14 decodes a global heap (our string attributes) whose free-space object has
    size 0 forever (H5HG__cache_heap_deserialize never moves on): 4 of 300 mutated results
    files hung before. Run in a child process so that a regression fails, not hangs."""
    import subprocess
    import sys

    raw = bytearray(starts["results"][0])
    heap = raw.index(b"GCOL")
    size = int.from_bytes(raw[heap + 8:heap + 16], "little")
    free = heap + 16
    while int.from_bytes(raw[free:free + 2], "little"):  # walk to the free-space object
        free += 16 + -(-int.from_bytes(raw[free + 8:free + 16], "little") // 8) * 8
    assert free < heap + size
    raw[free + 8:free + 16] = bytes(8)  # its size: 0
    path = tmp_path / "heap.h5"
    path.write_bytes(bytes(raw))
    code = ("import sys; from catenary_io.results_file import read_results\n"
            "try: read_results(sys.argv[1])\n"
            "except Exception as e: print(type(e).__name__, e)")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.stdout.startswith("FormatError") and "global heap" in proc.stdout, proc


def test_results_datasets_must_be_finite_unique_and_consistent(starts, tmp_path):
    import h5py

    from catenary_io.results_file import read_results

    edits = {"modes/eigenvalues": (lambda a: np.where(np.arange(len(a)) == 1, np.nan, a),
                                   "expected finite numbers"),
             "static/node_ids": (lambda a: np.where(np.arange(len(a)) == 3, a[0], a),
                                 "repeats the id"),
             "static/increment": (lambda a: a + 50, "must count up"),
             "modes/generalized_mass": (lambda a: -a, "not above 0")}
    for k, (name, (change, words)) in enumerate(edits.items()):
        path = _copy(starts, "results", tmp_path, f"r{k}.h5")
        with h5py.File(path, "a") as f:
            value = change(f[name][()])
            del f[name]
            f[name] = value
        _refused(read_results, path, name, words)
    path = _copy(starts, "results", tmp_path, "ok.h5")
    assert check_results(read_results(path)) is None


def test_read_budget_refuses_a_huge_dataset_before_reading(starts, tmp_path, monkeypatch):
    from catenary_io.results_file import read_results

    path = _copy(starts, "results", tmp_path)
    monkeypatch.setenv("CATENARY_MAX_ARRAY_BYTES", "1000")
    err = _refused(read_results, path, "over the read budget of 1e+03 bytes",
                   "CATENARY_MAX_ARRAY_BYTES")
    assert "static/" in str(err) or "modes/" in str(err)


def test_body_matrices_must_be_a_mass_and_a_stiffness(starts, tmp_path):
    """Before, NaN in the regulated samples, a mass that is not positive definite or a
    stiffness that is not symmetric were read as a body."""
    import h5py

    def edit(name, change, tag):
        path = _copy(starts, "body", tmp_path, f"{tag}.h5")
        with h5py.File(path, "a") as f:
            value = change(f[name][()].copy())
            del f[name]
            f[name] = value
        return path

    def nan_at_00(a):
        a[(0,) * a.ndim] = np.nan
        return a

    def lopsided(a):
        a[0, 1] += 1.0 + abs(a[0, 1])
        return a

    _refused(read_body, edit("regulated/K", nan_at_00, "nan"), "regulated/K", "finite")
    _refused(read_body, edit("M", lambda a: -a, "neg"), "/M is not symmetric positive")
    _refused(read_body, edit("K", lopsided, "asym"), "/K is not symmetric")
    _refused(read_body, edit("free_dofs", lambda a: a[::-1] * 0, "dofs"), "repeats a DOF")
    body = read_body(_copy(starts, "body", tmp_path, "ok.h5"))
    assert np.all(np.isnan(body.droppers.k_given))  # NaN there means EA / L0: kept
    check_body(body)


def test_interaction_time_and_pantograph_arrays(starts, tmp_path):
    import h5py

    path = _copy(starts, "interaction", tmp_path)
    with h5py.File(path, "a") as f:
        del f["pantographs/0/head"]
    _refused(read_interaction, path, "pantographs/0/head", "missing")
    path = _copy(starts, "interaction", tmp_path, "t.h5")
    with h5py.File(path, "a") as f:
        f["time"][5] = f["time"][4]
    _refused(read_interaction, path, "/time", "increasing")


def test_op2_damaged_size_is_refused_within_the_memory_budget(tmp_path):
    """16 bytes inserted into a record of Nastran's matrix OP2 (a case byte_mutation
    found): pyNastran took its damaged count at its word and allocated 12 GB (maxrss)
    before; a FormatError naming the read budget now, the memory within its reach."""
    import resource

    raw = shared_file("data", "nastran", "matrix", "mymatrix.op2").read_bytes()
    path = tmp_path / "big.op2"
    path.write_bytes(raw[:239] + bytes.fromhex("14225677e963e800482c957a5f06ae7b") + raw[239:])
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    _refused(read_op2, path, "read budget of 2.68e+08 bytes", "CATENARY_MAX_ARRAY_BYTES")
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 600 * 1024  # KiB


def test_op2_non_finite_results_are_refused(line, tmp_path):
    """pyNastran reads a NaN eigenvector as data; before, it reached the result."""
    from catenary_io.op2 import write_op2

    ff, modes = line
    bad = dataclasses.replace(modes, shapes=np.where(np.arange(modes.shapes.shape[1])[None, :,
                                                                                    None] == 3,
                                                      np.nan, modes.shapes))
    path = write_op2(tmp_path / "nan.op2", modes=bad)
    _refused(read_op2, path, "eigenvectors of subcase 2", "not a finite number")
    ok = read_op2(write_op2(tmp_path / "ok.op2", ff.static, modes))
    check_op2(ok)


def test_op4_damage_pynastran_reads_silently(starts, tmp_path):
    """pyNastran's ASCII reader returns a second matrix of one name as a list (a crash in
    our reader before) and a column with a deleted data line filled with zeros; both are
    refused at their line now. The column is KAA's (written 3 values a line)."""
    import logging

    from pyNastran.op4.op4 import read_op4 as pynastran_read

    text = starts["op4"][0].decode()
    lines = text.splitlines(keepends=True)
    twice = tmp_path / "twice.op4"
    end = next(k for k, ln in enumerate(lines) if ln[32:40].strip() == "MAA")
    twice.write_text("".join(lines[:end] + lines[:end] + lines[end:]))
    err = _refused(read_op4, twice, "a second matrix named KAA")
    assert err.line == end + 1
    column = next(k for k in range(1, end) if lines[k][8:16].strip() == "0"
                  and len(lines[k + 3]) > 60)  # a sparse column (IROW 0), 3+ value lines
    short = tmp_path / "short.op4"
    short.write_text("".join(lines[:column + 3] + lines[column + 4:]))
    intact = tmp_path / "intact.op4"
    intact.write_text(text)
    theirs = pynastran_read(str(short), log=logging.getLogger("quiet"))["KAA"].data.toarray()
    assert not np.array_equal(theirs, read_op4(intact)["KAA"].toarray())  # read silently
    err = _refused(read_op4, short, "matrix KAA", "declare [18] words and hold [12]")
    assert err.line == column + 1  # the column's record (ICOL IROW NW)


def test_op4_round_trip_of_multi_string_columns(tmp_path):
    """Columns with gaps (several strings) as pyNastran's writer gives them: read back."""
    import scipy.sparse as sp

    from catenary_io.op4 import write_op4

    R = sp.csr_matrix(np.array([[1.0, 0, 2], [0, 0, 3.5], [0, 0, 0], [1e-300, 0, -7]]))
    K = sp.diags([2.0, 3.0, 4.0, 5.0]) + sp.diags([-1.0] * 3, 1) + sp.diags([-1.0] * 3, -1)
    back = read_op4(write_op4(tmp_path / "m.op4", {"RECT": R, "KAA": K}))
    assert abs(back["RECT"] - R).max() == 0 and abs(back["KAA"] - K).max() == 0
    assert back["RECT"].shape == (4, 3)


def test_json_has_no_nan_and_says_where(tmp_path):
    """``--json`` printed NaN and Infinity (json.dumps' default), which no strict JSON
    parser reads: they are null now, listed under non_finite with what they were."""
    from converters.cli import json_text

    text = json_text({"a": [1.0, float("nan")], "b": {"c": np.float32("-inf")}})
    data = strict_json(text)
    assert data["a"] == [1.0, None] and data["b"]["c"] is None
    assert data["non_finite"] == {"/a/1": "nan", "/b/c": "-inf"}


def test_info_reads_a_body_file(starts, tmp_path):
    """``catenary info BODY.h5`` refused a valid body ('not a catenary-results file')."""
    from converters.cli import cli

    path = _copy(starts, "body", tmp_path)
    body = read_body(path)
    res = CliRunner().invoke(cli, ["info", "--json", str(path)])
    assert res.exit_code == 0, res.output
    info = strict_json(res.stdout)["body"]
    assert info["coordinates"] == body.size and info["groups"] == list(body.groups)
    np.testing.assert_allclose(info["frequencies_hz"], body.frequencies(), rtol=1e-12)
    text = CliRunner().invoke(cli, ["info", str(path)])
    assert text.exit_code == 0 and f"= {body.size} coordinates" in text.stdout
