"""The contact-force statistics of an interaction run: the eight EN 50318 quantities of
one pantograph (computed by :func:`solvers.statistics.statistics`, which states the
filter and the analysis section) and their names, labels and units."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class ContactStatistics:
    """The eight EN 50318 quantities of one pantograph (N, mm, %)."""

    pantograph: str
    speed_kmh: float
    mean: float
    std: float
    stat_max: float
    stat_min: float
    max: float
    min: float
    uplift_mm: float
    loss_percent: float
    analysis: tuple[float, float]
    samples: int
    filter: str

    def as_dict(self) -> dict:
        return asdict(self)


QUANTITIES = (("mean", "mean contact force Fm", "N"), ("std", "standard deviation", "N"),
              ("stat_max", "statistical max Fm + 3 sigma", "N"),
              ("stat_min", "statistical min Fm - 3 sigma", "N"), ("max", "actual max", "N"),
              ("min", "actual min", "N"), ("uplift_mm", "max uplift at support", "mm"),
              ("loss_percent", "contact loss", "%"))
