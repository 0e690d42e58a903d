"""Every reader returns the type its writer takes: the results file, the interaction file
and the body file, each written from a real run and read back field by field.

These round trips prove only that writer and reader agree (what the consumers' readers
make of the same files is tested beside each consumer: h5dump and ParaView in
test_hdf5_tools and test_paraview, MBDyn and Exudyn for bodies); here the point is that
nothing a run made is lost or changes type on the way through the file.
"""

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from catenary_io.contact import InteractionRecord, InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.flexbody import read_body, write_body
from catenary_io.interaction_file import read_interaction, write_interaction
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.results import ResultMesh, Results
from catenary_io.results_file import read_results, write_results
from solvers.dynamics import linearise
from solvers.formfinding import form_find
from solvers.interaction import simulate
from solvers.modes import EigenRequest, solve_modes
from solvers.statistics import lowpass, statistics
from tests.lines import en50318_body


def assert_same(a, b, where="") -> None:
    """``a`` and ``b`` equal field by field: arrays bitwise (values and dtype kind),
    dataclasses, mappings and sequences element by element, numbers and text exactly (a
    numpy scalar as the Python number it holds)."""
    a, b = (x.item() if isinstance(x, np.generic) else x for x in (a, b))
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), f"{where}: {type(a).__name__} against {type(b).__name__}"
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict | MappingProxyType):
        assert set(a) == set(b), f"{where}: keys {sorted(set(a) ^ set(b))} differ"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, f"{where}: shape {a.shape} against {b.shape}"
        assert a.dtype.kind == b.dtype.kind or {a.dtype.kind, b.dtype.kind} <= set("SUO"), \
            f"{where}: {a.dtype} against {b.dtype}"
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f"{where} differs"
    elif isinstance(a, list | tuple):
        assert type(a) is type(b) and len(a) == len(b), f"{where}: {a!r:.60} against {b!r:.60}"
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), f"{where}: NaN against {b!r}"
    else:
        assert a == b and type(a) is type(b), f"{where}: {a!r} against {b!r}"


@pytest.fixture(scope="module")
def line():
    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=1.0))))
    return ff


def test_results_file_gives_back_the_results_it_was_written_from(line, tmp_path):
    modes = solve_modes(line.model, line.static, EigenRequest(0.0, 5.0))
    written = Results("round trip", ResultMesh.of(line.model), line.static, modes, line.report)
    assert line.report.wire_stress and line.report.iterations  # the fields at risk
    assert_same(written, read_results(write_results(tmp_path / "r.h5", written)))
    partial = Results("static only", None, line.static)
    back = read_results(write_results(tmp_path / "s.h5", partial))
    assert back.modes is None and back.mesh is None and back.formfinding is None
    assert_same(partial, back)


def test_interaction_file_gives_back_the_record_it_was_written_from(line, tmp_path):
    settings = InteractionSettings(speed_kmh=150.0, dt=2e-3, run_in=1, run_out=1,
                                   contact_stiffness=6e4, f_cut=50.0)
    pans = [Pan(read_pantograph("en50318")), Pan(read_pantograph("en50318"), 40.0, "rear")]
    result = simulate(linearise(line.model, line.static), pans, settings)
    record = InteractionRecord(result, tuple(statistics(result, k) for k in range(2)),
                               tuple(lowpass(p.force, settings.dt, settings.filter_hz)
                                     for p in result.pans))
    assert result.info and all(p.wire_uplift is not None for p in result.pans)
    back = read_interaction(write_interaction(tmp_path / "i.h5", record))
    assert_same(dataclasses.replace(record.result, info={}),
                dataclasses.replace(back.result, info={}))
    assert back.result.info == {k: v for k, v in result.info.items()}  # JSON: lists stay lists
    assert_same(record.statistics, back.statistics)
    assert_same(record.filtered, back.filtered)


def test_body_file_gives_back_the_body_it_was_written_from(tmp_path):
    _, _, body, _ = en50318_body(10.0)
    assert_same(body, read_body(write_body(tmp_path / "b.h5", body, "round trip")))
