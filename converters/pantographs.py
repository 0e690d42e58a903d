"""``catenary pantograph``: a pantograph model's transfer function, its simulated test
bench against that function, and lumped parameters fitted to a measured function."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def transfer_function(model: str, frequencies: np.ndarray, contact):
    """``(pantograph, TransferFunction)``: the analytic contact-force-per-displacement
    function of ``model`` (a preset or a TOML file) at ``frequencies`` [Hz]."""
    from catenary_io.pantograph import read_pantograph
    from solvers.pantograph import frequency_response

    p = read_pantograph(model)
    return p, frequency_response(p, frequencies, contact)


def transfer_data(p, contact_kind: str, tf) -> dict:
    """The function as data: frequencies [Hz], F/z [N/m] and apparent mass [kg]."""
    return {"pantograph": p.name, "contact": contact_kind,
            "frequency_hz": tf.frequency.tolist(),
            "force_per_displacement_real": tf.value.real.tolist(),
            "force_per_displacement_imag": tf.value.imag.tolist(),
            "apparent_mass_real": tf.apparent_mass.real.tolist(),
            "apparent_mass_imag": tf.apparent_mass.imag.tolist()}


def transfer_text(p, contact_kind: str, tf) -> list[str]:
    """The function as a table: magnitude, phase and apparent mass per frequency."""
    lines = [f"{p.name}: {contact_kind} contact",
             "  f [Hz]      |F/z| [N/m]   phase [deg]   |apparent mass| [kg]"]
    for fk, h, m in zip(tf.frequency, tf.value, tf.apparent_mass, strict=True):
        lines.append(f"  {fk:8.3f}  {abs(h):13.5g}  {np.degrees(np.angle(h)):11.2f}  "
                     f"{abs(m):12.4g}")
    return lines


def bench_report(model: str, frequencies: np.ndarray, contact, *, excitation: int,
                 start: str, output: Path) -> list[str]:
    """Simulate the stepped-sine test bench of ``model`` at ``frequencies`` [Hz], write
    the measured function (CSV, and a PNG beside the analytic one) into ``output``, and
    return its largest magnitude [%] and phase [deg] errors against the analytic function
    and the least contact force [N] after 7 s."""
    from catenary_io.pantograph import read_pantograph, write_transfer_csv
    from converters.plots import plot_transfer
    from solvers.pantograph import BenchSettings, bench, frequency_response

    p = read_pantograph(model)
    run = bench(p, frequencies, BenchSettings(contact=contact, excitation=excitation,
                                              start=start))
    exact = frequency_response(p, frequencies, contact, label=f"{p.name}: analytic")
    write_transfer_csv(output / "bench_transfer.csv", frequencies, run.transfer.value)
    plot_transfer([run.transfer, exact], output / "bench_transfer.png", p.name)
    ratio = run.transfer.value / exact.value
    return [f"bench vs analytic over {frequencies[0]:g}-{frequencies[-1]:g} Hz: max "
            f"magnitude error {np.abs(np.abs(ratio) - 1).max() * 100:.3f} %, max phase error "
            f"{np.abs(np.degrees(np.angle(ratio))).max():.3f} deg; minimum contact force "
            f"{run.contact_force[:, run.time > 7].min():.1f} N",
            f"wrote {output / 'bench_transfer.csv'} and {output / 'bench_transfer.png'}"]


def fit_report(measured: str, n_masses: int, output: str, contact, *,
               start: str | None = None, static_force: float = 0.0,
               plot: str | None = None) -> list[str]:
    """Fit ``n_masses`` lumped masses, springs and dampers to the measured function
    (CSV ``measured``), from ``start`` (a pantograph) or a neutral guess; write the
    parameter file ``output`` (and a PNG ``plot``) and return the fit's errors, the
    parameters and those the band does not determine."""
    from catenary_io.pantograph import read_pantograph, read_transfer_csv, write_pantograph
    from solvers.pantograph import TransferFunction, fit, frequency_response

    f, h = read_transfer_csv(measured)
    initial = read_pantograph(start) if start else None
    r = fit(f, h, n_masses, initial=initial, contact=contact, static_force=static_force,
            name=Path(output).stem)
    write_pantograph(r.pantograph, output)
    if plot:
        from converters.plots import plot_transfer

        plot_transfer([TransferFunction(f, h, "measured"),
                       frequency_response(r.pantograph, f, contact, label="fit")], plot,
                      f"fit of {Path(measured).name}")
    lines = [f"fit: rms relative error {r.relative_rms * 100:.2f} %, max "
             f"{r.max_relative * 100:.2f} %, R^2 {r.r_squared:.5f}"]
    lines += [f"  {key:<10} " + ", ".join(f"{v:.5g}" for v in getattr(r.pantograph, key))
              for key in ("masses", "stiffness", "damping")]
    weak = [k for k, v in r.sensitivity.items() if v < 1e-2]
    if weak:
        lines.append("  not determined by this band: " + ", ".join(weak))
    return lines + [f"wrote {output}"]
