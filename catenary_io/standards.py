"""Acceptance ranges of the standards the interaction is checked against.

EN 50318:2002 reference case [C]: EN 50318:2002, as reproduced in Table III of Wang, Liu
et al., "An extended Habedank's equation-based EMTP model of pantograph arcing", IEEE
(see ``shared/domain/reference-cases.md`` section 2).
"""

from __future__ import annotations

from catenary_io.contact import QUANTITIES, ContactStatistics

EN50318_SOURCE = ("EN 50318:2002 reference-model acceptance ranges [C], as reproduced in "
                  "Table III of Wang, Liu et al. (IEEE)")

# speed [km/h] -> quantity -> (low, high); forces in N, uplift in mm, loss in %
EN50318_RANGES: dict[int, dict[str, tuple[float, float]]] = {
    250: {"mean": (110, 120), "std": (26, 31), "stat_max": (190, 210), "stat_min": (20, 40),
          "max": (175, 210), "min": (50, 75), "uplift_mm": (48, 55), "loss_percent": (0, 0)},
    300: {"mean": (110, 120), "std": (32, 40), "stat_max": (210, 230), "stat_min": (-5, 20),
          "max": (190, 225), "min": (30, 55), "uplift_mm": (55, 65), "loss_percent": (0, 0)},
}

# one independent code's passing run, for orientation only [C, same paper]
EN50318_ORIENTATION = {250: {"mean": 118.2, "std": 27.6, "uplift_mm": 52.2},
                       300: {"mean": 118.7, "std": 32.8, "uplift_mm": 59.7}}


def en50318_check(stats: ContactStatistics) -> list[dict]:
    """Rows ``{quantity, value, low, high, inside}`` of a run against the ranges of its
    speed (250 or 300 km/h)."""
    speed = int(round(stats.speed_kmh))
    if speed not in EN50318_RANGES:
        raise KeyError(f"EN 50318:2002 gives ranges at 250 and 300 km/h, not {speed}")
    rows = []
    for key, label, unit in QUANTITIES:
        lo, hi = EN50318_RANGES[speed][key]
        value = getattr(stats, key)
        rows.append({"quantity": key, "label": label, "unit": unit, "value": value,
                     "low": lo, "high": hi, "inside": bool(lo <= value <= hi)})
    return rows
