"""Pantographs: analytic transfer functions, the test bench, identification, files."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from catenary_io.errors import InputError
from catenary_io.pantograph import (
    PRESET_FILES,
    Pantograph,
    read_pantograph,
    read_transfer_csv,
    write_pantograph,
    write_transfer_csv,
)
from converters.cli import cli
from solvers.pantograph import (
    BenchSettings,
    Contact,
    _response_jacobian,
    bench,
    fit,
    frequency_response,
    matrices,
)

BAND = np.array([0.2, 0.7, 1.5, 3.0, 5.0, 8.0, 12.0, 20.0])
TUNED = Contact("unilateral", 5e5, 500.0)  # the seed's tuned contact


def test_single_mass_closed_form():
    m, k, c = 7.0, 4000.0, 12.0
    p = Pantograph("one", (m,), (k,), (c,))
    f = np.array([0.5, 3.0, 10.0])
    w = 2 * np.pi * f
    np.testing.assert_allclose(frequency_response(p, f).value, -(k - w**2 * m + 1j * w * c))
    # a very stiff elastic contact tends to the rigid one; apparent mass tends to the head
    stiff = frequency_response(p, f, Contact("bilateral", 1e12, 0.0)).value
    np.testing.assert_allclose(stiff, frequency_response(p, f).value, rtol=1e-6)
    head = frequency_response(read_pantograph("dsa380"), [200.0]).apparent_mass[0]
    assert abs(head) == pytest.approx(7.12, rel=0.01)


@pytest.mark.parametrize("name", sorted(PRESET_FILES))
def test_recursion_equals_the_matrix_formulas(name):
    """frequency_response (an impedance recursion up the chain) against the module
    docstring's matrix forms, solved frequency by frequency."""
    p = read_pantograph(name)
    M, C, K = matrices(p)
    f = np.geomspace(0.05, 100, 40)
    for contact in (Contact("rigid"), Contact("bilateral", 5e5, 500.0)):
        expected = []
        for w in 2 * np.pi * f:
            D = K - w**2 * M + 1j * w * C
            if contact.kind == "rigid":
                expected.append(-(D[0, 0] - D[0, 1:] @ np.linalg.solve(D[1:, 1:], D[1:, 0])))
            else:
                kc = contact.stiffness + 1j * w * contact.damping
                D[0, 0] += kc
                expected.append(kc * (kc * np.linalg.inv(D)[0, 0] - 1))
        np.testing.assert_allclose(frequency_response(p, f, contact).value, expected,
                                   rtol=1e-9)


def test_fit_jacobian_matches_finite_differences():
    p = read_pantograph("dsa380").with_changes(damping=(1.0, 2.0, 70.0))
    x = np.array(p.masses + p.stiffness + p.damping)
    w = 2 * np.pi * np.geomspace(0.1, 30, 9)
    for contact in (Contact("rigid"), TUNED):
        H, J = _response_jacobian(x, w, contact)
        for j in range(len(x)):
            step = np.zeros_like(x)
            step[j] = 1e-5 * x[j]
            up, down = (frequency_response(_as_pantograph(p, x + s), w / (2 * np.pi),
                                           contact).value for s in (step, -step))
            fd = (up - down) / (2 * step[j])
            np.testing.assert_allclose(x[j] * J[:, j] / np.abs(H), x[j] * fd / np.abs(H),
                                       rtol=0, atol=1e-7)


def _as_pantograph(p, x):
    n = p.n
    return p.with_changes(masses=tuple(x[:n]), stiffness=tuple(x[n:2 * n]),
                          damping=tuple(x[2 * n:]))


@pytest.mark.parametrize("name", sorted(PRESET_FILES))
def test_bench_equals_analytic_with_tuned_contact(name):
    p = read_pantograph(name)
    for contact in (TUNED, Contact("bilateral", 5e5, 500.0)):
        run = bench(p, BAND, BenchSettings(contact=contact))
        ratio = run.transfer.value / frequency_response(p, BAND, contact).value
        assert np.max(np.abs(np.abs(ratio) - 1)) < 0.01
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 2.0
        # the uplift is carried: mean contact force = static force less the roof spring's
        mean = run.contact_force[:, run.time > 7].mean()
        assert 0.95 * p.static_force < mean < 1.001 * p.static_force


def test_contact_models_and_excitation_types_agree_when_contact_holds():
    p = read_pantograph("en50318")
    uni = bench(p, BAND, BenchSettings(contact=TUNED, excitation=1)).transfer.value
    bil = bench(p, BAND, BenchSettings(contact=Contact("bilateral", 5e5, 500.0))).transfer.value
    typ2 = bench(p, BAND, BenchSettings(contact=TUNED, excitation=2)).transfer.value
    np.testing.assert_allclose(uni, bil, rtol=1e-6)
    np.testing.assert_allclose(typ2, uni, rtol=2e-3)
    # a rigid contact agrees at low frequency; the contact spring matters above ~5 Hz
    rigid = bench(p, BAND[:4], BenchSettings(contact=Contact("rigid"))).transfer.value
    np.testing.assert_allclose(np.abs(rigid), np.abs(uni[:4]), rtol=0.02)


def test_contact_loss_distorts_the_transfer_function():
    p = read_pantograph("dsa380")  # 70 N uplift: type 1 at 25 Hz lifts the head off
    run = bench(p, [25.0], BenchSettings(contact=TUNED, excitation=1))
    assert run.contact_force[0, run.time > 7].min() == 0.0
    ratio = run.transfer.value / frequency_response(p, [25.0], TUNED).value
    assert abs(abs(ratio[0]) - 1) > 0.05


def test_zero_contact_damping_gives_spurious_deviations_with_excitation_type_2():
    """The seed's observation (primer section 5): with cc = 0 and excitation type 2
    spurious peaks appear; with the tuned 500 N s/m they do not. Mechanism here: a sine
    switched on at 5 s strikes the contact mode (DSA380 head on 5e5 N/m, ~42 Hz, no damping
    of its own: c1 = c2 = 0); without contact damping it rings through the evaluation
    window and lifts the head off, which the harmonic estimate sees as ragged peaks and
    dips against the analytic function."""
    p = read_pantograph("dsa380")
    f = np.linspace(0.5, 8.0, 16)  # the seed's type-2 band

    def deviation(cc):
        c = Contact("unilateral", 5e5, cc)
        run = bench(p, f, BenchSettings(contact=c, excitation=2, start="switch"))
        ratio = run.transfer.value / frequency_response(p, f, c).value
        lifted = (run.contact_force[:, run.time > 7] <= 0).any(axis=1)
        return np.abs(np.abs(ratio) - 1), np.abs(np.degrees(np.angle(ratio))), lifted

    mag, _, lifted = deviation(0.0)
    assert mag.max() > 0.02 and lifted.sum() >= 4
    mag, phase, lifted = deviation(500.0)
    assert mag.max() < 1e-3 and phase.max() < 0.1 and not lifted.any()


@pytest.mark.parametrize("name", sorted(PRESET_FILES))
def test_identification_recovers_presets_from_noisy_transfer(name):
    p = read_pantograph(name)
    f = np.geomspace(0.1, 30, 80)
    rng = np.random.default_rng(7)
    noise = (rng.normal(size=len(f)) + 1j * rng.normal(size=len(f))) / np.sqrt(2)
    h = frequency_response(p, f).value * (1 + 0.01 * noise)
    r = fit(f, h, p.n)
    q = r.pantograph
    for key in ("masses", "stiffness", "damping"):
        for i, (true, got) in enumerate(zip(getattr(p, key), getattr(q, key), strict=True)):
            if r.sensitivity[f"{key}[{i + 1}]"] > 1e-2:  # determined by the band
                assert got == pytest.approx(true, rel=0.03), (key, i)
    assert r.relative_rms < 0.02
    if name == "dsa380":  # k3 = 0.1 N/m: its resonance lies far below 0.1 Hz
        assert r.sensitivity["stiffness[3]"] < 1e-2


def test_identification_from_the_bench():
    p = read_pantograph("en50318")
    f = np.geomspace(0.2, 20, 16)
    run = bench(p, f, BenchSettings(contact=TUNED))
    r = fit(f, run.transfer.value, 2, contact=TUNED)
    assert r.pantograph.masses == pytest.approx(p.masses, rel=0.02)
    assert r.pantograph.stiffness == pytest.approx(p.stiffness, rel=0.03)


def test_parameter_file_round_trip_and_errors(tmp_path):
    p = read_pantograph("dsa380")
    back = read_pantograph(write_pantograph(p, tmp_path / "p.toml"))
    assert (back.masses, back.stiffness, back.damping) == (p.masses, p.stiffness, p.damping)
    assert back.static_force_mass == p.static_force_mass and back.aero_force(300) == \
        pytest.approx(p.aero_force(300))
    two = p.with_changes(strips={"spacing_m": 0.6, "share": 0.5})
    again = read_pantograph(write_pantograph(two, tmp_path / "two.toml"))
    assert again.strip_points() == ((0.3, 0.5), (-0.3, 0.5)) and p.strip_points() == ((0.0, 1.0),)
    cases = {
        "masses = [7.0, 6.0]\nstiffness = [1.0]\ndamping = [0.0, 0.0]\n": "as many",
        "stiffness = [1.0]\ndamping = [0.0]\n": "masses",
        "masses = [-7.0]\nstiffness = [1.0]\ndamping = [0.0]\n": "positive",
        "masses = ['a']\nstiffness = [1.0]\ndamping = [0.0]\n": "finite numbers",
        "masses = [7.0]\nstiffness = [1.0]\ndamping = [0.0]\nheads = 2\n": "unknown key",
        "masses = [7.0\n": "not valid TOML",
    }
    for k, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"bad{k}.toml"
        path.write_text(text)
        with pytest.raises(InputError, match=message) as err:
            read_pantograph(path)
        assert str(path) in str(err.value)


def test_measured_csv_round_trip_and_errors(tmp_path):
    f = np.array([1.0, 2.0, 3.0])
    h = np.array([1 + 2j, 3 - 1j, -2 + 0.5j])
    back = read_transfer_csv(write_transfer_csv(tmp_path / "m.csv", f, h))
    np.testing.assert_allclose(back[1], h, rtol=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("frequency_hz,real,imag\n1,2,3\n2,x,1\n3,1,1\n")
    with pytest.raises(InputError) as err:
        read_transfer_csv(bad)
    assert err.value.line == 3
    bad.write_text("freq,real,imag\n1,2,3\n")
    with pytest.raises(InputError, match="frequency_hz"):
        read_transfer_csv(bad)
    bad.write_text("frequency_hz,real,imag\n-1,2,3\n2,1,1\n3,1,1\n")
    with pytest.raises(InputError, match="positive"):
        read_transfer_csv(bad)


def test_cli_tf_bench_fit(tmp_path):
    runner = CliRunner()
    out = runner.invoke(cli, ["pantograph", "tf", "dsa380", "--json", "-n", "20"])
    data = json.loads(out.output)
    assert len(data["frequency_hz"]) == 20 and len(data["apparent_mass_real"]) == 20
    res = runner.invoke(cli, ["pantograph", "bench", "en50318", "--contact", "unilateral",
                              "-n", "6", "-o", str(tmp_path / "b")])
    assert res.exit_code == 0 and (tmp_path / "b" / "bench_transfer.png").exists()
    # switched on without contact damping: the struck contact mode shows in the errors
    res = runner.invoke(cli, ["pantograph", "bench", "dsa380", "--contact", "unilateral",
                              "--cc", "0", "--excitation", "2", "--fmin", "5", "--fmax", "8",
                              "-n", "4", "--start", "switch", "-o", str(tmp_path / "s")])
    assert res.exit_code == 0, res.output
    worst = float(res.output.split("max magnitude error")[1].split("%")[0])
    assert worst > 1.0
    res = runner.invoke(cli, ["pantograph", "fit", str(tmp_path / "b" / "bench_transfer.csv"),
                              "--masses", "2", "--contact", "unilateral", "-o",
                              str(tmp_path / "fit.toml"), "--plot", str(tmp_path / "fit.png")])
    assert res.exit_code == 0, res.output
    assert read_pantograph(tmp_path / "fit.toml").n == 2
    assert (tmp_path / "fit.png").stat().st_size > 1000
