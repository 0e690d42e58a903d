"""Nastran deck -> model, with Nastran's semantics and nothing else.

The model read from a deck is what Nastran would solve: every element stress-free at its
grid length plus the deck's thermal strain, ``L0 = L (1 + A (T - T0))`` with ``A`` the
MAT1 expansion coefficient, ``T`` the element's temperature in the TEMPERATURE(LOAD) set
(TEMPRB, else the mean of its grids' TEMP or TEMPD) and ``T0`` that of the
TEMPERATURE(INITIAL) set (MAT1 TREF where the deck has none, QRG TEMPERATURE remarks 6-7).
Only the analysis the case control selects is read: its LOAD (LOAD combinations with
their scale factors), its temperature sets and its SPC set (SPCADD expanded). A rod's
stiffness is Nastran's ``E A / L``.

Comments carry names, never physics: wires, stitch wires and tension sections come from
connectivity (:mod:`catenary_io.deck_topology`), roles from topology, and a wire's
tension from equilibrium: the FORCE at its free end (the balance weight's pull, whose
reaction the wire carries), or, for a wire without an end force (a stitch wire, a wire
fixed at both ends), the axial force its pre-strain gives at the grid geometry,
``EA (L / L0 - 1)``. Our writer's ``$ catenary-wire`` and MAT1 comments only name
wires and conductors. A FORCE on a grid held by a grounded spring along it is that
spring's preload (a spring offset ``F / k``: the same constant force).

Supported cards: GRID, CBEAM/CBAR/CROD, PBEAM/PBEAML/PBAR/PBARL/PROD, MAT1 (+ MATS1
NLELAST / TABLES1 on rods), CONM2, SPC/SPC1/SPCADD, FORCE, GRAV, LOAD, TEMP/TEMPD/TEMPRB,
NLPARM, EIGRL, PARAM, CELAS1/PELAS and INCLUDE. Other cards are reported (name, count,
first line), never dropped silently. A restart deck (FMS RESTART) is read as Nastran
does: the model of the cold start it restarts from (its ASSIGNed MASTER's deck beside
it) with the restart's own EIGRL.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import re
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io import deck_topology
from catenary_io.bdf import SEED_NLPARM, DeckSettings, _quiet_log
from catenary_io.errors import FormatError, InputError, ModelError, Problem
from catenary_io.library import Conductor
from catenary_io.model import (
    Constraints,
    Elements,
    Forces,
    Model,
    Nodes,
    PointMasses,
    Springs,
    Wire,
)

log = logging.getLogger(__name__)
SUPPORTED = {"GRID", "CBEAM", "CBAR", "CROD", "PBEAM", "PBEAML", "PBAR", "PBARL", "PROD",
             "MAT1", "MATS1", "TABLES1", "CONM2", "SPC", "SPC1", "SPCADD", "FORCE", "GRAV",
             "LOAD", "TEMP", "TEMPD", "TEMPRB", "NLPARM", "EIGRL", "PARAM", "CELAS1", "PELAS",
             "INCLUDE", "ENDDATA"}
LINE = ("CBEAM", "CBAR", "CROD")
NONLINEAR_SOLS = {106, 129, 400, 600, 601}
_CARD = re.compile(r"^([A-Za-z][A-Za-z0-9]*)\*?[ ,\t]")


@dataclass
class DeckModel:
    """A model read from a deck, with the deck's analysis settings and card report.

    ``notes``: what the reader found worth saying (drift warnings, linear rods, ...);
    ``restart_of``: the cold-start deck a restart deck's model comes from."""

    model: Model
    settings: DeckSettings
    unsupported: dict[str, tuple[int, str, int]]
    sol: int | None = None
    notes: list[str] = field(default_factory=list)
    restart_of: Path | None = None


@dataclass
class DeckIndex:
    """Where each card of a deck (and its INCLUDEs) starts, to name the line of a problem.

    ``cards``: bulk card name -> [count, first file, first line]; ``starts``: card name ->
    [(file, line), ...] of each such card; ``text``: file -> its lines (the fields are
    read from them only to place a problem); ``case``: case control and executive
    lines [(file, line, text)]; ``bulk``: (file, line) of BEGIN BULK; ``end``: (file,
    last line) of the deck."""

    cards: dict = field(default_factory=dict)
    starts: dict = field(default_factory=dict)
    text: dict = field(default_factory=dict)  # file -> its lines
    case: list = field(default_factory=list)
    bulk: tuple | None = None
    end: tuple = ("", 0)

    def where(self, card: str, ident=None, nth: int = 0, second=None
              ) -> tuple[str | None, int | None]:
        """(file, line) of card ``card`` with first field ``ident`` (and second field
        ``second``; its ``nth`` occurrence, the last when there are fewer), else of the
        first ``card``."""
        places = self.starts.get(card.upper(), [])
        if ident is not None:
            def fields(place):
                return [_field_key(f) for f in _fields(self.text[place[0]][place[1] - 1])]

            hits = [p for p in places if fields(p)[0] == _field_key(ident)]
            if second is not None:
                hits = [p for p in hits if fields(p)[1] == _field_key(second)] or hits
            if not hits and str(ident).strip():  # the id as written, mangled or not
                hits = [p for p in places if str(ident).strip() in self.text[p[0]][p[1] - 1]]
            if hits:
                return hits[min(nth, len(hits) - 1)]
        return places[0] if places else (None, None)

    def case_line(self, pattern: str) -> tuple[str | None, int | None]:
        """(file, line) of the first executive/case control line matching ``pattern``."""
        rx = re.compile(pattern, re.IGNORECASE)
        for file, number, text in self.case:
            if rx.match(text):
                return file, number
        return None, None

    def case_problem(self, message: str, key: str) -> Problem:
        """A problem at the case control line selecting ``key`` (LOAD, SPC, TEMP...)."""
        file, line = self.case_line(rf"{key}\w*\s*(\(|=)")
        return Problem(message, file or self.end[0], line, field=key)

    def problem(self, message: str, card: str, ident=None, *, field: str | None = None,
                entity: str | None = None, nth: int = 0, second=None) -> Problem:
        file, line = self.where(card, ident, nth, second)
        return Problem(message, file or self.end[0], line, field=field or card, entity=entity)

    def add(self, other: DeckIndex) -> None:
        for k, v in other.cards.items():
            if k in self.cards:
                self.cards[k][0] += v[0]
            else:
                self.cards[k] = list(v)
        for k, v in other.starts.items():
            self.starts.setdefault(k, []).extend(v)
        self.text.update(other.text)


def _field_key(value) -> str:
    text = str(value).strip().upper()
    try:
        return str(int(text))
    except ValueError:
        return text


def _fields(line: str) -> tuple[str, str]:
    """The card's first two fields as written (small, large or free field)."""
    if "," in line[:9]:
        parts = line.split(",") + ["", ""]
        return parts[1], parts[2]
    if line[:8].rstrip().endswith("*"):
        return line[8:24], line[24:40]
    return line[8:16], line[16:24]


def _decoded(path: Path, raw: bytes) -> str:
    """The deck as text; bytes that are not UTF-8 (pyNastran's encoding) are refused at
    their line."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        column = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise InputError(Problem(f"byte 0x{raw[exc.start]:02x} at column {column} is not "
                                 "UTF-8 text (a deck is ASCII text)", str(path), line)) from None


def index_deck(path: Path, seen: set | None = None, included_at: tuple | None = None
               ) -> DeckIndex:
    """Every card's start line, following INCLUDE (see :class:`DeckIndex`)."""
    seen = seen if seen is not None else set()
    out = DeckIndex()
    if path.resolve() in seen:
        return out
    seen.add(path.resolve())
    try:
        raw = path.read_bytes()
    except OSError as exc:
        file, line = included_at or (str(path), None)
        what = "INCLUDE file" if included_at else "file"
        raise InputError(Problem(f"{what} {path} cannot be read ({exc.strerror or exc})",
                                 file, line, field="INCLUDE" if included_at else None)
                         ) from None
    text = _decoded(path, raw)
    lines = text.splitlines()
    out.end = (str(path), len(lines))
    out.text[str(path)] = lines
    bulk = "BEGIN BULK" not in text.upper()
    for number, raw_line in enumerate(lines, start=1):
        line = raw_line.rstrip()
        upper = line.upper()
        if not bulk:
            if upper.strip().startswith("BEGIN") and "BULK" in upper:
                bulk = True
                out.bulk = (str(path), number)
            elif line.strip() and not line.lstrip().startswith("$"):
                out.case.append((str(path), number, line.strip()))
            continue
        if not line or line.startswith("$") or line[0] in " +*,":
            continue
        m = _CARD.match(line + " ")
        if not m:
            continue
        name = m.group(1).upper()
        if name == "INCLUDE":
            inc = line[len(m.group(0)) - 1:].strip().strip("'\"")
            if not inc:
                raise InputError(Problem("INCLUDE names no file", str(path), number,
                                         field="INCLUDE"))
            out.add(index_deck(path.parent / inc, seen, (str(path), number)))
        entry = out.cards.setdefault(name, [0, str(path), number])
        entry[0] += 1
        out.starts.setdefault(name, []).append((str(path), number))
    return out


def scan_cards(path: Path) -> dict[str, tuple[int, str, int]]:
    """Bulk cards by name: (count, first file, first line); follows INCLUDE."""
    return {k: tuple(v) for k, v in index_deck(path).cards.items()}


def read_deck(path: str | Path, strict: bool = False) -> DeckModel:
    """Read a Nastran deck into a :class:`Model` (see the module docstring).

    Unsupported cards are listed in ``unsupported`` (name -> count, file, first line) and
    logged; with ``strict`` they are an error. Malformed cards, numbers that are not
    finite, values outside their physical range (E, areas, densities, lengths) and
    selections of sets the deck lacks raise :class:`InputError` naming file, line and
    card.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(Problem("file not found", str(path)))
    ix = index_deck(path)
    if not ix.cards:
        where = (f"after BEGIN BULK (line {ix.bulk[1]})" if ix.bulk else
                 "and no BEGIN BULK")
        raise FormatError(Problem(f"no bulk data card {where} up to the end of the file (not "
                                  "a Nastran deck, or cut short?)", str(path), ix.end[1]))
    unsupported = {k: tuple(v) for k, v in ix.cards.items() if k not in SUPPORTED}
    if unsupported:
        msg = "; ".join(f"{k} x{v[0]} (first at {v[1]}:{v[2]})" for k, v in
                        sorted(unsupported.items()))
        if strict:
            name, (count, file, line) = sorted(unsupported.items())[0]
            raise InputError(Problem(f"unsupported card {name} ({count} of them): {msg}", file,
                                     line, field=name))
        log.warning("unsupported cards ignored: %s", msg)
    bdf = _parse(path, ix)
    _check_finite(bdf, ix)
    settings = _settings(bdf, ix)
    cold = _restart_source(bdf, path, ix)
    if cold is not None:
        base = read_deck(cold, strict)
        return DeckModel(base.model, settings, unsupported, bdf.sol, base.notes, cold)
    notes: list[str] = []
    model = _to_model(bdf, path, ix, notes)
    for note in notes:
        log.warning("%s: %s", path.name, note)
    return DeckModel(model, settings, unsupported, bdf.sol, notes)


def _parse(path: Path, ix: DeckIndex):
    from pyNastran.bdf.bdf import BDF

    bdf = BDF(debug=False, log=_quiet_log())
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pyNastran prints and warns on bad cards
            bdf.read_bdf(str(path), xref=False, punch=ix.bulk is None, validate=True)
    except Exception as exc:  # pyNastran raises many kinds on malformed cards
        raise InputError(_locate(ix, exc, printed.getvalue())) from None
    return bdf


def _restart_source(bdf, path: Path, ix: DeckIndex) -> Path | None:
    """The cold-start deck of a restart deck (FMS RESTART + ASSIGN of its MASTER)."""
    lines = [ln.strip() for ln in list(getattr(bdf, "system_command_lines", []))
             + list(bdf.executive_control_lines) if not ln.strip().startswith("$")]
    restart = next((ln for ln in lines if ln.upper().startswith("RESTART")), None)
    if restart is None:
        return None
    m = re.search(r"LOGI\w*\s*=\s*(\w+)", restart, re.IGNORECASE)
    logical = (m.group(1) if m else "MASTER").upper()
    master = None
    for ln in lines:
        a = re.match(r"ASSI\w*\s+(\w+)\s*=\s*'([^']+)'", ln, re.IGNORECASE)
        if a and a.group(1).upper() == logical:
            master = a.group(2)
    file, line = ix.case_line(r"RESTART")
    if master is None:
        raise InputError(Problem(f"restart deck: no ASSIGN of the database '{logical}' it "
                                 "restarts from", file or str(path), line, field="RESTART"))
    stem = Path(master).name.rsplit(".", 1)[0]
    for suffix in (".bdf", ".dat", ".nas", ".BDF", ".DAT"):
        for cand in (path.parent / (stem + suffix), path.parent / (stem.lower() + suffix)):
            if cand.is_file() and cand.resolve() != path.resolve():
                return cand
    file, line = ix.case_line(r"ASSI\w*\s+" + re.escape(logical))
    raise InputError(Problem(f"restart deck: Nastran takes the model from the database "
                             f"'{master}'; its cold-start deck ({stem}.bdf) is not beside it",
                             file or str(path), line, field="ASSIGN"))


_PRINTED_CARD = re.compile(r"^([A-Z][A-Z0-9]*)\*?[ ,]+([-+]?\d+)", re.MULTILINE)


def _locate(ix: DeckIndex, exc: Exception, printed: str = "") -> Problem:
    """Name the line (and card and field) of a pyNastran parse error (see
    :func:`_failed_at`)."""
    text = str(exc)
    first = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
    message = f"malformed deck ({type(exc).__name__}: {first[:160]})"
    if type(exc).__name__ == "MissingDeckSections":  # where its sections should have ended
        missing = text.split("missing:", 1)[-1]
        what = ("no CEND: the executive control runs on to here" if "Case Control" in missing
                else "no BEGIN BULK that pyNastran reads (the bulk data starts nowhere)")
        file, line = ix.bulk or ix.end
        return Problem(f"malformed deck: {what}", file, line)
    file, line, card = _failed_at(ix, exc, text, printed)
    number = re.search(r"\(field #(\d+)\)", text)
    field_name = f"{card} field {number.group(1)}" if card and number else card
    return Problem(message, file or ix.end[0], line, field=field_name)


def _failed_at(ix: DeckIndex, exc: Exception, text: str, printed: str):
    """(file, line, card) of what pyNastran failed on, from the most to the least
    precise: a duplicate it prints (the old card, then the new one), the card it was
    adding or validating (in the traceback), the card it quotes (``card=['GRID', '7',
    ...]``, ``problem adding [...]``), the lines of the card it was reading or the case
    control line it was on (in the traceback, or quoted), a card it names."""
    cards = [c for c in _PRINTED_CARD.findall(text) if c[0] in ix.cards]
    if len(cards) > 1:
        return (*ix.where(cards[-1][0], cards[-1][1], len(cards) - 1), cards[-1][0])
    shown = r"\[\s*'([A-Za-z][A-Za-z0-9]*)\*?'\s*,\s*'?\s*([^',\]]*)"
    m = re.search("card=" + shown, text) or re.search("problem adding " + shown, printed)
    found = _failing_card(exc) or ((m.group(1).upper(), m.group(2)) if m else None) or \
        (cards[0] if cards else None)
    if found and ix.where(*found)[1] is not None:
        return (*ix.where(*found), found[0])
    raw = _local_in_traceback(exc, "card_lines", list)
    raw = raw[0] if raw and isinstance(raw[0], str) else None
    hit = next(((f, n + 1) for f, lines in ix.text.items() for n, ln in enumerate(lines)
                if raw and ln.rstrip() == raw.rstrip()), None)
    if hit:
        return (*hit, None)
    parsing = _local_in_traceback(exc, "line", str, "case_control_deck.py")
    parsing = parsing.split("$")[0].strip() if parsing else None
    quoted = [c for c in ix.case if c[2].upper() in text.upper()
              or (parsing and c[2].upper() == parsing.upper())]
    if quoted:  # the last of a repeated line: the repetition is the problem
        file, line, _ = quoted[-1] if parsing else max(quoted, key=lambda c: len(c[2]))
        return file, line, None
    named = [w for w in re.findall(r"\b([A-Z][A-Z0-9]{2,})\b", text) if w in ix.cards]
    return (*ix.where(named[0]), named[0]) if named else (None, None, None)


def _local_in_traceback(exc: Exception, name: str, kind: type, in_file: str = ""):
    """The deepest value of local ``name`` (of type ``kind``) in the traceback of ``exc``
    (in frames of a file ending with ``in_file``)."""
    tb, found = exc.__traceback__, None
    while tb is not None:
        value = tb.tb_frame.f_locals.get(name)
        if isinstance(value, kind) and tb.tb_frame.f_code.co_filename.endswith(in_file):
            found = value
        tb = tb.tb_next
    return found


_IDS = ("eid", "nid", "pid", "mid", "sid", "nlparm_id", "lid", "conid", "tid")


def _failing_card(exc: Exception) -> tuple[str, str] | None:
    """(name, first field) of the card pyNastran was adding or validating when it raised
    (its ``card_obj``, or the card object whose method raised, in the traceback)."""
    tb, found = exc.__traceback__, None
    while tb is not None:
        local = tb.tb_frame.f_locals
        obj, card = local.get("card_obj"), local.get("self")
        if obj is not None and hasattr(obj, "field"):
            try:
                found = (str(obj.field(0)), str(obj.field(1)))
            except Exception:  # a card too short to have an id
                found = (str(obj.field(0)), None)
        elif isinstance(getattr(card, "type", None), str) and \
                any(isinstance(getattr(card, k, None), int) for k in _IDS):
            found = (card.type, str(next(getattr(card, k) for k in _IDS
                                         if isinstance(getattr(card, k, None), int))))
        tb = tb.tb_next
    if found is None:
        return None
    name = re.match(r"\s*([A-Za-z][A-Za-z0-9]*)", found[0])
    return (name.group(1).upper(), found[1]) if name else None


def _check_finite(bdf, ix: DeckIndex) -> None:
    """Every number pyNastran read must be finite: it reads 'inf', 'nan' and 1.E+400 as
    floats, which Nastran does not."""
    problems = []
    for card in _all_cards(bdf):
        try:
            fields = card.raw_fields()
        except Exception:  # a card pyNastran cannot print back: not ours to judge
            continue
        for k, value in enumerate(fields):
            if isinstance(value, float) and not math.isfinite(value):
                problems.append(ix.problem(f"{value} is not a finite number", card.type,
                                           fields[1] if len(fields) > 1 else None,
                                           field=f"{card.type} field {k + 1}"))
                break
        if len(problems) >= 5:
            break
    if problems:
        raise InputError(problems)


def _all_cards(bdf):
    for group in (bdf.nodes, bdf.elements, bdf.properties, bdf.materials, bdf.masses,
                  bdf.tempds, bdf.nlparms, bdf.methods, bdf.params,
                  getattr(bdf, "MATS1", {}), getattr(bdf, "tables", {})):
        yield from group.values()
    for group in (bdf.loads, bdf.load_combinations, bdf.spcs, bdf.spcadds):
        for cards in group.values():
            yield from cards


# ------------------------------------------------------------------ analysis selection
@dataclass
class _Analysis:
    load: int | None
    temp_load: int | None
    temp_init: int | None
    spc: int | None
    nonlinear: bool
    has_case_control: bool
    ix: DeckIndex


def _analysis(bdf, ix: DeckIndex, notes: list[str]) -> _Analysis:
    """The static subcase's selections (the first subcase with a LOAD)."""
    cc = bdf.case_control_deck
    nonlinear = (bdf.sol or 0) in NONLINEAR_SOLS
    if cc is None or not cc.subcases:
        notes.append("no case control: every load set is applied and no temperature set "
                     "(no thermal strain)")
        return _Analysis(None, None, None, None, nonlinear, False, ix)
    subs = [cc.subcases[k] for k in sorted(cc.subcases) if k > 0] or [cc.subcases[0]]
    chosen = next((s for s in subs if "LOAD" in s.params), subs[0])

    def value(key):  # pyNastran's own names (TEMP(INIT) -> TEMPERATURE(INITIAL), ...)
        if key not in chosen.params:
            return None
        raw = chosen.params[key][0]
        try:
            return int(raw)
        except (TypeError, ValueError, OverflowError):
            raise InputError(ix.case_problem(f"{key} = {raw} is not a set id (an integer)",
                                             key.split("(")[0])) from None

    temp_load = value("TEMPERATURE(LOAD)")
    if temp_load is None and "TEMPERATURE(BOTH)" in chosen.params:
        temp_load = value("TEMPERATURE(BOTH)")
        if nonlinear:
            notes.append("TEMPERATURE(BOTH) (or a bare TEMPERATURE) in SOL 106 is a fatal "
                         "error in MSC Nastran (QRG TEMPERATURE remark 7): use TEMPERATURE(LOAD)")
    return _Analysis(value("LOAD"), temp_load, value("TEMPERATURE(INITIAL)"), value("SPC"),
                     nonlinear, True, ix)


def _selected_loads(bdf, an: _Analysis) -> list[tuple[object, float]]:
    """(load card, factor) of the selected LOAD (its combination's scale factors)."""
    if not an.has_case_control:
        return [(ld, 1.0) for loads in bdf.loads.values() for ld in loads]
    if an.load is None:
        return []
    if an.load not in bdf.load_combinations and an.load not in bdf.loads:
        raise InputError(an.ix.case_problem(f"the case control selects LOAD = {an.load}, "
                                            "which is not in the deck", "LOAD"))
    out = []
    if an.load in bdf.load_combinations:
        for combo in bdf.load_combinations[an.load]:
            for si, lid in zip(combo.scale_factors, combo.load_ids, strict=True):
                out += [(ld, float(combo.scale) * float(si)) for ld in bdf.loads.get(int(lid), [])]
    else:
        out += [(ld, 1.0) for ld in bdf.loads.get(an.load, [])]
    return out


def _element_temperatures(bdf, sid: int | None, eids: np.ndarray, grid_ids: np.ndarray,
                          where: str, an: _Analysis) -> np.ndarray | None:
    """Temperature of each element in set ``sid`` (TEMPRB, else the mean of its grids'
    TEMP or the set's TEMPD); None when no set is selected."""
    if sid is None:
        return None
    grid_t: dict[int, float] = {}
    element_t: dict[int, float] = {}
    for ld in bdf.loads.get(sid, []):
        if ld.type == "TEMP":
            grid_t.update({int(n): float(t) for n, t in ld.temperatures.items()})
        elif ld.type == "TEMPRB":
            for e in ld.eids:
                element_t[int(e)] = 0.5 * (float(ld.ta) + float(ld.tb))
    tempd = bdf.tempds.get(sid)
    default = float(tempd.temperature) if tempd is not None else None
    if not grid_t and not element_t and default is None:
        raise InputError(an.ix.case_problem(f"{where} selects temperature set {sid}, which "
                                            "has no TEMP, TEMPD or TEMPRB card", "TEMP"))
    out = np.empty(len(eids))
    for k, (e, (a, b)) in enumerate(zip(eids, grid_ids, strict=True)):
        if int(e) in element_t:
            out[k] = element_t[int(e)]
            continue
        ts = []
        for g in (int(a), int(b)):
            t = grid_t.get(g, default)
            if t is None:
                raise InputError(an.ix.problem(
                    f"grid {g} has no temperature in set {sid} (no TEMP and no TEMPD)",
                    bdf.elements[int(e)].type, int(e), entity=f"element {e}"))
            ts.append(t)
        out[k] = 0.5 * (ts[0] + ts[1])
    return out


# ------------------------------------------------------------------------ the model
def _to_model(bdf, path: Path, ix: DeckIndex, notes: list[str]) -> Model:
    an = _analysis(bdf, ix, notes)
    eids = np.array(sorted(e for e, el in bdf.elements.items() if el.type in LINE), dtype=np.int64)
    if len(eids) == 0:
        raise InputError(Problem("the deck ends here with no GRID on a CBEAM, CBAR or CROD "
                                 "(no line to read)", ix.end[0], ix.end[1], field="GRID"))
    els = [bdf.elements[int(e)] for e in eids]
    grid_ids = np.array([el.nodes[:2] for el in els], dtype=np.int64)
    nids, xyz, pos, L = _grids(bdf, ix, eids, els, grid_ids)
    rod = np.array([el.type == "CROD" for el in els])
    if (bdf.sol or 0) in NONLINEAR_SOLS and any(el.type == "CBAR" for el in els):
        notes.append("CBAR elements are linear in SOL 106 (no large-displacement terms); read "
                     "as tensioned wires, which Nastran would not solve alike")
    props = _properties(bdf, els, ix)
    if (bdf.sol or 0) in NONLINEAR_SOLS:
        nlelast = {int(m) for m, c in getattr(bdf, "MATS1", {}).items()
                   if str(c.Type).upper() == "NLELAST"}
        linear_rods = int(sum(1 for k in np.flatnonzero(rod) if props["mid"][k] not in nlelast))
        if linear_rods:
            log.debug("%s: %d CROD droppers are linear in Nastran (they would carry "
                     "compression); read as tension-only droppers, the same while taut",
                     path.name, linear_rods)
    L0, alpha_known = _unstressed_lengths(bdf, an, eids, els, grid_ids, props, L, notes)
    wires, order, flipped, conductors = _wires(bdf, path, eids, pos, rod, xyz, props, L,
                                               alpha_known=alpha_known)
    el_nodes = grid_ids[order]
    el_nodes[flipped] = el_nodes[flipped][:, ::-1]
    wire_of = np.empty(len(eids), np.int64)  # by position in the model's element order
    for w, rows in enumerate(wires["rows"]):
        wire_of[rows] = w
    forces, springs = _forces_and_springs(bdf, an, wires, nids, xyz, pos, notes)
    constraints = _constraints(bdf, an, nids)
    wire_list = _tensions(wires, forces, xyz, props, L, L0, constraints, nids, notes)
    gravity = _gravity(bdf, an, notes)
    masses = _masses(bdf, ix, nids)
    try:
        return Model(
            name=path.stem, nodes=Nodes(nids, xyz),
            elements=Elements(eids[order], el_nodes, wire_of),
            wires=tuple(wire_list), conductors=conductors, constraints=constraints,
            forces=Forces(forces["node"], np.array(forces["vector"]).reshape(-1, 3),
                          forces["wire"]),
            masses=masses, springs=springs, gravity=gravity,
            meta={"source": str(path), "deck": True}, unstressed_length=L0[order])
    except ModelError as exc:
        first = {name: int(eids[rows[0]]) for name, rows in
                 zip(wires["name"], wires["orig_rows"], strict=True)}
        raise ModelError([_located(bdf, ix, p, first) for p in exc.problems]) from None


def _located(bdf, ix: DeckIndex, problem: Problem, wire_element: dict) -> Problem:
    """A model problem placed at the card of the grid or element it names (a wire's: its
    first element's)."""
    entity = problem.entity or ""
    m = re.match(r"(node|element) (\d+)", entity)
    if entity.startswith("wire ") and entity[5:] in wire_element:
        m = re.match(r"(element) (\d+)", f"element {wire_element[entity[5:]]}")
    card, ident = "GRID", None
    if m and m.group(1) == "element" and int(m.group(2)) in bdf.elements:
        card, ident = bdf.elements[int(m.group(2))].type, m.group(2)
    elif m:
        ident = m.group(2)
    file, line = ix.where(card, ident) if ident else (None, None)
    if line is None:
        file, line = ix.bulk or ix.end
    return Problem(problem.message, file, line, problem.field or card, problem.entity)


def _grids(bdf, ix: DeckIndex, eids, els, grid_ids):
    """The line's grids (sorted ids), their coordinates, each element's two grid
    positions and its length; grids that are missing, in another coordinate system or
    that give an element zero length are refused at their card."""
    nids = np.unique(grid_ids)
    missing = [int(n) for n in nids if int(n) not in bdf.nodes]
    if missing:
        el = els[int(np.flatnonzero((grid_ids == missing[0]).any(axis=1))[0])]
        raise InputError(ix.problem(f"grid {missing[0]} of element {el.eid} is not defined",
                                    el.type, el.eid, entity=f"element {el.eid}"))
    for n in nids:
        g = bdf.nodes[int(n)]
        if int(g.cp or 0) != 0 or int(g.cd or 0) != 0:
            raise InputError(ix.problem(f"grid {int(n)} uses coordinate system CP={g.cp or 0}, "
                                        f"CD={g.cd or 0}; only the basic system is supported",
                                        "GRID", int(n)))
    xyz = np.array([bdf.nodes[int(n)].xyz for n in nids], dtype=float)
    pos = np.searchsorted(nids, grid_ids)
    L = np.linalg.norm(xyz[pos[:, 1]] - xyz[pos[:, 0]], axis=1)
    short = ~(L > 1e-9 * max(float(np.ptp(xyz, axis=0).max()), 1.0))  # NaN: overflowed
    if np.any(short):
        bad = els[int(np.argmax(short))]
        raise InputError(ix.problem(f"has length {L[np.argmax(short)]:.3g} m (both grids at "
                                    "one point, or too far apart)", bad.type, bad.eid,
                                    entity=f"element {bad.eid}"))
    return nids, xyz, pos, L


def _unstressed_lengths(bdf, an, eids, els, grid_ids, props, L, notes):
    """``L0 = L (1 + alpha (T - T0))`` from the selected temperature sets, T0 from
    TEMPERATURE(INITIAL), else MAT1 TREF; and whether alpha is a conductor's expansion
    coefficient (no temperature load: it is not a pre-strain)."""
    T = _element_temperatures(bdf, an.temp_load, eids, grid_ids, "TEMPERATURE(LOAD)", an)
    T0 = _element_temperatures(bdf, an.temp_init, eids, grid_ids, "TEMPERATURE(INITIAL)", an)
    if T is not None and T0 is None:
        if an.nonlinear:
            notes.append("no TEMPERATURE(INITIAL) in a nonlinear run: the MAT1 TREF is taken "
                         "as the stress-free temperature")
        T0 = props["tref"]
    with np.errstate(over="ignore", invalid="ignore"):
        strain = props["alpha"] * (T - T0) if T is not None else np.zeros(len(eids))
        L0 = L * (1.0 + strain)
    bad = ~(L0 > 0) | ~np.isfinite(L0)
    if np.any(bad):
        el = els[int(np.argmax(bad))]
        raise InputError(an.ix.problem(f"a thermal strain of {strain[np.argmax(bad)]:.3g}: "
                                       "the unstressed length must be positive and finite",
                                       el.type, el.eid, entity=f"element {el.eid}"))
    return L0, T is None


def _masses(bdf, ix: DeckIndex, nids) -> PointMasses:
    """The CONM2 point masses, each on a line grid, finite and not negative."""
    conm2 = [m for m in bdf.masses.values() if m.type == "CONM2"]
    on_line = set(nids.tolist())
    for m in conm2:
        if m.nid not in on_line:
            raise InputError(ix.problem(f"CONM2 {m.eid} is on grid {m.nid}, which is on no "
                                        "CBEAM, CBAR or CROD", "CONM2", m.eid))
        if not float(m.mass) >= 0:
            raise InputError(ix.problem(f"CONM2 {m.eid}: mass {m.mass} kg must not be negative",
                                        "CONM2", m.eid, field="CONM2 M"))
    return PointMasses([m.nid for m in conm2], [m.mass for m in conm2],
                       ["conm2"] * len(conm2), [f"CONM2@{m.nid}" for m in conm2])


def _properties(bdf, els, ix: DeckIndex) -> dict:
    """Per element: E, A, I, mass per length, alpha, TREF, MAT1 id, property id."""
    n = len(els)
    out = {k: np.zeros(n) for k in ("E", "A", "I", "mu", "alpha", "tref")}
    out["mid"] = np.zeros(n, np.int64)
    out["pid"] = np.zeros(n, np.int64)
    cache: dict[int, tuple] = {}
    for k, el in enumerate(els):
        pid = int(el.pid)
        if pid not in cache:
            cache[pid] = _property(bdf, el, pid, ix)
        for key, v in zip(("E", "A", "I", "mu", "alpha", "tref"), cache[pid][:6], strict=True):
            out[key][k] = v
        out["mid"][k], out["pid"][k] = cache[pid][6], pid
    return out


def _property(bdf, el, pid: int, ix: DeckIndex) -> tuple:
    """(E, A, I, mass per length, alpha, TREF, MAT1 id) of property ``pid``, each in its
    physical range (E, A and the mass per length positive, I and the density not
    negative, E A finite), or refused at its card and field."""
    prop = bdf.properties.get(pid)
    if prop is None or prop.type not in ("PBEAM", "PBEAML", "PBAR", "PBARL", "PROD"):
        raise InputError(ix.problem(f"element {el.eid} uses property {pid}, which is not a "
                                    "PBEAM, PBEAML, PBAR, PBARL or PROD", el.type, el.eid))
    mat = bdf.materials.get(int(prop.mid))
    if mat is None or mat.type != "MAT1":
        raise InputError(ix.problem(f"property {pid} uses material {prop.mid}, which is not a "
                                    "MAT1", prop.type, pid))
    with np.errstate(all="ignore"):
        area = float(prop.Area())
        inertia = float(prop.I11()) if hasattr(prop, "I11") else 0.0
        nsm = float(prop.Nsm()) if hasattr(prop, "Nsm") else 0.0
        E, rho = float(mat.e), float(mat.rho or 0.0)
        mu = rho * area + nsm
    checks = [(E > 0 and E * area < math.inf, "MAT1", mat.mid, "E",
               f"E = {E:g} Pa must be positive (and E A = {E * area:g} N finite)"),
              (rho >= 0, "MAT1", mat.mid, "RHO", f"density {rho:g} kg/m^3 must not be negative"),
              (0 < area < math.inf, prop.type, pid, "A", f"area {area:g} m^2 must be positive"),
              (0 <= inertia < math.inf, prop.type, pid, "I1",
               f"second moment {inertia:g} m^4 must not be negative"),
              (0 < mu < math.inf, prop.type, pid, "NSM",
               f"mass per length {mu:g} kg/m (RHO A + NSM) must be positive")]
    for ok, card, ident, name, message in checks:
        if not ok:
            raise InputError(ix.problem(f"{card} {ident}: {message}", card, ident,
                                        field=f"{card} {name}"))
    return E, area, inertia, mu, float(mat.a or 0.0), float(mat.tref or 0.0), int(prop.mid)


def _conductor_name(bdf, mid: int) -> str | None:
    comment = getattr(bdf.materials.get(mid), "comment", "") or ""
    m = re.search(r"conductor ([^\s,]+)", comment)
    return m.group(1) if m else None


def _wires(bdf, path, eids, pos, rod, xyz, props, L, alpha_known: bool):
    """Wires by topology: ``{'rows', 'role', 'section', 'name', 'conductor', 'nodes'}``
    per wire, the model's element order (wire by wire, along each chain), the reversed
    elements and the conductors. Where the deck's temperature load sets pre-strains
    (``alpha_known`` False) a MAT1's A carries a strain, not the conductor's expansion
    coefficient, which is then unknown (0)."""
    cond, conductors, cond_name = _conductors(bdf, path, rod, props, alpha_known)
    beams = np.flatnonzero(~rod)
    chains = deck_topology.wire_chains(pos[beams], cond[beams], xyz)
    part = deck_topology.components(pos, len(xyz))
    # sections in order along the track (lowest x first)
    part_x = {int(p): float(xyz[part == p, 0].min()) for p in np.unique(part)}
    sec_rank = {p: k + 1 for k, p in enumerate(sorted(part_x, key=part_x.get))}
    chain_sec = np.array([part[c.nodes[0]] for c in chains])
    roles = deck_topology.roles(chains, pos[rod], xyz[:, 2], chain_sec)
    table = _WireTable(_wire_tags(path), eids, cond, cond_name)
    for p in sorted(sec_rank, key=sec_rank.get):
        mine = [k for k in range(len(chains)) if chain_sec[k] == p]
        mine.sort(key=lambda k: (("contact_wire", "messenger_wire", "stitch_wire")
                                 .index(roles[k]), xyz[chains[k].nodes, 0].min()))
        sec = table.section_name([r for k in mine for r in beams[chains[k].elements]],
                                 f"S{sec_rank[p]}")
        table.add_chains(sec, [chains[k] for k in mine], [roles[k] for k in mine], beams)
        drops = [r for r in np.flatnonzero(rod) if part[pos[r, 0]] == p]
        drops.sort(key=lambda r: xyz[pos[r], 0].mean())
        table.add_droppers(sec, drops, pos, xyz, props, L)
    wires, order = table.wires, np.array(table.order)
    new_pos = np.empty(len(eids), np.int64)
    new_pos[order] = np.arange(len(order))
    wires["orig_rows"] = wires["rows"]
    wires["rows"] = [new_pos[r] for r in wires["rows"]]
    return wires, order, table.flipped[order], conductors


def _conductors(bdf, path, rod, props, alpha_known: bool):
    """The conductors of the deck's elements, by their physical properties alone (the MAT1
    A of a pre-strain group is not one): each element's conductor index ``(m,)``, the
    conductors by name and the name of each index."""
    key = np.stack([np.where(rod, 1.0, 0.0), props["E"], props["A"] * ~rod, props["I"],
                    props["mu"]], axis=1)
    _, cond = np.unique(np.round(key, 12), axis=0, return_inverse=True)
    cond = cond.reshape(-1)
    conductors: dict[str, Conductor] = {}
    cond_name: dict[int, str] = {}
    for c in np.unique(cond):
        rows = np.flatnonzero(cond == c)
        k = rows[0]
        base = _conductor_name(bdf, int(props["mid"][k])) or f"PID{props['pid'][k]}"
        name = base if base not in conductors else f"{base}-{c}"
        alphas = np.unique(props["alpha"][rows])
        kind = "rod" if rod[k] else "beam"
        conductors[name] = Conductor(
            name, kind, "MAT1", float(props["A"][k]), float(props["mu"][k]), float(props["E"][k]),
            float(alphas[0]) if alpha_known and len(alphas) == 1 and alphas[0] >= 0 else 0.0,
            float(props["E"][k] * props["I"][k]),
            f"Nastran {kind} property {props['pid'][k]} / MAT1 {props['mid'][k]} of {path.name}")
        cond_name[int(c)] = name
    return cond, conductors, cond_name


class _WireTable:
    """The wires :func:`_wires` finds, named by the deck's wire tags (the most common tag
    of their elements) where it has them, else by section and role; the model's element
    order and which elements it reverses."""

    ABBREVIATION = {"contact_wire": "CW", "messenger_wire": "MW", "stitch_wire": "Y"}

    def __init__(self, tags: dict, eids, cond, cond_name: dict):
        self.tags, self.eids, self.cond, self.cond_name = tags, eids, cond, cond_name
        self.wires = {k: [] for k in ("rows", "role", "section", "name", "conductor",
                                      "stiffness", "nodes")}
        self.order: list[int] = []
        self.flipped = np.zeros(len(eids), bool)

    def _tagged(self, rows, key: str) -> str | None:
        tagged = [self.tags[int(self.eids[r])][key] for r in rows
                  if int(self.eids[r]) in self.tags]
        return Counter(tagged).most_common(1)[0][0] if tagged else None

    def section_name(self, rows, default: str) -> str:
        return self._tagged(rows, "section") or default

    def _add(self, rows, role, sec, default_name, stiffness=np.nan):
        wires = self.wires
        name = self._tagged(rows, "name") or default_name
        if name in wires["name"]:
            name = f"{name}-{len(wires['name'])}"
        wires["rows"].append(np.asarray(rows))
        wires["role"].append(role)
        wires["section"].append(sec)
        wires["name"].append(name)
        wires["conductor"].append(self.cond_name[int(self.cond[rows[0]])])
        wires["stiffness"].append(stiffness)

    def add_chains(self, sec: str, chains: list, roles: list[str], beams) -> None:
        """The section's wires (chains of beam rows ``beams``), in order of role and x."""
        counts: Counter = Counter()
        for c, role in zip(chains, roles, strict=True):
            rows = beams[c.elements]
            self.flipped[rows] = c.flipped
            counts[role] += 1
            n = counts[role]
            suffix = "" if role != "stitch_wire" and n == 1 else str(n)
            self.wires["nodes"].append(c.nodes)
            self._add(rows, role, sec, f"{sec}.{self.ABBREVIATION[role]}{suffix}")
            self.order.extend(rows.tolist())

    def add_droppers(self, sec: str, drops: list, pos, xyz, props: dict, L) -> None:
        """The section's droppers (rod rows ``drops`` in x order), top grid first (ours run
        from the messenger down), each with its stiffness E A / L [N/m]."""
        for j, r in enumerate(drops, start=1):
            if xyz[pos[r, 0], 2] < xyz[pos[r, 1], 2]:
                self.flipped[r] = True
            self.wires["nodes"].append(None)
            self._add([r], "dropper", sec, f"{sec}.D{j}",
                      stiffness=float(props["E"][r] * props["A"][r] / L[r]))
            self.order.append(int(r))


def _springs(bdf, ix: DeckIndex, line_nodes: set, notes: list[str]):
    """Grounded CELAS1 springs on the line's grids: node ids and (k, 3) stiffness [N/m]."""
    springs_n, springs_k = [], []
    for el in bdf.elements.values():
        if el.type != "CELAS1":
            continue
        a, b = (list(el.nodes) + [None, None])[:2]
        on_a, on_b = a in line_nodes, b in line_nodes
        if on_a and on_b:
            raise InputError(ix.problem(f"CELAS1 {el.eid} joins two line grids ({a}, {b}); "
                                        "only springs to ground (supports, steady arms) are "
                                        "supported", "CELAS1", el.eid))
        if not on_a and not on_b:
            continue  # between grids off the line: nothing of the line's
        node, c = (a, el.c1) if on_a else (b, el.c2)
        prop = bdf.properties.get(int(el.pid))
        if prop is None or prop.type != "PELAS":
            raise InputError(ix.problem(f"CELAS1 {el.eid} uses property {el.pid}, which is not "
                                        "a PELAS", "CELAS1", el.eid))
        if not float(prop.k) >= 0:
            raise InputError(ix.problem(f"PELAS {prop.pid}: stiffness {prop.k} N/m must not be "
                                        "negative", "PELAS", prop.pid, field="PELAS K"))
        if not 1 <= int(c) <= 3:
            notes.append(f"CELAS1 {el.eid} on rotation component {c} is ignored")
            continue
        k = np.zeros(3)
        k[int(c) - 1] = float(prop.k)
        springs_n.append(int(node))
        springs_k.append(k)
    return springs_n, np.array(springs_k).reshape(-1, 3)


def _forces_and_springs(bdf, an, wires, nids, xyz, pos, notes):
    """FORCE cards of the selected load (spring preloads turned into spring offsets) and
    the grounded CELAS1 springs."""
    ix = an.ix
    line_nodes = set(nids.tolist())
    springs_n, springs_k = _springs(bdf, ix, line_nodes, notes)
    offsets = np.zeros_like(springs_k)
    end_of: dict[int, int] = {}  # grid id at a wire's end -> the wire
    node_wire: dict[int, int] = {}
    for w, nodes in enumerate(wires["nodes"]):
        if nodes is not None:
            end_of.setdefault(int(nids[nodes[0]]), w)
            end_of.setdefault(int(nids[nodes[-1]]), w)
            for p in nodes:
                node_wire.setdefault(int(nids[p]), w)
    forces = {"node": [], "pos": [], "vector": [], "wire": []}
    for ld, factor in _selected_loads(bdf, an):
        if ld.type != "FORCE":
            continue
        if int(ld.cid or 0) != 0:
            raise InputError(ix.problem(f"FORCE {ld.sid} on grid {ld.node} is in coordinate "
                                        f"system {ld.cid}; only the basic system is supported",
                                        "FORCE", ld.sid, second=ld.node))
        with np.errstate(over="ignore", invalid="ignore"):
            vec = np.asarray(ld.xyz, float) * float(ld.mag) * factor
        if not np.all(np.isfinite(vec)):
            raise InputError(ix.problem(f"FORCE {ld.sid} on grid {ld.node}: {ld.mag} N times "
                                        f"{ld.xyz} times the LOAD factor {factor:g} is not "
                                        "finite", "FORCE", ld.sid, second=ld.node))
        node = int(ld.node)
        if node not in line_nodes:
            continue
        mine = [k for k, n in enumerate(springs_n) if n == node]
        k_node = springs_k[mine].sum(axis=0) if mine else np.zeros(3)
        along = np.abs(vec) > 0
        if node not in end_of and mine and np.all(k_node[along] > 0):
            for k in mine:  # a constant preload F = k * offset of the spring along it
                d = springs_k[k] > 0
                offsets[k, d] += vec[d] / springs_k[k, d]
            if not np.all(np.isfinite(offsets[mine])):
                raise InputError(ix.problem(f"FORCE {ld.sid} on grid {node} preloads its "
                                            "spring by an offset that is not finite", "FORCE",
                                            ld.sid, second=node))
            continue
        forces["node"].append(node)
        forces["pos"].append(int(np.searchsorted(nids, node)))
        forces["vector"].append(vec)
        forces["wire"].append(end_of.get(node, node_wire.get(node, 0)))
    springs = Springs(springs_n, springs_k, ["support"] * len(springs_n),
                      ["CELAS1"] * len(springs_n), offsets)
    return forces, springs


def _tensions(wires, forces, xyz, props, L, L0, constraints, nids, notes) -> list[Wire]:
    """Each wire's tension from equilibrium (see the module docstring): the forces on each
    end grid summed, less their components on fixed DOF (the support takes those)."""
    fixed = dict(zip(constraints.node.tolist(), constraints.dofs[:, :3], strict=True))
    per_grid: dict[int, np.ndarray] = {}
    for node_pos, vec in zip(forces["pos"], forces["vector"], strict=True):
        free = ~fixed.get(int(nids[node_pos]), np.zeros(3, bool))
        per_grid[node_pos] = per_grid.get(node_pos, np.zeros(3)) + np.where(free, vec, 0.0)
    out = []
    for w, role in enumerate(wires["role"]):
        name, sec, cond = wires["name"][w], wires["section"][w], wires["conductor"][w]
        if role == "dropper":
            out.append(Wire(name, role, sec, cond, 0.0, stiffness=wires["stiffness"][w]))
            continue
        rows = wires["orig_rows"][w]
        EA = props["E"][rows] * props["A"][rows]
        from_strain = float(np.median(EA * (L[rows] / L0[rows] - 1.0)))
        nodes = wires["nodes"][w]
        at_end = []
        for end, inner in ((nodes[0], nodes[1]), (nodes[-1], nodes[-2])):
            vec = per_grid.get(int(end))
            if vec is None or not np.any(vec):
                continue
            t_out = xyz[end] - xyz[inner]
            # the balance weight's pull: the force's size, positive pulling outwards
            at_end.append(float(np.linalg.norm(vec)) * float(np.sign(np.dot(vec, t_out))))
        if len(at_end) == 2 and abs(at_end[0] - at_end[1]) > 1e-3 * max(map(abs, at_end)):
            notes.append(f"wire {name}: its two ends are pulled by {at_end[0]:.6g} N and "
                         f"{at_end[1]:.6g} N; its tension is taken as their mean")
        if at_end:
            tension = float(np.mean(at_end))
            if abs(from_strain) < 1e-3 * abs(tension):
                stretch = abs(tension) * float(np.sum(L[rows] / EA))
                notes.append(f"wire {name}: tensioned by {tension:.6g} N at its end but "
                             f"stress-free at its grid length (no pre-strain): Nastran "
                             f"stretches it by about {stretch:.3g} m before it carries the "
                             "tension, and the line drifts off its drawn geometry")
        else:
            tension = max(from_strain, 0.0)
        out.append(Wire(name, role, sec, cond, max(tension, 0.0)))
    return out


def _constraints(bdf, an, nids) -> Constraints:
    line_nodes = set(nids.tolist())
    fixed: dict[int, np.ndarray] = {}
    for n in nids.tolist():
        ps = str(bdf.nodes[n].ps or "")
        if ps:
            fixed[n] = np.array([str(k) in ps for k in range(1, 7)])
    if an.spc is not None and an.spc not in bdf.spcs and an.spc not in bdf.spcadds:
        raise InputError(an.ix.case_problem(f"the case control selects SPC = {an.spc}, which "
                                            "is not in the deck", "SPC"))
    # Nastran applies only the selected set (a deck without case control: every set)
    sets = set(bdf.spcs) if not an.has_case_control else (
        set() if an.spc is None else _spc_sets(bdf, an.spc))
    for sid in sets:
        for spc in bdf.spcs.get(sid, []):
            nodes = spc.nodes
            comps = [spc.components] * len(nodes) if spc.type == "SPC1" else spc.components
            enforced = [float(v or 0.0) for v in getattr(spc, "enforced", [])]
            if any(v != 0.0 for v in enforced):
                raise InputError(an.ix.problem(f"SPC {sid} enforces a displacement; only "
                                               "fixed components (0.0) are supported",
                                               spc.type, sid))
            for n, comp in zip(nodes, comps, strict=False):
                if n not in line_nodes:
                    continue
                mask = np.array([str(k) in str(comp) for k in range(1, 7)])
                fixed[n] = fixed.get(n, np.zeros(6, bool)) | mask
    cnodes = sorted(fixed)
    return Constraints(cnodes, np.array([fixed[n] for n in cnodes]).reshape(-1, 6))


def _spc_sets(bdf, sid: int) -> set[int]:
    out = {sid}
    for add in bdf.spcadds.get(sid, []):
        for s in add.sets:
            out |= _spc_sets(bdf, int(s))
    return out


def _gravity(bdf, an, notes) -> np.ndarray:
    g = np.zeros(3)
    found = False
    for ld, factor in _selected_loads(bdf, an):
        if ld.type == "GRAV":
            if int(ld.cid or 0) != 0:
                raise InputError(an.ix.problem(f"GRAV {ld.sid} is in coordinate system "
                                               f"{ld.cid}; only the basic system is supported",
                                               "GRAV", ld.sid))
            with np.errstate(over="ignore", invalid="ignore"):
                g += np.asarray(ld.N, float) * float(ld.scale) * factor
            if not np.all(np.isfinite(g)):
                raise InputError(an.ix.problem(f"GRAV {ld.sid}: the acceleration {ld.scale} "
                                               f"times {ld.N} (and the LOAD factor) is not "
                                               "finite", "GRAV", ld.sid))
            found = True
    if not found:
        notes.append("no GRAV in the selected load: the line has no weight")
    return g


def _wire_tags(path: Path) -> dict[int, dict]:
    """Element id -> wire name and section from our writer's ``$ catenary-wire`` comments
    (names only: roles, tensions and groupings come from the cards).

    A tag holds for every element card after it until the next tag (a wire's elements
    are consecutive; every dropper has its own tag).
    """
    tags: dict[int, dict] = {}
    current = None
    pattern = re.compile(r"\$\s*catenary-wire (\S+) role=\S+ section=(\S+)")
    for raw in path.read_text(errors="replace").splitlines():
        m = pattern.match(raw.strip())
        if m:
            current = {"name": m.group(1), "section": m.group(2)}
            continue
        upper = raw[:8].upper()
        if current and upper.startswith(LINE):
            if "," in raw:
                field2 = raw.split(",")[1]
            elif raw[:8].rstrip().endswith("*"):  # large-field format
                field2 = raw[8:24]
            else:
                field2 = raw[8:16]
            try:
                tags[int(field2)] = current
            except ValueError:
                continue
    return tags


def _settings(bdf, ix: DeckIndex) -> DeckSettings:
    """The deck's NLPARM (the first) and EIGRL (the first), each in Nastran's ranges
    (QRG: NINC > 0, MAXITER != 0, EPSU/EPSP/EPSW > 0; EIGRL V1 < V2, ND > 0)."""
    nl = dict(SEED_NLPARM)
    for card in bdf.nlparms.values():
        nl.update(ninc=card.ninc, kmethod=card.kmethod, kstep=card.kstep, maxiter=card.max_iter,
                  conv=card.conv, intout=card.int_out, epsu=card.eps_u, epsp=card.eps_p,
                  epsw=card.eps_w, maxdiv=card.max_div, maxbis=card.max_bisect)
        bad = [name for name, ok in (("NINC", isinstance(nl["ninc"], int) and nl["ninc"] > 0),
                                     ("MAXITER", isinstance(nl["maxiter"], int)
                                      and nl["maxiter"] != 0),
                                     *((key.upper(), _positive(nl[key]))
                                       for key in ("epsu", "epsp", "epsw"))) if not ok]
        if bad:
            raise InputError(ix.problem(f"NLPARM {card.nlparm_id}: {bad[0]} = "
                                        f"{nl[bad[0].lower()]} is out of range (NINC > 0, "
                                        "MAXITER != 0, EPSU, EPSP, EPSW > 0)", "NLPARM",
                                        card.nlparm_id, field=f"NLPARM {bad[0]}"))
        break
    eig = None
    for card in bdf.methods.values():
        if card.type == "EIGRL":
            eig = (card.v1 if card.v1 is not None else 0.0, card.v2, card.nd)
            if (eig[1] is not None and not eig[1] > eig[0]) or \
                    (eig[2] is not None and not eig[2] > 0):
                raise InputError(ix.problem(f"EIGRL {card.sid}: V1 = {eig[0]}, V2 = {eig[1]}, "
                                            f"ND = {eig[2]}: Nastran needs V1 < V2 and ND > 0",
                                            "EIGRL", card.sid))
            break
    return DeckSettings(nl, eig)


def _positive(value) -> bool:
    return isinstance(value, int | float) and math.isfinite(value) and value > 0
