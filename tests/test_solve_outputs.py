"""`catenary solve` writes OP2, HDF5 and F06-like files that read back identically."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from catenary_io.errors import CatenaryError
from catenary_io.op2 import read_op2
from catenary_io.results_file import read_results
from converters.cli import cli


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("solve")
    result = CliRunner().invoke(cli, ["solve", "en50318", "-o", str(out), "--form-find",
                                      "--modes", "0,5", "--json"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return out, json.loads(result.output)


def test_summary_numbers(solved):
    out, data = solved
    assert data["max_deviation_m"] < 1e-3
    assert data["modes"] > 10 and data["frequencies_hz"][0] > 0.5
    text = (out / "results.f06.txt").read_text()
    assert "REAL EIGENVALUES" in text and "INITIAL EQUILIBRIUM" in text
    for name in ("static_shape.png", "dropper_forces.png", "frequencies.png"):
        assert (out / name).stat().st_size > 1000


def test_op2_and_hdf5_read_back_identically(solved):
    out, _ = solved
    h5 = read_results(out / "results.h5")
    op2 = read_op2(out / "results.op2")
    static, modes = h5.static, h5.modes
    s2, m2 = op2.statics[1], op2.modes[2]
    assert np.array_equal(s2.node_ids, static.node_ids)
    np.testing.assert_array_equal(s2.displacements, static.displacements.astype(np.float32))
    np.testing.assert_array_equal(s2.load_factors, static.load_factors.astype(np.float32))
    np.testing.assert_array_equal(s2.axial_force[-1],
                                  static.axial_force[-1].astype(np.float32))
    assert static.axial_stress.shape == static.axial_force.shape  # N / A, in the HDF5 file
    np.testing.assert_array_equal(m2.shapes, modes.shapes.astype(np.float32))
    np.testing.assert_array_equal(m2.eigenvalues.astype(np.float32),
                                  modes.eigenvalues.astype(np.float32))  # float32 headers
    np.testing.assert_allclose(m2.frequencies, modes.frequencies, rtol=1e-6)
    assert h5.formfinding.max_deviation < 1e-3
    assert len(static.history) == 1 and static.history[0].converged


def test_broken_result_files_raise_our_error(tmp_path, solved):
    out, _ = solved
    data = (out / "results.op2").read_bytes()
    for name, blob in (("text.op2", b"hello world\n" * 10), ("cut.op2", data[: len(data) // 3]),
                       ("empty.op2", b"")):
        path = tmp_path / name
        path.write_bytes(blob)
        with pytest.raises(CatenaryError):
            read_op2(path)
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(CatenaryError):
        read_results(bad)
