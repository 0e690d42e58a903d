"""Our HDF5 files as other tools read them: every dataset has a unit and a description,
no dataset needs an h5py-only filter, and ``h5dump`` (Debian ``hdf5-tools``, the HDF
Group's own reader) lists every dataset and prints the numbers we wrote."""

import re
import shutil
import subprocess

import numpy as np
import pytest

from catenary_io.design import generate
from catenary_io.flexbody import write_body
from catenary_io.h5layout import BODY, RESULTS
from catenary_io.mesh import build_model
from catenary_io.presets import en50318
from catenary_io.results import ResultMesh, Results
from catenary_io.results_file import write_results
from solvers.formfinding import form_find
from solvers.modes import EigenRequest, solve_modes
from solvers.reduction import craig_bampton, interface_dofs


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    out = tmp_path_factory.mktemp("h5")
    ff = form_find(build_model(generate(en50318(2))))
    modes = solve_modes(ff.model, ff.static, EigenRequest(0.0, 8.0))
    results = write_results(out / "results.h5", Results("test", ResultMesh.of(ff.model),
                                                        ff.static, modes, ff.report))
    pts = ff.model.points
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    body = craig_bampton(ff.model, ff.static, interface_dofs(ff.model, sup, (2,)), 10.0,
                         tension_scales=(0.8,))
    return {"results": (results, RESULTS, modes), "body": (write_body(out / "body.h5", body),
                                                           BODY, body)}


def _datasets(path):
    import h5py

    found = {}

    def visit(name, obj):  # h5py stops visiting at the first non-None return
        if isinstance(obj, h5py.Dataset):
            found[name] = obj.attrs.get("units")

    with h5py.File(path, "r") as f:
        f.visititems(visit)
    return found


@pytest.mark.parametrize("kind", ["results", "body"])
def test_every_dataset_has_units_and_a_standard_filter(files, kind):
    import h5py

    path, table, _ = files[kind]
    found = _datasets(path)
    assert found and all(units for units in found.values()), found
    assert set(found) <= set(table)  # documented
    with h5py.File(path, "r") as f:
        filters = {name: f[name].compression for name in found}
        big = [name for name in found if f[name].size > 1000]
    assert set(filters.values()) <= {None, "gzip"}
    assert big and all(filters[name] == "gzip" for name in big)


@pytest.mark.skipif(shutil.which("h5dump") is None,
                    reason="h5dump not installed (Debian package hdf5-tools)")
@pytest.mark.parametrize("kind", ["results", "body"])
def test_h5dump_lists_every_dataset_and_prints_our_numbers(files, kind):
    path, _, obj = files[kind]
    header = subprocess.run(["h5dump", "-H", str(path)], capture_output=True, text=True,
                            timeout=60)
    assert header.returncode == 0, header.stderr
    listed = set(re.findall(r'DATASET "([^"]+)"', header.stdout))
    assert {name.rsplit("/", 1)[-1] for name in _datasets(path)} <= listed
    assert header.stdout.count('ATTRIBUTE "units"') == len(_datasets(path))
    # a gzip-compressed dataset, printed by h5dump itself
    name, expected = (("/modes/frequencies", obj.frequencies) if kind == "results"
                      else ("/M", obj.M[0]))
    args = ["h5dump", "-m", "%.17g", "-d", name]
    if kind == "body":
        args += ["-s", "0,0", "-c", f"1,{obj.M.shape[1]}"]
    dump = subprocess.run(args + [str(path)], capture_output=True, text=True, timeout=60)
    assert dump.returncode == 0, dump.stderr
    data = dump.stdout.split("DATA {", 1)[1].split("}", 1)[0]
    values = np.array([float(v) for v in re.findall(r"(?<![\w(])[-+]?\d[\d.]*(?:e[-+]?\d+)?",
                                                    re.sub(r"\(\d+(,\d+)*\):", "", data))])
    np.testing.assert_array_equal(values, np.asarray(expected, float))


@pytest.mark.parametrize("kind", ["results", "body"])
def test_damaged_files_are_refused_by_name(files, kind, tmp_path):
    """A deleted dataset, a damaged compressed chunk, a misshapen array or a version that is
    not a number: a FormatError naming the file and the dataset, never a KeyError, OSError
    or ValueError traceback."""
    import h5py

    from catenary_io.errors import FormatError
    from catenary_io.flexbody import read_body
    from catenary_io.results_file import read_results

    path = files[kind][0]
    reader = read_results if kind == "results" else read_body
    big = "modes/shapes" if kind == "results" else "basis"
    small = "modes/eigenvalues" if kind == "results" else "tensions"
    cases = {}
    deleted = tmp_path / "deleted.h5"
    shutil.copy(path, deleted)
    with h5py.File(deleted, "a") as f:
        del f[small]
    cases["deleted"] = (deleted, small)
    squashed = tmp_path / "squashed.h5"
    shutil.copy(path, squashed)
    with h5py.File(squashed, "a") as f:
        data = f[big][()]
        del f[big]
        f[big] = data.reshape(-1)
    cases["squashed"] = (squashed, big)
    version = tmp_path / "version.h5"
    shutil.copy(path, version)
    with h5py.File(version, "a") as f:
        f.attrs["version"] = "abc"
    cases["version"] = (version, "version")
    damaged = tmp_path / "damaged.h5"
    raw = bytearray(path.read_bytes())
    with h5py.File(path, "r") as f:
        offset = f[big].id.get_chunk_info(0).byte_offset
    raw[offset + 8: offset + 64] = bytes(56)  # zeros in the middle of a gzip stream
    damaged.write_bytes(bytes(raw))
    cases["damaged"] = (damaged, big)
    for label, (p, name) in cases.items():
        with pytest.raises(FormatError) as err:
            reader(p)
        assert err.value.file and name in str(err.value), (label, str(err.value))
