"""An interaction run's data: what to run (:class:`Pan`, :class:`InteractionSettings`),
what it gave (:class:`InteractionResult`, one :class:`PanTrace` per pantograph, computed by
:func:`solvers.interaction.simulate`) and the contact-force statistics (the eight EN 50318
quantities of one pantograph, computed by :func:`solvers.statistics.statistics`, which
states the filter and the analysis section) with their names, labels and units."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from catenary_io.errors import InputError
from catenary_io.pantograph import Pantograph

DEFAULT_DT = 5e-4  # [s]: with 0.25 m elements the EN 50318 statistics change < 2 % when both halve


@dataclass(frozen=True)
class Pan:
    """A pantograph on the train: ``behind`` [m] its distance behind the leading one."""

    pantograph: Pantograph
    behind: float = 0.0
    label: str = ""

    @property
    def name(self) -> str:
        return self.label or self.pantograph.name


@dataclass(frozen=True)
class InteractionSettings:
    """What to run. ``start``/``end`` [m]: where the leading/rear pantograph starts and
    where the rear one stops (default: the contact wire's ends); ``analysis`` [m]: the
    section of the statistics (default: without ``run_in`` spans at the start and
    ``run_out`` at the end)."""

    speed_kmh: float
    dt: float = DEFAULT_DT
    alpha: float = -0.05
    contact_stiffness: float = 5e4
    engine: str = "full"
    f_cut: float = 80.0  # modal engine cut-off [Hz] (EN 50318: statistics within 0.4 %)
    start: float | None = None
    end: float | None = None
    analysis: tuple[float, float] | None = None
    run_in: int = 2
    run_out: int = 2
    filter_hz: float = 20.0
    max_active_set_iterations: int = 50

    def __post_init__(self):
        problems = []
        if not self.speed_kmh > 0:
            problems.append(f"speed must be positive, got {self.speed_kmh} km/h")
        if not self.contact_stiffness > 0:
            problems.append(f"contact stiffness must be positive, got {self.contact_stiffness}")
        if self.engine not in ("full", "modal"):
            problems.append(f"engine must be 'full' or 'modal', not {self.engine!r}")
        if not self.filter_hz > 0:
            problems.append("filter cut-off must be positive")
        elif not self.dt > 0 or 0.5 / self.dt <= self.filter_hz:
            problems.append(f"time step {self.dt} s is too coarse for the {self.filter_hz:g} Hz "
                            f"filter (needs dt < {0.5 / self.filter_hz:g} s)")
        if problems:
            raise InputError(problems[0])


@dataclass
class PanTrace:
    """Time histories of one pantograph (per step, SI)."""

    name: str
    behind: float
    x: np.ndarray  # contact point position [m]
    force: np.ndarray  # total contact force [N] (unfiltered)
    head: np.ndarray  # head height [m]
    contacts: np.ndarray  # number of contacts in touch (two at an overlap)
    static_force: float
    wire_uplift: np.ndarray | None = None  # dynamic uplift of the wire under the contact [m]


@dataclass
class InteractionResult:
    settings: InteractionSettings
    engine: str
    t: np.ndarray
    pans: list[PanTrace]
    support_x: np.ndarray
    support_names: tuple[str, ...]
    support_uplift: np.ndarray  # (n_t, n_s) [m] dynamic uplift of the contact wire
    analysis: tuple[float, float]
    info: dict = field(default_factory=dict)
    complete: bool = True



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


@dataclass(frozen=True)
class InteractionRecord:
    """What an interaction file holds: the run, the statistics of each pantograph and
    each pantograph's contact force low-passed as the statistics were
    (:func:`catenary_io.hdf5.write_interaction` writes one, ``read_interaction`` reads it
    back)."""

    result: InteractionResult
    statistics: tuple[ContactStatistics, ...]
    filtered: tuple[np.ndarray, ...]

    def __post_init__(self):
        if not len(self.statistics) == len(self.filtered) == len(self.result.pans):
            raise InputError(f"an interaction record needs one statistics and one filtered "
                             f"force per pantograph ({len(self.result.pans)}), got "
                             f"{len(self.statistics)} and {len(self.filtered)}")
