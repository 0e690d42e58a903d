"""Design input: a parametric line generator that writes the survey format.

The generator lays out supports from the span list, places droppers by the usual rule
(first dropper at ``first_dropper`` from each support, the rest evenly spaced, either a
given count per span or no further apart than ``max_dropper_spacing``), sets the
contact-wire height at every dropper (nominal height profile, minus a parabolic presag
between the first and last dropper of a span, plus the rise of the ending wire in an
overlap) and computes the designed heights of everything that is *not* prescribed
(contact wire at the steady arms, messenger and stitch wire at the dropper tops) from the
equilibrium of taut strings (horizontal tension H, weight w per metre, point loads P):

    z(x) = z_a + (z_b - z_a) (x - x_a) / L - M(x) / H,

with ``M`` the simply supported bending moment of the loads. That is the classical
catenary design calculation; the nonlinear FE form-finding later makes it exact.

Overlaps: section ``k`` spans supports ``sections[k] = (first, last)``; where the next
section starts before this one ends, both run in parallel over those spans, each wire at
working height up to the middle of the overlap and rising by ``overlap_lift`` to its
anchor at the overlap's end mast along a parabola (a straight ramp would put the whole
kink force on one dropper and push it into compression).

Checks: :func:`check_design` holds every field to its type and to a stated range
(:class:`DesignLimits`: tensions, spans, heights, presag, dropper gaps, element length,
...), the names to the library and the sections to the span list, and estimates the
mesh's node count against the mesh budget (:func:`catenary_io.mesh.node_budget`,
raised with ``CATENARY_MAX_NODES``) before anything is generated. A design read from a
file carries its :class:`Origin`, so every problem, including those :func:`generate`
finds while solving the strings, names the file and the line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from functools import partial
from numbers import Integral, Real
from typing import NamedTuple

import numpy as np
from scipy.linalg.lapack import dgtsv

from catenary_io.errors import InputError, Problem, SolverError
from catenary_io.library import Library, builtin_library
from catenary_io.mesh import MAX_NODES_VARIABLE, node_budget
from catenary_io.survey import DropperRow, PointRow, Survey, WireRow
from catenary_io.units import STANDARD_GRAVITY


@dataclass(frozen=True)
class StitchDesign:
    """A Y-stitch wire at every intermediate support: ``length`` [m], ``tension`` [N]."""

    length: float
    conductor: str
    tension: float


@dataclass(frozen=True)
class DesignLimits:
    """The stated bounds a design is checked against (SI units).

    Engineering bounds set wide around the lines in service (the comments give the
    usual values), not impossibilities: an expert widens one in a design file's
    ``[limits]`` table (``max_span = 200``) or in Python with
    ``design.with_changes(limits=replace(design.limits, max_span=200.0))``.
    """

    max_spans: int = 1000  # spans in one design (La-Ka: 36; 1000 is about 65 km)
    min_span: float = 5.0  # m
    max_span: float = 150.0  # m (in service 45-80 m; Re200 at most 80 m)
    max_length: float = 100e3  # m, the sum of the spans
    min_tension: float = 500.0  # N: any wire, and the messenger less its stitch wire
    max_tension: float = 100e3  # N (Re330's contact wire: 27 kN)
    min_system_height: float = 0.2  # m (1.2-1.8 m in service)
    max_system_height: float = 5.0  # m
    max_height: float = 10.0  # m: the contact wire above the rail (4.95-6.5 m)
    max_presag: float = 1 / 200  # of the shortest span (the 2015 benchmark: 1/1000)
    min_gap: float = 1.0  # m between two attachment points of one wire
    max_droppers_per_span: int = 50
    max_dropper_stiffness: float = 1e9  # N/m (EN 50318: 1e5 N/m)
    max_stagger: float = 1.0  # m (+/-0.2-0.4 m in service)
    max_overlap_lift: float = 2.0  # m
    max_overlap_offset: float = 1.0  # m
    min_element_length: float = 0.01  # m
    max_element_length: float = 10.0  # m


LIMIT_NAMES = tuple(f.name for f in fields(DesignLimits))
COUNT_LIMITS = ("max_spans", "max_droppers_per_span")


@dataclass(frozen=True)
class Origin:
    """Where a design was read from: the file, the line each key is written on
    (``"presag"``, ``"stitch.tension"``) and the line standing for a value the file did
    not write (its ``preset`` key's, else its first key's)."""

    file: str
    lines: dict[str, int] = field(default_factory=dict)
    default_line: int | None = None

    def line(self, *names: str) -> int | None:
        """The line of the first of ``names`` the file wrote, else the default line."""
        return next((self.lines[n] for n in names if n in self.lines), self.default_line)

    def without(self, names) -> Origin:
        """This origin less the lines of fields changed after reading (``names``)."""
        return replace(self, lines={k: v for k, v in self.lines.items()
                                    if k.split(".")[0] not in names})


@dataclass(frozen=True)
class LineDesign:
    """Design parameters of a line (SI units). See the module docstring for the rules."""

    name: str
    spans: tuple[float, ...]
    contact_wire: str
    contact_wire_tension: float
    messenger_wire: str
    messenger_tension: float
    system_height: float = 1.2
    contact_wire_height: float = 5.5
    height_profile: tuple[tuple[float, float], ...] = ()
    presag: float = 0.0
    first_dropper: float = 4.5
    droppers_per_span: int = 0
    max_dropper_spacing: float = 12.0
    dropper_conductor: str = "BzII-10"
    dropper_stiffness: float = math.nan
    dropper_top_clamp: str = "clamp-dropper-mw"
    dropper_bottom_clamp: str = "clamp-dropper-cw"
    stitch: StitchDesign | None = None
    stagger: float = 0.0
    steady_arm: str = "steady-arm-generic"
    support: str = "support-rigid"
    sections: tuple[tuple[int, int], ...] = ()
    overlap_lift: float = 0.5
    overlap_offset: float = 0.2
    element_length: float = 0.5
    damping_ratio: float = math.nan
    description: str = ""
    source: str = ""
    provenance: dict = field(default_factory=dict)
    limits: DesignLimits = field(default_factory=DesignLimits)
    origin: Origin | None = field(default=None, compare=False, repr=False)

    def with_changes(self, **changes) -> LineDesign:
        """A copy with ``changes`` (dataclass fields) applied; a changed field is no
        longer reported at its line in the design file."""
        if self.origin is not None and "origin" not in changes:
            changes["origin"] = self.origin.without(changes)
        return replace(self, **changes)

    def problem(self, message: str, name: str, *related: str) -> Problem:
        """A problem with field ``name``, at the line of ``name`` (or of the first of
        ``related`` written) in the design file, or in ``<design NAME>`` without one."""
        if self.origin is None:
            return Problem(message, f"<design {self.name}>", field=name)
        return Problem(message, self.origin.file, self.origin.line(name, *related),
                       field=name)

    @property
    def support_x(self) -> np.ndarray:
        """Support positions [m], starting at 0."""
        return np.concatenate([[0.0], np.cumsum(self.spans)])

    def dropper_offsets(self, span: float) -> np.ndarray:
        """Dropper positions within one span, measured from its first support [m]."""
        inner = span - 2 * self.first_dropper
        if self.droppers_per_span == 1:
            return np.array([span / 2])
        n = self.droppers_per_span or (math.ceil(inner / self.max_dropper_spacing - 1e-9) + 1)
        return self.first_dropper + np.linspace(0.0, inner, n)


def finite(value) -> bool:
    """True for a real number (not a bool) that is finite; an integer too large for a
    float is not."""
    if isinstance(value, bool) or not isinstance(value, Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def shown(value, width: int = 40) -> str:
    """``repr(value)``, cut to ``width`` characters for a message."""
    text = repr(value)
    return text if len(text) <= width else text[:width] + "..."


# --- checks -------------------------------------------------------------------------
NAME_FIELDS = ("name", "contact_wire", "messenger_wire", "dropper_conductor",
               "dropper_top_clamp", "dropper_bottom_clamp", "steady_arm", "support")
TEXT_FIELDS = ("description", "source")
NUMBER_FIELDS = ("contact_wire_tension", "messenger_tension", "system_height",
                 "contact_wire_height", "presag", "first_dropper", "max_dropper_spacing",
                 "stagger", "overlap_lift", "overlap_offset", "element_length")
UNSET_NUMBER_FIELDS = ("dropper_stiffness", "damping_ratio")  # NaN: not given
COMPONENT_KINDS = {"dropper_top_clamp": ("dropper_clamp", "clamp"),
                   "dropper_bottom_clamp": ("dropper_clamp", "clamp"),
                   "steady_arm": ("steady_arm",), "support": ("support",)}


def check_design(design: LineDesign, library: Library | None = None) -> list[Problem]:
    """Every problem with ``design`` (types, stated ranges, library names, sections,
    dropper layout, mesh size); an empty list when it is sound."""
    lib = library or builtin_library()
    p = _check_types(design)
    if p:
        return p
    p = _check_spans(design, lib)
    if p:
        return p
    for check in (_check_numbers, _check_names, _check_sections, _check_profile):
        p += check(design, lib)
    if p:
        return p
    for check in (_check_droppers, _check_stitch, _check_size):
        p += check(design, lib)
    return p


def _pairs(value, kind) -> bool:
    return isinstance(value, tuple | list) and all(
        isinstance(v, tuple | list) and len(v) == 2 and all(kind(x) for x in v) for v in value)


def _whole(value) -> bool:
    return isinstance(value, Integral) and not isinstance(value, bool)


def _check_types(d: LineDesign) -> list[Problem]:
    p = []

    def want(ok: bool, name: str, what: str, value) -> None:
        if not ok:
            p.append(d.problem(f"expected {what}, got {shown(value)}", name))

    for name in NAME_FIELDS + TEXT_FIELDS:
        value = getattr(d, name)
        want(isinstance(value, str), name, "text", value)
    for name in NUMBER_FIELDS:
        want(finite(getattr(d, name)), name, "a finite number", getattr(d, name))
    for name in UNSET_NUMBER_FIELDS:
        value = getattr(d, name)
        want(finite(value) or (isinstance(value, float) and math.isnan(value)), name,
             "a finite number (or NaN: not given)", value)
    want(isinstance(d.spans, tuple | list) and all(finite(s) for s in d.spans), "spans",
         "a list of finite span lengths [m]", d.spans)
    want(_whole(d.droppers_per_span), "droppers_per_span", "a whole number",
         d.droppers_per_span)
    want(_pairs(d.sections, _whole), "sections", "a list of [first, last] support "
         "indices", d.sections)
    want(_pairs(d.height_profile, finite), "height_profile", "a list of [x, height] "
         "pairs [m]", d.height_profile)
    want(isinstance(d.provenance, dict), "provenance", "a table", d.provenance)
    if d.stitch is not None:
        st = d.stitch
        want(isinstance(st, StitchDesign), "stitch", "a stitch wire (length, conductor, "
             "tension)", st)
        if isinstance(st, StitchDesign):
            want(finite(st.length), "stitch.length", "a finite number", st.length)
            want(finite(st.tension), "stitch.tension", "a finite number", st.tension)
            want(isinstance(st.conductor, str), "stitch.conductor", "text", st.conductor)
    if not isinstance(d.limits, DesignLimits):
        want(False, "limits", "design limits", d.limits)
    else:
        for name in LIMIT_NAMES:
            value = getattr(d.limits, name)
            want((_whole(value) if name in COUNT_LIMITS else finite(value)) and value > 0,
                 f"limits.{name}", "a positive whole number" if name in COUNT_LIMITS
                 else "a positive finite number", value)
    return p


def _outside(value: float, low: float, high: float, unit: str, bounds: str) -> str:
    return (f"{value:.6g} {unit} is outside {low:.6g} to {high:.6g} {unit} "
            f"({bounds})").replace("  ", " ")


class _Range(NamedTuple):
    """A number's stated range; ``open`` names an end that is excluded, ``related`` the
    fields its bounds depend on."""

    name: str
    value: float
    low: float
    high: float
    unit: str
    bounds: str
    open: str = ""
    related: tuple[str, ...] = ()


def _ranges(d: LineDesign) -> list[_Range]:
    lim, short = d.limits, min(d.spans)
    tension = "min_tension, max_tension"
    rows = [
        _Range("contact_wire_tension", d.contact_wire_tension, lim.min_tension,
               lim.max_tension, "N", tension),
        _Range("messenger_tension", d.messenger_tension, lim.min_tension, lim.max_tension,
               "N", tension),
        _Range("system_height", d.system_height, lim.min_system_height,
               lim.max_system_height, "m", "min_system_height, max_system_height"),
        _Range("contact_wire_height", d.contact_wire_height, 0.0, lim.max_height, "m",
               "above the rail, at most max_height", "low"),
        _Range("presag", d.presag, 0.0, lim.max_presag * short, "m",
               f"max_presag = {lim.max_presag:.4g} of the shortest span, {short:g} m",
               related=("spans",)),
        _Range("first_dropper", d.first_dropper, lim.min_gap, short / 2, "m",
               "min_gap, below half the shortest span", "high", ("spans",)),
        _Range("max_dropper_spacing", d.max_dropper_spacing, lim.min_gap, lim.max_span,
               "m", "min_gap, max_span"),
        _Range("stagger", d.stagger, 0.0, lim.max_stagger, "m", "max_stagger"),
        _Range("overlap_lift", d.overlap_lift, 0.0, lim.max_overlap_lift, "m",
               "max_overlap_lift"),
        _Range("overlap_offset", d.overlap_offset, 0.0, lim.max_overlap_offset, "m",
               "max_overlap_offset"),
        _Range("element_length", d.element_length, lim.min_element_length,
               lim.max_element_length, "m", "min_element_length, max_element_length"),
    ]
    if not math.isnan(d.dropper_stiffness):
        rows.append(_Range("dropper_stiffness", d.dropper_stiffness, 0.0,
                           lim.max_dropper_stiffness, "N/m",
                           "positive, at most max_dropper_stiffness", "low"))
    if not math.isnan(d.damping_ratio):
        rows.append(_Range("damping_ratio", d.damping_ratio, 0.0, 1.0, "",
                           "a fraction of critical damping, below 1", "high"))
    if d.stitch is not None:
        rows += [_Range("stitch.length", d.stitch.length, 2 * lim.min_gap,
                        short - lim.min_gap, "m", "min_gap either side of the support, "
                        "min_gap shorter than the shortest span", related=("stitch", "spans")),
                 _Range("stitch.tension", d.stitch.tension, lim.min_tension,
                        d.messenger_tension - lim.min_tension, "N", "min_tension, leaving "
                        "the messenger between its clamps min_tension",
                        related=("stitch", "messenger_tension"))]
    return rows


def _check_numbers(d: LineDesign, lib: Library) -> list[Problem]:
    p = []
    for r in _ranges(d):
        above = r.value > r.low if r.open == "low" else r.value >= r.low
        below = r.value < r.high if r.open == "high" else r.value <= r.high
        if not (above and below):
            p.append(d.problem(_outside(r.value, r.low, r.high, r.unit, r.bounds), r.name,
                               *r.related))
    if not 0 <= d.droppers_per_span <= d.limits.max_droppers_per_span:
        p.append(d.problem(f"{d.droppers_per_span} is outside 0 (spaced by "
                           f"max_dropper_spacing) to {d.limits.max_droppers_per_span} "
                           "(max_droppers_per_span)", "droppers_per_span"))
    return p


def _check_spans(d: LineDesign, lib: Library) -> list[Problem]:
    lim, spans = d.limits, np.asarray(d.spans, dtype=float)
    if not 1 <= len(spans) <= lim.max_spans:
        return [d.problem(f"{len(spans)} spans: expected 1 to {lim.max_spans} (max_spans)",
                          "spans")]
    bad = np.where((spans < lim.min_span) | (spans > lim.max_span))[0]
    if len(bad):
        k = int(bad[0])
        return [d.problem(f"span {k + 1} of {len(spans)}: "
                          + _outside(spans[k], lim.min_span, lim.max_span, "m",
                                     "min_span, max_span"), "spans")]
    if spans.sum() > lim.max_length:
        return [d.problem(f"the spans add up to {spans.sum():.6g} m, over max_length = "
                          f"{lim.max_length:.6g} m", "spans")]
    return []


def _check_names(d: LineDesign, lib: Library) -> list[Problem]:
    p = [] if d.name.strip() else [d.problem("the line needs a name", "name")]
    conductors = [(n, getattr(d, n)) for n in ("contact_wire", "messenger_wire",
                                               "dropper_conductor")]
    if d.stitch is not None:
        conductors.append(("stitch.conductor", d.stitch.conductor))
    for name, value in conductors:
        if value not in lib.conductors:
            p.append(d.problem(f"unknown wire type '{value}' (not in the conductor library)",
                               name, name.split(".")[0]))
    for name, kinds in COMPONENT_KINDS.items():
        comp = lib.components.get(getattr(d, name))
        if comp is None or comp.kind not in kinds:
            known = sorted(c.name for c in lib.components.values() if c.kind in kinds)
            p.append(d.problem(f"'{getattr(d, name)}' is not a {' or '.join(kinds)} in the "
                               f"component library (known: {', '.join(known)})", name))
    return p


def _check_sections(d: LineDesign, lib: Library) -> list[Problem]:
    n, secs = len(d.spans), [tuple(s) for s in d.sections]
    if not secs:
        return []
    why = None
    bad = [k for k, (a, b) in enumerate(secs) if not 0 <= a < b <= n]
    if bad:
        a, b = secs[bad[0]]
        why = f"section {bad[0] + 1} ({a}, {b}) is not a support range inside 0..{n}"
    elif secs[0][0] != 0 or max(b for _, b in secs) != n:
        why = f"the sections must cover the whole line, supports 0 to {n}"
    else:
        for k, ((a0, b0), (a1, b1)) in enumerate(zip(secs, secs[1:], strict=False), start=1):
            if not (a0 < a1 and b0 <= b1):
                why = (f"section {k + 1} ({a1}, {b1}) must start and end after section {k} "
                       f"({a0}, {b0})")
            elif a1 > b0:
                why = f"sections {k} and {k + 1} leave spans {b0}..{a1} without a wire"
            if why:
                break
    return [d.problem(why, "sections", "n_sections")] if why else []


def _check_profile(d: LineDesign, lib: Library) -> list[Problem]:
    if not d.height_profile:
        return []
    x, h = np.asarray(d.height_profile, dtype=float).T
    if np.any(np.diff(x) <= 0):
        return [d.problem("the x positions must increase", "height_profile")]
    bad = np.where((h <= 0) | (h > d.limits.max_height))[0]
    if len(bad):
        return [d.problem(f"height at x = {x[bad[0]]:g} m: "
                          + _outside(h[bad[0]], 0, d.limits.max_height, "m",
                                     "above the rail, at most max_height"), "height_profile")]
    return []


def _check_droppers(d: LineDesign, lib: Library) -> list[Problem]:
    gap = d.limits.min_gap
    for span in np.unique(d.spans):
        offsets = d.dropper_offsets(span)
        gaps = np.diff(np.concatenate([[0.0], offsets, [span]]))
        if len(offsets) > d.limits.max_droppers_per_span:
            return [d.problem(f"{len(offsets)} droppers in a {span:g} m span, over "
                              f"max_droppers_per_span = {d.limits.max_droppers_per_span}",
                              "max_dropper_spacing", "droppers_per_span")]
        if gaps.min() < gap:
            return [d.problem(f"droppers in a {span:g} m span would come {gaps.min():.3g} m "
                              f"apart (or from the support), under min_gap = {gap:g} m",
                              "first_dropper", "droppers_per_span", "max_dropper_spacing")]
    return []


def _check_stitch(d: LineDesign, lib: Library) -> list[Problem]:
    if d.stitch is None:
        return []
    half, gap = d.stitch.length / 2, d.limits.min_gap
    for span in np.unique(d.spans):
        offsets = d.dropper_offsets(span)
        near = np.minimum(np.abs(offsets - half), np.abs(span - offsets - half)).min()
        if near < gap:
            return [d.problem(f"a stitch end would come {near:.3g} m from a dropper in a "
                              f"{span:g} m span, under min_gap = {gap:g} m", "stitch.length",
                              "stitch")]
    return []


def estimated_nodes(design: LineDesign) -> int:
    """About how many nodes the design's mesh has (an estimate from above: wire lengths
    along the track plus 10 % for sag, lift and stagger; one node per point)."""
    xs, h = design.support_x, design.element_length
    counts = np.array([len(design.dropper_offsets(s)) for s in design.spans])
    total = 0.0
    for a, b in design.sections or ((0, len(design.spans)),):
        wire = 1.1 * (xs[b] - xs[a]) / h + (b - a + 1) + counts[a:b].sum()
        total += 2 * wire
        if design.stitch is not None:
            total += max(b - a - 1, 0) * (1.1 * design.stitch.length / h + 4)
    return int(total)


def _check_size(d: LineDesign, lib: Library) -> list[Problem]:
    budget, nodes = node_budget(), estimated_nodes(d)
    if nodes <= budget:
        return []
    return [d.problem(f"the mesh would have about {nodes:.4g} nodes ({len(d.spans)} spans, "
                      f"{d.element_length:g} m elements), over the budget of {budget}: use a "
                      f"longer element_length or fewer spans, or raise the budget with "
                      f"{MAX_NODES_VARIABLE}", "element_length", "spans")]


def layout_sections(n_spans: int, n_sections: int, overlap_spans: int) -> tuple:
    """Support ranges of ``n_sections`` equal tension sections overlapping by some spans."""
    if n_sections < 1 or overlap_spans < 0:
        raise InputError("need at least one section and a non-negative overlap")
    if n_sections == 1:
        return ((0, n_spans),)
    starts = [round(k * (n_spans - overlap_spans) / n_sections) for k in range(n_sections)]
    bounds = [(starts[k], starts[k + 1] + overlap_spans if k + 1 < n_sections else n_spans)
              for k in range(n_sections)]
    for k, (a, b) in enumerate(bounds):
        inner = [x for x in (bounds[k - 1][1] if k else None,
                             bounds[k + 1][0] if k + 1 < n_sections else None) if x is not None]
        if b - a < overlap_spans * len(inner) + 1 or any(not (a < x <= b) for x in inner):
            raise InputError(f"{n_spans} spans are too few for {n_sections} sections "
                             f"overlapping by {overlap_spans} spans")
    return tuple(bounds)


def _string(x_held, z_held, x_free, p_free, w, H):
    """Taut-string shape: heights at free points and downward loads on held points.

    ``x_held``/``z_held`` held points; free points carry downward loads ``p_free``
    [N]; ``w`` [N/m] the weight per horizontal length; ``H`` [N] the horizontal tension,
    a number or a function giving each segment's tension from the x of its middle (an
    array). Vertical equilibrium of every free node is a tridiagonal system (LAPACK's
    ``gtsv``: a long section has thousands of points); with the weight lumped at the
    nodes it gives exact nodal heights of the funicular (parabolic) string.
    """
    x_held, z_held = np.asarray(x_held, float), np.asarray(z_held, float)
    x_free, p_free = np.asarray(x_free, float), np.asarray(p_free, float)
    x = np.concatenate([x_held, x_free])
    order = np.argsort(x, kind="stable")
    x = x[order]
    held = np.concatenate([np.ones(len(x_held), bool), np.zeros(len(x_free), bool)])[order]
    load = np.concatenate([np.zeros(len(x_held)), p_free])[order]
    dx = np.diff(x)
    c = (H(x[:-1] + dx / 2) if callable(H) else float(H)) / dx  # segment stiffness H / dx
    nodal = load + w * np.concatenate([[0], dx / 2]) + w * np.concatenate([dx / 2, [0]])
    z = np.zeros(len(x))
    z[held] = z_held[np.argsort(x_held, kind="stable")]
    free = np.flatnonzero(~held)
    if len(free):
        z[free] = _solve_free(c, held, z, free, nodal)
    flux = c * np.diff(z)  # the string's vertical pull across each segment
    # downward load on each held node: what the string pulls, plus its lumped weight
    reaction = (np.concatenate([[0], flux]) - np.concatenate([flux, [0]]) + nodal)[held]
    z_free = z[free][np.argsort(np.argsort(x_free, kind="stable"), kind="stable")]
    return z_free, reaction


def _solve_free(c, held, z, free, nodal):
    """Heights of the free nodes: the tridiagonal rows of the string's stiffness."""
    left = np.concatenate([[0.0], c])[free]  # stiffness to the node before
    right = np.concatenate([c, [0.0]])[free]  # and after
    zpad, hpad = np.concatenate([[0.0], z, [0.0]]), np.concatenate([[False], held, [False]])
    rhs = (-nodal[free] + left * np.where(hpad[free], zpad[free], 0.0)
           + right * np.where(hpad[free + 2], zpad[free + 2], 0.0))
    linked = np.diff(free) == 1  # consecutive free nodes share a segment
    off = np.where(linked, -right[:-1], 0.0)
    if len(free) == 1:  # gtsv wants at least two rows
        return rhs / (left + right)
    *_, z_free, info = dgtsv(off, left + right, off, rhs)
    if info != 0:
        raise SolverError(f"string heights: tridiagonal system singular (LAPACK info {info})")
    return z_free


def _height(design: LineDesign, x: np.ndarray) -> np.ndarray:
    if design.height_profile:
        px, ph = np.array(design.height_profile, dtype=float).T
        return np.interp(x, px, ph)
    return np.full(np.shape(x), design.contact_wire_height, dtype=float)


def _check_hung(design: LineDesign, sec: str, d_x, lifted, f_dropper, length,
                heights) -> None:
    """Refuse a section whose droppers would push or be too short (written so that a
    NaN counts as a failure); ``lifted`` marks the droppers in an overlap's rise."""
    if not np.all(np.isfinite(heights)):
        raise InputError(design.problem(f"section {sec}: the wires' heights do not come out "
                                        "finite", "contact_wire_tension", "messenger_tension"))
    bad = np.flatnonzero(~(f_dropper > 0))
    if len(bad):
        k = bad[0]
        causes = ["overlap_lift"] if lifted[k] else []
        causes += [n for n in ("presag", "height_profile") if getattr(design, n)]
        causes += ["contact_wire_tension"]
        raise InputError(design.problem(
            f"section {sec}: dropper at x = {d_x[k]:.2f} m would be in compression (the "
            "contact wire is bent more than its tension and weight allow; check "
            f"{', '.join(causes)})", *causes))
    short = np.flatnonzero(~(length >= 0.1))
    if len(short):
        raise InputError(design.problem(
            f"section {sec}: dropper at x = {d_x[short[0]]:.2f} m is "
            f"{length[short[0]] * 1000:.0f} mm long (at least 100 mm); increase the system "
            "height or the messenger tension", "system_height", "messenger_tension"))


def generate(design: LineDesign, library: Library | None = None) -> Survey:
    """Generate the survey (designed geometry) of a line design."""
    lib = library or builtin_library()
    problems = check_design(design, lib)
    if problems:
        raise InputError(problems)
    sections = design.sections or ((0, len(design.spans)),)
    wires, points, droppers = [], [], []
    for s in range(len(sections)):
        rows = _section_rows(design, lib, _section(sections, s))
        wires += rows[0]
        points += rows[1]
        droppers += rows[2]
    # messenger rows must be in x order per wire (stitch ends were appended)
    order = {w.name: k for k, w in enumerate(wires)}
    points.sort(key=lambda p: (order[p.wire], p.x))
    meta = {"description": design.description, "source": design.source}
    if not math.isnan(design.damping_ratio):
        meta["damping_ratio"] = design.damping_ratio
    source = design.origin.file if design.origin else f"<design {design.name}>"
    return Survey(name=design.name, wires=wires, points=points, droppers=droppers, library=lib,
                  element_length=design.element_length, gravity=STANDARD_GRAVITY, meta=meta,
                  source=source)


class _Section(NamedTuple):
    """Tension section ``index`` (named ``name``) over supports ``a`` to ``b``;
    ``prev_end``/``next_start``: the support where the section before ends and the one
    after starts (None at the line's ends): past them the sections overlap."""

    index: int
    name: str
    a: int
    b: int
    prev_end: int | None
    next_start: int | None

    @property
    def starts_in_overlap(self) -> bool:
        return self.prev_end is not None and self.prev_end > self.a

    @property
    def ends_in_overlap(self) -> bool:
        return self.next_start is not None and self.next_start < self.b


def _section(sections: tuple, s: int) -> _Section:
    a, b = sections[s]
    return _Section(s, f"S{s + 1}", a, b, sections[s - 1][1] if s > 0 else None,
                    sections[s + 1][0] if s + 1 < len(sections) else None)


class _Heights(NamedTuple):
    """A section's designed geometry: droppers at ``d_x`` [m] held by ``d_owner`` (-1 the
    messenger, else the support whose stitch wire holds them); heights [m] of the contact
    wire at its supports (``z_sup``), dropper bottoms (``z_bot``) and steady arms
    (``z_arm`` at ``arms``), of the messenger at its supports (``z_mw_sup``) and the dropper
    tops (``z_top``); the stitch wires ``{support: (ends x, heights of the droppers on
    it, which droppers)}`` and their ends' heights."""

    d_x: np.ndarray
    d_owner: np.ndarray
    z_sup: np.ndarray
    z_bot: np.ndarray
    arms: np.ndarray
    z_arm: np.ndarray
    z_mw_sup: np.ndarray
    z_top: np.ndarray
    stitch_shapes: dict
    z_stitch_ends: dict


def _section_rows(design: LineDesign, lib: Library, sec: _Section) -> tuple[list, list, list]:
    """The wire, point and dropper rows of one tension section."""
    xs = design.support_x
    d_x, d_owner = _section_droppers(design, xs, sec)
    z_sup, z_bot, arms, z_arm, f_dropper = _contact_wire_heights(design, lib, xs, sec, d_x)
    z_mw_sup = z_sup + design.system_height
    z_top, stitch_shapes, z_stitch_ends = _messenger_heights(
        design, lib, xs, sec, d_x, d_owner, z_bot, f_dropper, z_mw_sup)
    _check_hung(design, sec.name, d_x, _lift(design, xs, sec, d_x) > 0, f_dropper,
                z_top - z_bot, np.concatenate([z_arm, z_top]))
    h = _Heights(d_x, d_owner, z_sup, z_bot, arms, z_arm, z_mw_sup, z_top, stitch_shapes,
                 z_stitch_ends)
    cw_name, mw_name = f"{sec.name}.CW", f"{sec.name}.MW"
    wires = [WireRow(cw_name, sec.name, "contact_wire", design.contact_wire,
                     design.contact_wire_tension),
             WireRow(mw_name, sec.name, "messenger_wire", design.messenger_wire,
                     design.messenger_tension)]
    names = [f"{sec.name}.D{k + 1:03d}" for k in range(len(d_x))]
    y_sup = _support_stagger(design, sec)
    points = (_sorted_points(cw_name, _contact_wire_points(design, xs, sec, h, names),
                             lambda x: np.interp(x, xs[sec.a:sec.b + 1], y_sup))
              + _sorted_points(mw_name, _messenger_points(design, xs, sec, h, names)))
    for i in stitch_shapes:  # in support order
        wires.append(WireRow(f"{sec.name}.Y{i}", sec.name, "stitch_wire",
                             design.stitch.conductor, design.stitch.tension))
        points += _stitch_points(sec, h, names, i, mw_name)
    return wires, points, _dropper_rows(design, sec, names)


def _lift(design: LineDesign, xs: np.ndarray, sec: _Section, x) -> np.ndarray:
    """The rise [m] of the section's wires at ``x`` [m] in its overlaps: from the middle
    of an overlap along a parabola to ``overlap_lift`` at the anchor at its end."""
    x = np.asarray(x, dtype=float)
    out = np.zeros(x.shape)
    if sec.starts_in_overlap:
        xc = (xs[sec.a] + xs[sec.prev_end]) / 2
        out += np.clip((xc - x) / (xc - xs[sec.a]), 0, 1) ** 2 * design.overlap_lift
    if sec.ends_in_overlap:
        xc = (xs[sec.next_start] + xs[sec.b]) / 2
        out += np.clip((x - xc) / (xs[sec.b] - xc), 0, 1) ** 2 * design.overlap_lift
    return out


def _support_stagger(design: LineDesign, sec: _Section) -> np.ndarray:
    """The contact wire's lateral position [m] at the section's supports: the stagger,
    alternating, shifted by half the overlap offset (sections alternating) in overlaps."""
    a, b = sec.a, sec.b
    three_d = design.stagger > 0
    sup_y = np.array([(design.stagger * (1 if i % 2 == 0 else -1) if three_d else 0.0)
                      for i in range(a, b + 1)])
    if three_d:
        in_overlap = np.zeros(b - a + 1, bool)
        if sec.starts_in_overlap:
            in_overlap[: sec.prev_end - a + 1] = True
        if sec.ends_in_overlap:
            in_overlap[sec.next_start - a:] = True
        sup_y = sup_y + in_overlap * design.overlap_offset / 2 * (1 if sec.index % 2 else -1)
    return sup_y


def _section_droppers(design: LineDesign, xs: np.ndarray,
                      sec: _Section) -> tuple[np.ndarray, np.ndarray]:
    """Dropper positions [m] of the section and their owner: -1 the messenger, else the
    support whose stitch wire holds them (within half its length of that support)."""
    a, b = sec.a, sec.b
    d_x, d_owner = [], []
    for i in range(a, b):
        for off in design.dropper_offsets(xs[i + 1] - xs[i]):
            x = xs[i] + off
            owner = -1
            if design.stitch:
                half = design.stitch.length / 2
                if off < half and a < i:
                    owner = i
                elif xs[i + 1] - x < half and i + 1 < b:
                    owner = i + 1
            d_x.append(x)
            d_owner.append(owner)
    return np.array(d_x), np.array(d_owner)


def _contact_wire_heights(design: LineDesign, lib: Library, xs: np.ndarray, sec: _Section,
                          d_x: np.ndarray) -> tuple:
    """The contact wire: its heights [m] at the supports and dropper bottoms (nominal
    profile plus overlap lift, less the presag), the steady arms' x and heights (a string
    held at its ends and droppers) and the droppers' forces [N] (with their bottom clamp)."""
    g = STANDARD_GRAVITY
    a, b = sec.a, sec.b
    cw = lib.conductors[design.contact_wire]
    m_bot = lib.components[design.dropper_bottom_clamp].mass
    m_arm = lib.components[design.steady_arm].mass
    sup = np.arange(a, b + 1)
    z_sup = _height(design, xs[sup]) + _lift(design, xs, sec, xs[sup])
    d_span = np.searchsorted(xs, d_x) - 1
    z_bot = _height(design, d_x) + _lift(design, xs, sec, d_x)
    if design.presag:
        for i in range(a, b):
            sel = d_span == i
            xd = d_x[sel]
            u = (xd - xd.min()) / max(xd.max() - xd.min(), 1e-12)
            z_bot[sel] -= design.presag * 4 * u * (1 - u)
    # held at its ends and droppers, free at the steady arms
    arms = xs[a + 1:b]
    x_held = np.concatenate([[xs[a]], d_x, [xs[b]]])
    z_held = np.concatenate([[z_sup[0]], z_bot, [z_sup[-1]]])
    z_arm, cw_load = _string(x_held, z_held, arms, np.full(len(arms), m_arm * g),
                             cw.mass_per_length * g, design.contact_wire_tension)
    return z_sup, z_bot, arms, z_arm, cw_load[1:-1] + m_bot * g


def _messenger_tension(design: LineDesign, xs: np.ndarray, stitch_sup: list[int], x):
    """The messenger's tension [N] at ``x`` [m]: between the clamps of a pretensioned
    stitch wire (which pulls them together) its tension less the stitch wire's."""
    tension = np.full(np.shape(x), design.messenger_tension)
    for i in stitch_sup:
        tension[np.abs(x - xs[i]) < design.stitch.length / 2] -= design.stitch.tension
    return tension


def _messenger_heights(design: LineDesign, lib: Library, xs: np.ndarray, sec: _Section,
                       d_x, d_owner, z_bot, f_dropper, z_mw_sup) -> tuple:
    """Heights [m] of the dropper tops and the stitch wires (shapes and end heights): a
    fixed point of at most six passes, as the droppers' weight depends on their length."""
    stitch_sup = list(range(sec.a + 1, sec.b)) if design.stitch else []
    z_top = z_bot + design.system_height
    z_stitch_ends = {i: (z_mw_sup[i - sec.a], z_mw_sup[i - sec.a]) for i in stitch_sup}
    stitch_shapes: dict = {}
    tension = partial(_messenger_tension, design, xs, stitch_sup)
    for _ in range(6):
        new_top, stitch_shapes, z_stitch_ends = _messenger_pass(
            design, lib, xs, sec, d_x, d_owner, z_bot, z_top, f_dropper, z_mw_sup,
            z_stitch_ends, tension)
        done = np.max(np.abs(new_top - z_top)) < 1e-7
        z_top = new_top
        if done:
            break
    return z_top, stitch_shapes, z_stitch_ends


def _messenger_pass(design: LineDesign, lib: Library, xs, sec: _Section, d_x, d_owner, z_bot,
                    z_top, f_dropper, z_mw_sup, z_stitch_ends, tension) -> tuple:
    """One pass: the droppers' loads on the dropper tops from their current lengths, each
    stitch wire a string between its ends, the messenger a string between its supports
    loaded by its droppers and stitch ends; the new top heights, stitch shapes and ends."""
    g = STANDARD_GRAVITY
    dr = lib.conductors[design.dropper_conductor]
    m_top = lib.components[design.dropper_top_clamp].mass
    top_load = f_dropper + dr.mass_per_length * g * (z_top - z_bot) + m_top * g
    mw_free_x, mw_free_p = list(d_x[d_owner < 0]), list(top_load[d_owner < 0])
    stitch_shapes = {}
    for i in z_stitch_ends:
        st = design.stitch
        ends = np.array([xs[i] - st.length / 2, xs[i] + st.length / 2])
        on = d_owner == i
        zs, st_load = _string(ends, z_stitch_ends[i], d_x[on], top_load[on],
                              lib.conductors[st.conductor].mass_per_length * g, st.tension)
        stitch_shapes[i] = (ends, zs, on)
        mw_free_x += list(ends)
        mw_free_p += list(st_load)
    order = np.argsort(mw_free_x)
    fx, fp = np.array(mw_free_x)[order], np.array(mw_free_p)[order]
    mw = lib.conductors[design.messenger_wire]
    z_free, _ = _string(xs[sec.a:sec.b + 1], z_mw_sup, fx, fp, mw.mass_per_length * g, tension)
    z_of = dict(zip(np.round(fx, 9), z_free, strict=True))
    new_top = z_top.copy()
    for k in np.where(d_owner < 0)[0]:
        new_top[k] = z_of[round(d_x[k], 9)]
    new_ends = {}
    for i, (ends, zs, on) in stitch_shapes.items():
        new_ends[i] = (z_of[round(ends[0], 9)], z_of[round(ends[1], 9)])
        new_top[on] = zs
    return new_top, stitch_shapes, new_ends


def _sorted_points(wire: str, rows: list[tuple], y_at=None) -> list[PointRow]:
    """Point rows of ``wire`` in x order from ``(x, z, role, joint, component)``; ``y_at``:
    the lateral position at x (None: 0)."""
    return [PointRow(wire, float(x), float(y_at(x)) if y_at else 0.0, float(z), role, joint,
                     comp) for x, z, role, joint, comp in sorted(rows, key=lambda r: r[0])]


def _contact_wire_points(design: LineDesign, xs, sec: _Section, h: _Heights,
                         names: list[str]) -> list[tuple]:
    """The contact wire's ends, steady arms and dropper bottoms."""
    rows = [(xs[sec.a], h.z_sup[0], "anchor", "", ""),
            (xs[sec.b], h.z_sup[-1], "tension", "", "")]
    rows += [(x, z, "steady_arm", "", design.steady_arm)
             for x, z in zip(h.arms, h.z_arm, strict=True)]
    return rows + [(x, z, "dropper", f"{n}b", "")
                   for x, z, n in zip(h.d_x, h.z_bot, names, strict=True)]


def _messenger_points(design: LineDesign, xs, sec: _Section, h: _Heights,
                      names: list[str]) -> list[tuple]:
    """The messenger's ends, supports and the tops of the droppers it holds."""
    a, b = sec.a, sec.b
    rows = [(xs[a], h.z_mw_sup[0], "anchor", "", ""), (xs[b], h.z_mw_sup[-1], "tension", "", "")]
    rows += [(xs[i], h.z_mw_sup[i - a], "support", "", design.support) for i in range(a + 1, b)]
    return rows + [(h.d_x[k], h.z_top[k], "dropper", f"{names[k]}t", "")
                   for k in np.where(h.d_owner < 0)[0]]


def _stitch_points(sec: _Section, h: _Heights, names: list[str], i: int,
                   mw_name: str) -> list[PointRow]:
    """The stitch wire at support ``i``: its ends and dropper tops, then its ends on the
    messenger (their clamps)."""
    ends, _, on = h.stitch_shapes[i]
    st_name = f"{sec.name}.Y{i}"
    ze = h.z_stitch_ends[i]
    rows = [(ends[0], ze[0], "stitch_end", f"{st_name}a", ""),
            (ends[1], ze[1], "stitch_end", f"{st_name}b", "")]
    rows += [(h.d_x[k], h.z_top[k], "dropper", f"{names[k]}t", "") for k in np.where(on)[0]]
    return _sorted_points(st_name, rows) + [
        PointRow(mw_name, float(x), 0.0, float(z), "stitch_end", joint, "clamp-stitch")
        for x, z, joint in ((ends[0], ze[0], f"{st_name}a"), (ends[1], ze[1], f"{st_name}b"))]


def _dropper_rows(design: LineDesign, sec: _Section, names: list[str]) -> list[DropperRow]:
    """One dropper row per dropper (clamps named only where not the default)."""
    top = "" if design.dropper_top_clamp == "clamp-dropper-mw" else design.dropper_top_clamp
    bottom = ("" if design.dropper_bottom_clamp == "clamp-dropper-cw"
              else design.dropper_bottom_clamp)
    return [DropperRow(n, f"{n}t", f"{n}b", design.dropper_conductor, sec.name,
                       design.dropper_stiffness, top, bottom) for n in names]


def parse_spans(text: str, max_spans: int = DesignLimits.max_spans) -> tuple[float, ...]:
    """Span list from text like ``60x10`` or ``63,65x3,45`` [m]; more than ``max_spans``
    spans are refused before the list is made.

    >>> parse_spans("60x2,45")
    (60.0, 60.0, 45.0)
    """
    parts: list[tuple[float, int]] = []
    for part in str(text).replace(" ", "").split(","):
        if not part:
            continue
        length, _, count = part.partition("x")
        try:
            value, n = float(length), int(count) if count else 1
        except ValueError:
            raise InputError(Problem(f"'{part}' is not a span (expected LENGTH or LENGTHxCOUNT)",
                                     field="spans")) from None
        if not (finite(value) and value > 0) or n < 1:
            raise InputError(Problem(f"'{part}': spans must be positive and finite",
                                     field="spans"))
        parts.append((value, n))
    total = sum(n for _, n in parts)
    if not total:
        raise InputError(Problem("no spans given", field="spans"))
    if total > max_spans:
        raise InputError(Problem(f"{total} spans: expected at most {max_spans} (max_spans)",
                                 field="spans"))
    return tuple(value for value, n in parts for _ in range(n))
