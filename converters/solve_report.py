"""``catenary solve``'s summary of a reference solve (:func:`converters.solve.solve_line`):
the numbers as data and as text."""

from __future__ import annotations

import numpy as np


def solve_summary(out) -> dict:
    """The largest vertical displacement [m], Newton iterations, modes and frequencies
    [Hz], the stages' wall times [s], the files, and the form-finding's largest deviation
    from the target [m] when it ran."""
    u = out.static.final
    data = {"max_uz_m": float(np.abs(u[:, 2]).max()),
            "newton_iterations": sum(h.iterations for h in out.static.history),
            "modes": len(out.modes) if out.modes is not None else 0,
            "frequencies_hz": out.modes.frequencies.tolist() if out.modes is not None else [],
            "seconds": out.seconds, "files": [str(f) for f in out.files]}
    if out.formfinding is not None:
        data["max_deviation_m"] = out.formfinding.report.max_deviation
    return data


def solve_text(out, folder) -> list[str]:
    """:func:`solve_summary` in lines, with the form-finding report, for ``folder``."""
    data = solve_summary(out)
    lines = [f"static: max |uz| {data['max_uz_m'] * 1e3:.2f} mm, "
             f"{data['newton_iterations']} Newton iterations"]
    if out.formfinding is not None:
        lines += out.formfinding.report.lines()
    if out.modes is not None and len(out.modes):
        f = out.modes.frequencies
        lines.append(f"modes: {len(f)} from {f[0]:.4f} to {f[-1]:.4f} Hz")
    lines.append(f"wrote {len(out.files)} files to {folder}")
    return lines
