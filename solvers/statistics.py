"""Contact-force statistics of an interaction run, as EN 50318 and EN 50367 state them.

Filter: the contact force of each pantograph is low-pass filtered at ``filter_hz``
(20 Hz by default) with a 4th-order Butterworth filter run forwards and backwards
(zero phase, so an 8th-order magnitude response with -6 dB at the cut-off), over the
whole record, and then cut to the analysis section (so the filter's edge transients fall
outside it). Mean, standard deviation, statistical max/min (mean +/- 3 sigma) and actual
max/min are those of the filtered force over the samples whose contact point lies in the
analysis section. Contact loss is the share of those samples where the unfiltered force
is zero. The uplift is the largest dynamic upward displacement of the contact wire at the
steady arms (supports) inside the analysis section, over the whole run, unfiltered.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

# the statistics' data type lives with the data types; imported here as well, its old home
from catenary_io.contact import QUANTITIES, ContactStatistics, InteractionResult  # noqa: F401
from catenary_io.errors import InputError

FILTER = "4th-order Butterworth low-pass, zero phase (forward-backward)"


def lowpass(signal: np.ndarray, dt: float, cutoff: float = 20.0, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of a uniformly sampled signal."""
    nyquist = 0.5 / dt
    if cutoff >= nyquist:
        raise InputError(f"filter cut-off {cutoff} Hz is not below the Nyquist frequency "
                         f"{nyquist:.1f} Hz of the time step")
    sos = butter(order, cutoff, fs=1 / dt, output="sos")
    if len(signal) <= 3 * (2 * len(sos) + 1):
        raise InputError("the record is too short to filter")
    return sosfiltfilt(sos, signal)


def statistics(result: InteractionResult, pan: int = 0) -> ContactStatistics:
    """The EN 50318 quantities of pantograph ``pan`` over the run's analysis section."""
    tr = result.pans[pan]
    s = result.settings
    a, b = result.analysis
    sel = (tr.x >= a) & (tr.x <= b)
    if sel.sum() < 10:
        raise InputError(f"pantograph {tr.name} spends too little time in the analysis "
                         f"section {a:.1f}-{b:.1f} m (the run covers {tr.x[0]:.1f}-"
                         f"{tr.x[-1]:.1f} m)")
    filtered = lowpass(tr.force, s.dt, s.filter_hz)
    f = filtered[sel]
    mean, std = float(f.mean()), float(f.std())
    tol = 1e-3
    sup = (result.support_x >= a - tol) & (result.support_x <= b + tol)
    uplift = float(result.support_uplift[:, sup].max()) * 1e3 if sup.any() else float("nan")
    return ContactStatistics(
        pantograph=tr.name, speed_kmh=s.speed_kmh, mean=mean, std=std,
        stat_max=mean + 3 * std, stat_min=mean - 3 * std, max=float(f.max()),
        min=float(f.min()), uplift_mm=uplift,
        loss_percent=float(np.mean(tr.force[sel] <= 0.0) * 100), analysis=(a, b),
        samples=int(sel.sum()), filter=f"{FILTER}, {s.filter_hz:g} Hz")

