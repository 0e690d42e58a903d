"""The EN 50318:2002 reference case: the standard's self-check of an interaction code.

Inputs are the ones documented in ``shared/domain/reference-cases.md`` section 2 (the
``en50318`` catenary and pantograph presets, with their provenance tags), the analysis
section is the 5th and 6th span, and nothing is tuned: the eight quantities at 250 and
300 km/h are printed against the acceptance ranges as they come out.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from catenary_io.contact import InteractionSettings, Pan
from catenary_io.design import generate
from catenary_io.mesh import build_model
from catenary_io.pantograph import read_pantograph
from catenary_io.presets import en50318
from catenary_io.standards import EN50318_SOURCE, en50318_check

ELEMENT_LENGTH = 0.25  # [m] see solvers.interaction.DEFAULT_DT
SPEEDS = (250.0, 300.0)


def reference_model(element_length: float | None = None):
    design = en50318()
    return build_model(generate(replace(design, element_length=element_length
                                        or ELEMENT_LENGTH)))


def reference_case(settings: InteractionSettings, *, element_length: float | None = None,
                   output: Path | None = None, workers: int | None = None,
                   scheduler=None) -> dict:
    """Run both speeds; return ``{'speeds': {v: {'statistics', 'check'}}, 'lines': [...]}``."""
    from converters.simulate import prepare_line, run_cases, run_line, write_case

    line = prepare_line(reference_model(element_length))
    pan = Pan(read_pantograph("en50318"))
    base = replace(settings, analysis=None, run_in=4, run_out=4)
    cases = run_cases(line, [pan], base, list(SPEEDS), workers=workers, scheduler=scheduler)
    out = {"source": EN50318_SOURCE, "element_length_m": element_length or ELEMENT_LENGTH,
           "dt_s": base.dt, "alpha": base.alpha, "engine": base.engine,
           "contact_stiffness": base.contact_stiffness, "speeds": {}, "files": []}
    lines = [f"EN 50318:2002 reference case ({base.engine} engine, "
             f"{element_length or ELEMENT_LENGTH:g} m elements, dt {base.dt * 1e3:g} ms, "
             f"HHT alpha {base.alpha:g}); ranges: {EN50318_SOURCE}",
             f"{'quantity':<34}" + "".join(f"{f'{v:.0f} km/h':>10} {'range':<12}{'':4}"
                                           for v in SPEEDS)]
    checks = {}
    for result, stats in cases:
        v = result.settings.speed_kmh
        rows = en50318_check(stats[0])
        checks[v] = rows
        out["speeds"][f"{v:g}"] = {"statistics": stats[0].as_dict(), "check": rows,
                                   "run": result.info}
        if output is not None:
            out["files"] += [str(f) for f in write_case(output, f"en50318_{v:g}kmh", result,
                                                        stats)]
    for k, row in enumerate(checks[SPEEDS[0]]):
        cells = []
        for v in SPEEDS:
            r = checks[v][k]
            rng = f"[{r['low']:g}, {r['high']:g}]"
            cells.append(f"{r['value']:10.1f} {rng:<12}{'ok' if r['inside'] else 'OUT':>4}")
        lines.append(f"{row['label'] + ' [' + row['unit'] + ']':<34}" + "".join(cells))
    n_in = sum(r["inside"] for v in SPEEDS for r in checks[v])
    lines.append(f"{n_in} of {2 * len(checks[SPEEDS[0]])} quantities inside their ranges")
    lines += [run_line(result) for result, _ in cases]
    out["inside"] = n_in
    out["lines"] = lines
    return out
