"""MBDyn modal-element database (``.fem``) of a reduced catenary, its reader, the
main-input cards that put it into an MBDyn model (:func:`main_input`), and those that join
a chain of bodies (:func:`chain_cards`, :func:`chain_main_input`; ``chain.mbd``).

The file is the FEM data file of MBDyn's ``modal`` joint, written for MBDyn 1.7.3 (the
last release) and read as well by the development version. Sources: the input manual's
appendix "Modal Element Data / FEM File Format" (``manual/input/modal-fem-format.tex``),
its ``modal`` joint card (``manual/input/elements.tex``) and the parser, ``ReadModal`` in
``mbdyn/struct/modal.cc``, of MBDyn 1.7.3 (github alex-marinov/mbdyn, commit 1727489,
``build/version`` 1.7.3) and of the development branch (github Shimul-Baidya/MBDyn, a
mirror of the official GitLab ``develop``, commit 59e50fa, 2024-03-09, ``build/version``
develop). Both MBDyn builds run these files (tests/test_mbdyn_run.py): a static load,
eigenanalysis clamped and on a free modal node, against the body's own numbers.

How MBDyn reads it (both versions):

* Line by line it looks for lines starting ``** RECORD GROUP k`` (k an integer, any text
  after it) and stops at a line starting ``** END OF FILE``; it skips every other line
  outside a group's values, so comments (``**`` by convention) go there. Group 1 must come
  first; no group may come twice.
* A group's values follow its header line as one stream of blank-separated tokens read
  with C++ ``>>`` (decimal numbers with an optional ``e`` exponent; no ``nan``, ``inf`` or
  Fortran ``D``; line breaks anywhere), so no comment may sit before or among them, with
  two exceptions: group 1 discards exactly one line after its header line before it reads
  its counts, and group 8 reads exactly one line, empty or starting ``**``, before each
  mode. A line MBDyn reads whole must fit its buffer (BUFSIZ, 8192 bytes with glibc).
* Groups: 1 header ``REV NNODES NNORMAL NATTACHED NCONSTRAINT NREJECTED`` (REV a word,
  ignored; NMODES = NNORMAL + NATTACHED + NCONSTRAINT - NREJECTED, rejected modes first in
  group 8 and dropped); 2 the NNODES node labels (words without blanks); 3, 4 initial
  modal displacements and velocities (NMODES each, optional); 5, 6, 7 the nodes' x, y, z
  in the frame of the modal node (or of the clamped element); 8 per mode, per node
  ``ux uy uz rx ry rz``; 9, 10 modal mass and stiffness (NMODES x NMODES, row by row);
  11 (optional) per node the lumped mass ``m m m Jx Jy Jz`` (the three masses equal);
  12 (optional) the total mass, the centre of mass (3) and the inertia tensor about the
  centre of mass (3 x 3, row by row, ``sum m (|d|^2 I - d d^T)``); 13 (optional) modal
  damping. MBDyn needs 1, 2 and 5-10.
* From group 11 MBDyn sums every inertia invariant over the listed nodes: the rigid-body
  mass, first moment and inertia, and the terms that couple the modes with the motion of
  a modal node; group 12 then replaces the rigid-body ones. With group 12 alone only the
  rigid-body inertia acts (the manual's zero-order approximation); with neither the
  element must be clamped. The modal mass stays group 9's. With group 11 present an
  ``origin node`` or ``origin position`` moves the nodes but not group 12's centre of
  mass: on a moving modal node put that node at the FEM origin instead.
* The modes need not be mass-normalised: M and K are taken as full matrices, but MBDyn
  prints a note for each of M, K and (``damping from file``) D that is not diagonal, and
  one that is not exactly symmetric; its ``single factor`` and ``diag damping`` take the
  diagonal alone (``2 z sqrt(k_ii m_ii)``).
* Only the development version reads groups 14-19 (inertia invariants given directly;
  19: stress-stiffening matrices indexed 1-6 by angular velocity, 7-9 angular and 10-12
  linear acceleration, then per interface node); 1.7.3 stops at any group above 13.

What this writer puts there (SI units: m, kg, s, N): every reduced coordinate of the
Craig-Bampton body (interface DOF first, then fixed-interface modes, then attachment
vectors) is a "normal mode" (header ``REV0 n r 0 0 0``); group 9 is the body's M and
group 10 its K at the reduction tensions, or at the ``tensions`` asked for
(``ReducedBody.stiffness``; K_G per tension group stays in the HDF5 body file); both and
group 13 as their symmetric part (round-off aside the body's). With
``coordinates="normal"`` the same body is written in its free-interface modes instead
(mass-normalised): M = I and K = diag(w^2) exactly and Rayleigh D diagonal, so MBDyn
prints nothing about the file and its own damping options apply. The nodes are the ones
asked for, then (``all_masses``) every other node that carries mass, so that group 11
(each node's lumped translational mass, no rotary inertia) gives MBDyn the body's whole
inertia and the body can hang on a moving modal node; group 12 is the mass, centre of
mass and inertia of all the body's nodal masses. Planar bodies export zero out-of-plane
components (written ``0``). Coordinates are the equilibrium positions. Comments sit only
before group 1, on group 1's discarded line, before each mode and between groups.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catenary_io import __version__, atomic
from catenary_io.errors import FormatError, InputError, Problem

TITLES = {1: "HEADER", 2: "FINITE ELEMENT NODE LIST", 3: "INITIAL MODAL DISPLACEMENTS",
          4: "INITIAL MODAL VELOCITIES", 5: "NODAL X COORDINATES", 6: "NODAL Y COORDINATES",
          7: "NODAL Z COORDINATES", 8: "MODE SHAPES", 9: "MODAL MASS MATRIX",
          10: "MODAL STIFFNESS MATRIX", 11: "DIAGONAL OF LUMPED MASS MATRIX",
          12: "GLOBAL INERTIA PROPERTIES", 13: "MODAL DAMPING MATRIX"}
REQUIRED = (1, 2, 5, 6, 7, 8, 9, 10)  # what MBDyn refuses to go without
LINE_BUFFER = 8192  # MBDyn reads whole lines into char[BUFSIZ]
COMPONENTS = ("ux", "uy", "uz", "rx", "ry", "rz")
COORDINATES = ("craig-bampton", "normal")
DIAGONAL_TOL = 1e-10  # relative: off-diagonal terms of a modal damping matrix taken as round-off
RIGID_TOL = 1e-12  # relative to the largest: eigenvalues of rigid-body modes, eigh's round-off
log = logging.getLogger(__name__)


def nodal_shapes(body, node_ids) -> np.ndarray:
    """``(r, k, 6)``: the body's basis at nodes ``node_ids`` (zeros where a DOF is
    constrained or out of plane)."""
    node_ids = np.asarray(node_ids)
    order = np.argsort(body.node_ids)
    pos = order[np.searchsorted(body.node_ids, node_ids, sorter=order)]
    if not np.array_equal(body.node_ids[pos], node_ids):
        raise KeyError("node ids not in the body")
    row = np.full(6 * len(body.node_ids), -1)
    row[body.free_dofs] = np.arange(len(body.free_dofs))
    rows = row[6 * pos[:, None] + np.arange(6)]  # (k, 6) basis row of each node DOF
    out = np.zeros((body.size, len(node_ids), 6))
    have = rows >= 0
    out[:, have] = body.basis[rows[have]].T
    return out


def rigid_inertia(mass, xyz) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass [kg], centre of mass ``(3,)`` [m] and inertia tensor about it ``(3, 3)``
    [kg m^2] of point masses ``mass (n,)`` at ``xyz (n, 3)`` (record group 12)."""
    m = np.asarray(mass, float)
    total = float(m.sum())
    center = m @ np.asarray(xyz, float) / total
    d = np.asarray(xyz, float) - center
    J = np.einsum("n,n->", m, np.einsum("ni,ni->n", d, d)) * np.eye(3) - (m[:, None] * d).T @ d
    return total, center, 0.5 * (J + J.T)


_ZERO = re.compile(r"(?<![\d.])0\.0{16}e\+00")


def _rows(A) -> list[str]:
    """Rows of ``A`` as lines of ``%.16e`` values (exact for float64; exact zeros as 0)."""
    A = np.atleast_2d(np.asarray(A, float)) + 0.0  # + 0.0: no "-0"
    fmt = " ".join(["%.16e"] * A.shape[1])
    return [_ZERO.sub("0", fmt % tuple(row)) for row in A.tolist()]


def _coordinate_names(body) -> list[str]:
    names = [f"interface DOF: node {body.node_ids[d // 6]} {COMPONENTS[d % 6]}"
             for d in body.interface_dofs]
    names += [f"fixed-interface mode {k + 1} ({f:.6g} Hz)"
              for k, f in enumerate(body.fixed_interface_hz)]
    names += [f"attachment vector {k + 1}" for k in range(body.size - len(names))]
    return names


def _positions(body, node_ids) -> np.ndarray:
    """Positions of ``node_ids`` in the body's node list."""
    order = np.argsort(body.node_ids)
    pos = order[np.clip(np.searchsorted(body.node_ids, node_ids, sorter=order), 0,
                        len(order) - 1)]
    if not np.array_equal(body.node_ids[pos], node_ids):
        raise InputError("MBDyn node list: node ids not in the body")
    return pos


def normal_coordinates(M, K, D=None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                               np.ndarray | None]:
    """``(V, M_n, K_n, D_n)``: the body's free-interface modes ``V`` ``(r, r)``
    (mass-normalised, ``V^T M V = I``), in which ``M_n = I`` and ``K_n = diag(w^2)`` hold
    exactly and ``D_n = V^T D V``, diagonal where its off-diagonal terms are round-off
    (below ``DIAGONAL_TOL`` of its largest diagonal term: Rayleigh damping). An
    eigenvalue within ``RIGID_TOL`` of the largest is a rigid-body mode: 0 exactly."""
    import scipy.linalg as la

    lam, V = la.eigh(K, M)
    # a rigid-body mode (a chain's inner body is free along the line until its
    # neighbours hold it) comes out at round-off, either sign: MBDyn's single factor
    # damping, 2 z sqrt(k m), is not a number for a negative k and its assembly diverges
    lam[np.abs(lam) <= RIGID_TOL * np.abs(lam).max(initial=0.0)] = 0.0
    r = len(lam)
    Dn = None
    if D is not None:
        Dn = V.T @ D @ V
        Dn = 0.5 * (Dn + Dn.T)
        off = Dn - np.diag(np.diag(Dn))
        if np.abs(off).max(initial=0.0) <= DIAGONAL_TOL * np.abs(np.diag(Dn)).max(initial=0.0):
            Dn = np.diag(np.diag(Dn))
    return V, np.eye(r), np.diag(lam), Dn


def _export_nodes(body, node_ids, xyz, tensions, all_masses):
    """``(node_ids, xyz, pos)``: the nodes checked and, with ``all_masses``, every other
    node carrying mass appended; ``pos``: their positions in the body (None without
    nodal masses)."""
    node_ids = np.asarray(node_ids, int)
    xyz = np.asarray(xyz, float)
    if len(np.unique(node_ids)) != len(node_ids):
        raise InputError("MBDyn node list: a node id is given twice")
    if xyz.shape != (len(node_ids), 3):
        raise InputError(f"xyz must be ({len(node_ids)}, 3), not {xyz.shape}")
    if tensions is not None and np.shape(tensions) != (len(body.groups),):
        raise InputError(f"tensions: one per tension group {body.groups}")
    if body.node_mass is None or body.xyz is None:
        log.warning("body without nodal masses: no inertia record groups (11, 12); the "
                    "modal element must be clamped")
        return node_ids, xyz, None
    pos = _positions(body, node_ids)
    scale = max(float(np.ptp(body.xyz, axis=0).max()), 1.0)
    if not np.allclose(xyz, body.xyz[pos], rtol=0, atol=1e-9 * scale):
        raise InputError("xyz must be the body's node positions (body.xyz): the "
                         "inertia record groups use them")
    if all_masses:
        pos = np.concatenate([pos, np.setdiff1d(np.flatnonzero(body.node_mass > 0), pos)])
        node_ids, xyz = body.node_ids[pos], body.xyz[pos]
    return node_ids, xyz, pos


def _modal_data(body, node_ids, damping, tensions, coordinates):
    """``(matrices {group: (r, r)}, shapes (r, n, 6), coordinate names)`` in the
    coordinates asked for."""
    M = body.mass(tensions)
    K = body.stiffness(tensions)
    mats = {9: 0.5 * (M + M.T), 10: 0.5 * (K + K.T)}
    if damping is not None:
        D = np.asarray(damping, float)
        if D.shape != M.shape:
            raise InputError(f"damping must be {M.shape} like the body's M, not {D.shape}")
        mats[13] = 0.5 * (D + D.T)
    shapes = nodal_shapes(body, node_ids)
    names = _coordinate_names(body)
    if coordinates == "normal":
        V, mats[9], mats[10], Dn = normal_coordinates(mats[9], mats[10], mats.get(13))
        if Dn is not None:
            mats[13] = Dn
        shapes = np.einsum("rnc,rs->snc", shapes, V)
        f = np.sqrt(np.abs(np.diag(mats[10]))) / (2 * np.pi)
        names = [f"free-interface mode {k + 1} ({v:.6g} Hz)" for k, v in enumerate(f)]
    return mats, shapes, names


def _head(body, node_ids, xyz, title, tensions, coordinates) -> list[str]:
    """The lines before the first mode: comments, record groups 1-7 and 8's header."""
    n, r = len(node_ids), body.size
    title = " ".join(str(title or "reduced catenary").split())[:200]
    t = body.tensions if tensions is None else np.asarray(tensions, float)
    at = ", ".join(f"{g} {v:.6g}" for g, v in zip(body.groups, t, strict=True)) or "none"
    if tensions is not None:
        at += " (reduced at " + ", ".join(f"{v:.6g}" for v in body.tensions) + ")"
    b, q = len(body.interface_dofs), len(body.fixed_interface_hz)
    head = ["** MBDyn MODAL DATA FILE", f"** title: {title}",
            f"** Craig-Bampton body written by catenary-toolkit {__version__}; SI units "
            "(m, kg, s, N)", f"** tensions [N]: {at}",
            f"** Craig-Bampton coordinates: {b} interface DOF, {q} fixed-interface modes, "
            f"{r - b - q} attachment vectors" + (", here as the body's free-interface modes"
                                                  if coordinates == "normal" else ""),
            "**",
            "** RECORD GROUP 1, HEADER",
            "**   REVISION, NODES, NORMAL, ATTACHMENT, CONSTRAINT, REJECTED MODES",
            f"REV0 {n} {r} 0 0 0", "**",
            "** RECORD GROUP 2, FINITE ELEMENT NODE LIST"]
    head += [" ".join(str(i) for i in node_ids[k:k + 6]) for k in range(0, n, 6)]
    for k in (3, 4):
        head += ["**", f"** RECORD GROUP {k}, {TITLES[k]}"] + ["0"] * r
    for k in range(3):
        head += ["**", f"** RECORD GROUP {5 + k}, {TITLES[5 + k]}"] + _rows(xyz[:, k:k + 1])
    return head + ["**", "** RECORD GROUP 8, MODE SHAPES"]


def _inertia_lines(body, pos, all_masses) -> list[str]:
    """Record groups 11 (every exported node's mass, with ``all_masses``) and 12."""
    lines = []
    if all_masses:
        m = body.node_mass[pos]
        lines += ["**", "** RECORD GROUP 11, DIAGONAL OF LUMPED MASS MATRIX"]
        lines += _rows(np.column_stack([m, m, m, np.zeros((len(pos), 3))]))
    total, center, J = rigid_inertia(body.node_mass, body.xyz)
    lines += ["**", "** RECORD GROUP 12, GLOBAL INERTIA PROPERTIES"]
    return lines + _rows([[total]]) + _rows(center) + _rows(J)


def _fem_chunks(body, node_ids, xyz, damping, title, tensions, all_masses, coordinates):
    """The file as chunks of text (so that a large body streams to disk)."""
    if coordinates not in COORDINATES:
        raise InputError(f"coordinates {coordinates!r}: expected one of {', '.join(COORDINATES)}")
    node_ids, xyz, pos = _export_nodes(body, node_ids, xyz, tensions, all_masses)
    mats, shapes, names = _modal_data(body, node_ids, damping, tensions, coordinates)
    for name, A in [("xyz", xyz), ("shapes", shapes)] + [(TITLES[k], A) for k, A in
                                                         mats.items()]:
        if not np.all(np.isfinite(A)):
            raise InputError(f"MBDyn .fem: {name} has values that are not finite")
    yield "\n".join(_head(body, node_ids, xyz, title, tensions, coordinates)) + "\n"
    for j, name in enumerate(names):
        yield "\n".join([f"**    NORMAL MODE SHAPE #  {j + 1}: {name}"] + _rows(shapes[j])) + "\n"
    for k in (9, 10):
        yield "\n".join(["**", f"** RECORD GROUP {k}, {TITLES[k]}"] + _rows(mats[k])) + "\n"
    if pos is not None:
        yield "\n".join(_inertia_lines(body, pos, all_masses)) + "\n"
    if 13 in mats:
        yield "\n".join(["**", "** RECORD GROUP 13, MODAL DAMPING MATRIX"]
                        + _rows(mats[13])) + "\n"
    yield "**\n** END OF FILE\n"


def fem_text(body, node_ids, xyz, damping: np.ndarray | None = None, title: str = "", *,
             tensions=None, all_masses: bool = True, coordinates: str = "craig-bampton") -> str:
    """The ``.fem`` text of ``body`` exported at ``node_ids`` (positions ``xyz`` (k, 3)
    [m], the body's). See :func:`write_mbdyn_fem`."""
    return "".join(_fem_chunks(body, node_ids, xyz, damping, title, tensions, all_masses,
                               coordinates))


def write_mbdyn_fem(path: str | Path, body, node_ids, xyz, damping=None, title="", *,
                    tensions=None, all_masses: bool = True,
                    coordinates: str = "craig-bampton") -> Path:
    """Write the ``.fem`` file (atomically) of ``body`` at nodes ``node_ids`` (positions
    ``xyz`` (k, 3) [m], the body's).

    ``damping`` ``(r, r)`` [N s/m]: record group 13 (or none); ``tensions`` ``(g,)`` [N]:
    the stiffness (and a regulated body's mass) at these group tensions instead of the
    reduction ones; ``all_masses``: also list every other node that carries mass, with
    record group 11, so that MBDyn's inertia invariants are the body's (needed on a moving
    modal node; the file grows with the nodes times the coordinates); False: only
    ``node_ids`` and the rigid-body inertia (group 12), for a clamped element.
    ``coordinates``: ``"craig-bampton"`` (the body's own: interface DOF first; MBDyn says
    that M, K and D are not diagonal) or ``"normal"``: the same body in its
    free-interface modes (mass-normalised; M = I and K = diag(w^2) exactly, Rayleigh D
    diagonal), as MBDyn's modal element expects modes; its ``single factor`` and ``diag
    damping`` then mean what they say.
    """
    with atomic.atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        for chunk in _fem_chunks(body, node_ids, xyz, damping, title, tensions, all_masses,
                                 coordinates):
            f.write(chunk)
    return Path(path)


_HEADER = re.compile(r"\*\* RECORD GROUP \s*([+-]?\d+)")
# possessive: a damaged 200 000-digit token must not backtrack (quadratic: minutes)
_NUMBER = re.compile(r"[+-]?+(?:\d++\.?+\d*+|\.\d++)(?:[eE][+-]?+\d++)?+")
_NUMBERS = re.compile(f"{_NUMBER.pattern}(?: {_NUMBER.pattern})*")
_COUNT = re.compile(r"\+?\d{1,9}")  # MBDyn reads counts into 32-bit unsigned ints


class _Broken(Exception):
    """One problem in a record group: the reader skips to the next group."""

    def __init__(self, message, line=None):
        super().__init__(message)
        self.line = line


class _Stream:
    """The file as MBDyn walks it: the rest of a line, or blank-separated tokens across
    lines. ``i`` is the current line (0-based), ``col`` the next unread character."""

    def __init__(self, lines):
        self.lines, self.i, self.col = lines, 0, 0
        self.where: list[int] = []

    def line(self) -> str | None:
        if self.i >= len(self.lines):
            return None
        s = self.lines[self.i][self.col:]
        self.i, self.col = self.i + 1, 0
        if len(s.encode("utf-8")) >= LINE_BUFFER:
            raise _Broken(f"line longer than MBDyn's {LINE_BUFFER}-byte line buffer", self.i)
        return s

    def tokens(self, count: int, what: str) -> tuple[list[str], list[int]]:
        """``count`` tokens and the (1-based) line of each."""
        out: list[str] = []
        where: list[int] = []
        while len(out) < count:
            if self.i >= len(self.lines):
                raise _Broken(f"{what}: the file ends after {len(out)} of {count} values",
                              len(self.lines))
            rest = self.lines[self.i][self.col:]
            toks = rest.split()
            need = count - len(out)
            if len(toks) < need:
                out += toks
                where += [self.i + 1] * len(toks)
                self.i, self.col = self.i + 1, 0
            else:  # stay on the line, after the last value read (as C++ >> does)
                out += toks[:need]
                where += [self.i + 1] * need
                ends = [m.end() for m in re.finditer(r"\S+", rest)]
                self.col += ends[need - 1]
        return out, where

    def numbers(self, count: int, what: str) -> np.ndarray:
        """``count`` numbers; ``self.where`` keeps the (1-based) line of each."""
        toks, where = self.tokens(count, what)
        self.where = where
        text = " ".join(toks)
        if count and not _NUMBERS.fullmatch(text):
            for tok, line in zip(toks, where, strict=True):
                if not _NUMBER.fullmatch(tok):
                    hint = " (MBDyn reads no comment here)" if tok.startswith("*") else ""
                    raise _Broken(f"{what}: {tok[:20]!r} is not a number{hint}", line)
        values = np.array(toks, float)
        bad = np.flatnonzero(~np.isfinite(values))
        if len(bad):  # C++ >> fails on a number beyond a double's range
            raise _Broken(f"{what}: {toks[bad[0]][:20]!r} is beyond the range of a double",
                          where[bad[0]])
        return values

    def counts(self, count: int, what: str) -> list[int]:
        toks, where = self.tokens(count, what)
        for tok, line in zip(toks, where, strict=True):
            if not _COUNT.fullmatch(tok):
                raise _Broken(f"{what}: {tok[:20]!r} is not a count (0 to 999999999)", line)
        return [int(t) for t in toks]


def read_mbdyn_fem(path: str | Path) -> dict:
    """Read a ``.fem`` file as MBDyn 1.7.3 does (record groups 1-13), stricter where
    MBDyn warns or reads on in silence: values the counts do not ask for (MBDyn skips
    them, or reads a group shifted), a token that is not a number or beyond a double
    (its stream stops and leaves zeros), an asymmetric M, K or D, unequal or negative
    masses in group 11 are problems, each at its line. What this reads, MBDyn reads
    alike (tests/test_mbdyn_run.py holds it to MBDyn's own echo of the file).

    Returns ``{'header': {'revision', 'nodes', 'normal', 'attachment', 'constraint',
    'rejected'}, 'nodes' (n,) labels (int where all are), 'xyz' (n, 3), 'shapes'
    (r, n, 6), 'M', 'K', 'D' (r, r; D None without group 13), 'q0', 'qdot0' (r,),
    'lumped_mass' (n, 6) or None, 'inertia' {'mass', 'center' (3,), 'J' (3, 3) about the
    centre of mass} or None}``, rejected modes dropped as MBDyn drops them.
    """
    data, _ = _walk(Path(path), None)
    r = _modes(data[1])
    labels = data[2]
    ints = all(re.fullmatch(r"[+-]?\d{1,18}", v) for v in labels)  # int64 ids, else words
    return {"header": data[1], "nodes": np.array([int(v) for v in labels] if ints else labels),
            "xyz": np.stack([data[5], data[6], data[7]], axis=1), "shapes": data[8],
            "M": data[9], "K": data[10], "D": data.get(13),
            "q0": data.get(3, np.zeros(r)), "qdot0": data.get(4, np.zeros(r)),
            "lumped_mass": data.get(11), "inertia": data.get(12)}


def fem_outline(path: str | Path) -> dict:
    """What a ``.fem`` file offers an MBDyn main input, without reading its modes and
    matrices: ``{'modes': r, 'nodes' [labels (str)], 'xyz' (n, 3) [m], 'groups' (the
    record groups present)}``. Raises like :func:`read_mbdyn_fem` where these are broken."""
    data, seen = _walk(Path(path), {1, 2, 5, 6, 7})
    return {"modes": _modes(data[1]), "nodes": list(data[2]),
            "xyz": np.stack([data[5], data[6], data[7]], axis=1), "groups": frozenset(seen)}


def _modes(header: dict) -> int:
    return header["normal"] + header["attachment"] + header["constraint"] - header["rejected"]


def _walk(path: Path, parse: set[int] | None) -> tuple[dict, set[int]]:
    """``({group: values}, groups present)`` of the file as MBDyn walks it; the values of
    the groups in ``parse`` only (None: all), the others skipped to the next header."""
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        raise FormatError(Problem(f"cannot read ({exc.__class__.__name__})", str(path))) from None
    except UnicodeDecodeError as exc:
        raise FormatError(Problem("not UTF-8 text", str(path),
                                  raw.count(b"\n", 0, exc.start) + 1)) from None
    lines = text.split("\n")  # as getline: only a line feed ends a line
    if lines[-1] == "":
        lines.pop()
    if not any(line.startswith("** RECORD GROUP ") for line in lines):
        raise FormatError(Problem("not an MBDyn FEM file (no '** RECORD GROUP' line)",
                                  str(path), 1))
    st = _Stream(lines)
    problems: list[Problem] = []
    data: dict = {}
    seen: set[int] = set()
    n = r = rejected = 0
    after = None  # the group whose values came last

    def next_header():
        while st.i < len(lines) and not lines[st.i].startswith(("** RECORD GROUP ",
                                                                "** END OF FILE")):
            st.i += 1

    while True:
        try:
            s = st.line()
        except _Broken as exc:
            problems.append(Problem(str(exc), str(path), exc.line))
            continue
        if s is None or s.startswith("** END OF FILE"):
            break
        m = _HEADER.match(s)
        if not m:
            if s.startswith("** RECORD GROUP "):
                problems.append(Problem("record group without a number", str(path), st.i))
            elif s.strip() and not s.lstrip().startswith("**"):
                extra = f" (more than record group {after}'s counts ask for?)" if after else ""
                problems.append(Problem("values outside a record group" + extra, str(path),
                                        st.i))
            continue
        k, start, after = int(m.group(1)), st.i, None
        try:
            if k in seen:
                raise _Broken(f"record group {k} given twice", start)
            seen.add(k)
            if 1 not in data and k != 1:
                raise _Broken(f"record group {k} before record group 1", start)
            if parse is not None and k not in parse:
                next_header()
                continue
            data[k] = _read_group(st, k, n, r, rejected)
            if k == 1:
                n, rejected, r = data[1]["nodes"], data[1]["rejected"], _modes(data[1])
            after = k
        except _Broken as exc:
            problems.append(Problem(str(exc), str(path), exc.line))
            # go on at the next record group from the offending line
            st.i, st.col = max(start, exc.line - 1 if exc.line else st.i), 0
            next_header()
    for need in REQUIRED:
        if need not in seen:
            problems.append(Problem(f"record group {need} ({TITLES[need]}) is missing "
                                    "(MBDyn stops reading here)", str(path), st.i or 1))
    if problems:
        raise InputError(problems)
    return data, seen


def _read_group(st: _Stream, k: int, n: int, r: int, rejected: int):
    """The values of record group ``k`` (header line read) as MBDyn reads them."""
    what = f"record group {k} ({TITLES.get(k, 'unknown').lower()})"
    if k == 1:
        st.line()  # MBDyn discards one line here
        rev = st.tokens(1, what)[0][0]
        c = st.counts(5, what)
        header = {"revision": rev, "nodes": c[0], "normal": c[1], "attachment": c[2],
                  "constraint": c[3], "rejected": c[4]}
        if c[0] < 1 or _modes(header) < 1:
            raise _Broken(f"{what}: {c[0]} nodes and {_modes(header)} modes (normal + "
                          "attachment + constraint - rejected): MBDyn needs one of each at "
                          "least", st.i + 1)
        return header
    if k == 2:
        return st.tokens(n, what)[0]
    if k in (3, 4):
        return st.numbers(r, what)
    if k in (5, 6, 7):
        return st.numbers(n, what)
    if k == 8:
        modes = []
        for j in range(rejected + r):
            sep = st.line()
            if sep is None or (sep and not sep.startswith("**")):
                raise _Broken(f"{what}: an empty or '**' line expected before mode {j + 1}",
                              st.i)
            modes.append(st.numbers(6 * n, f"{what}, mode {j + 1}"))
            st.line()  # the rest of the mode's last line
        return np.array(modes[rejected:]).reshape(r, n, 6)
    if k in (9, 10, 13):
        A = st.numbers(r * r, what).reshape(r, r)
        i, j = np.nonzero(np.tril(A != A.T))
        if len(i):  # MBDyn warns: M, K and D are symmetric
            raise _Broken(f"{what}: row {i[0] + 1}, column {j[0] + 1} is {A[i[0], j[0]]!r}, "
                          f"its mirror {A[j[0], i[0]]!r}: a symmetric matrix expected",
                          st.where[r * i[0] + j[0]])
        return A
    if k == 11:
        m = st.numbers(6 * n, what).reshape(n, 6)
        # MBDyn takes the first mass and warns where the other two differ; none negative
        bad = np.flatnonzero((m[:, 1] != m[:, 0]) | (m[:, 2] != m[:, 0]) | np.any(m < 0, 1))
        if len(bad):
            raise _Broken(f"{what}: node {bad[0] + 1}'s masses {m[bad[0], :3].tolist()} "
                          "and inertias: three equal masses and no negative value expected",
                          st.where[6 * bad[0]])
        return m
    if k == 12:
        v = st.numbers(13, what)
        if v[0] < 0:
            raise _Broken(f"{what}: a negative total mass {v[0]}", st.where[0])
        return {"mass": float(v[0]), "center": v[1:4], "J": v[4:].reshape(3, 3)}
    raise _Broken(f"record group {k}: MBDyn 1.7.3 reads record groups 1-13 only", st.i)


@dataclass(frozen=True)
class MBDynCards:
    """The main-input cards of one body in MBDyn: ``nodes`` go in ``begin: nodes``,
    ``elements`` in ``begin: elements``; ``structural_nodes`` and ``joints`` are what they
    add to ``begin: control data``. ``interface`` maps each exported FEM node id to the
    label of the structural node clamped to it (the place for loads, joints, contact);
    ``modal_node`` is the label of the body's modal node (None when clamped)."""

    nodes: str
    elements: str
    structural_nodes: int
    joints: int
    interface: dict
    modal_node: int | None


def main_input(fem: str | Path, *, label: int = 1, interface=(), modal_node: int | None = None,
               position=(0.0, 0.0, 0.0), orientation=None, damping="from file",
               first_label: int | None = None, file_name: str | None = None) -> MBDynCards:
    """The MBDyn main-input cards that put the body of ``fem`` (a file of
    :func:`write_mbdyn_fem`) into a model: the ``modal`` joint ``label`` with every mode
    of the file, its modal node if any, and a ``static`` structural node clamped to each
    FEM node of ``interface`` (at the FEM node, oriented as the body, as MBDyn needs).

    ``modal_node``: the label of a ``modal`` structural node carrying the body (it may
    move; needs the inertia groups, 11 and/or 12, in the file); None: the element is
    ``clamped``. ``position`` (3,) [m] and ``orientation`` (3, 3) (the FEM axes in the
    global frame; default identity): where the FEM origin sits, and the modal node with
    it (the FEM origin, never an ``origin node``: with record group 11 MBDyn shifts the
    nodes by an origin but not group 12's centre of mass). ``interface``: FEM node ids,
    or ``{id: label}``; labels run from ``first_label`` (default the next after
    ``modal_node``, or 1). ``damping``: ``"from file"`` (record group 13, the body's
    damping), ``None`` (none), a ratio ``z`` (MBDyn's ``single factor damping``,
    ``2 z sqrt(k_i m_i)`` on each mode: for a file in ``coordinates="normal"``) or
    ``(alpha, beta)`` [1/s, s] (Rayleigh ``alpha M + beta K``), the last two in place of
    the file's. ``file_name``: how the card names the file (default ``fem`` as given;
    MBDyn opens it relative to its working directory).

    Loads on the interface nodes should start from zero (a ramp): with a load there at
    the initial time MBDyn's initial-derivatives phase does not converge (a residual in
    the interface position constraint that its iterations do not reduce).
    """
    fem = Path(fem)
    outline = fem_outline(fem)
    name = str(fem) if file_name is None else str(file_name)
    R = _orientation(orientation)
    x0 = _vector(position, "position")
    problems = []
    if '"' in name or "\n" in name:
        problems.append(Problem("the file name has a quote or a line break", name))
    if modal_node is not None and not outline["groups"] & {11, 12}:
        problems.append(Problem("a body on a modal node needs its inertia: the file has "
                                "neither record group 11 nor 12 (write it from a body with "
                                "nodal masses)", str(fem)))
    if damping == "from file" and 13 not in outline["groups"]:
        problems.append(Problem("damping from file: the file has no record group 13 "
                                "(write it with damping=, or give damping=None or "
                                "(alpha, beta))", str(fem)))
    pairs = _interface_labels(interface, modal_node, first_label)
    at = {v: i for i, v in enumerate(outline["nodes"])}
    for node in pairs:
        if str(node) not in at:
            problems.append(Problem(f"FEM node {node} is not in the file's node list "
                                    "(record group 2)", str(fem), entity=f"node {node}"))
    if problems:
        raise InputError(problems)
    rot = "eye" if np.array_equal(R, np.eye(3)) else "matr, " + _numbers(R.ravel())
    nodes = []
    if modal_node is not None:
        nodes.append(f"structural: {modal_node}, modal, {_numbers(x0)}, {rot}, null, null;")
    for node, mb in pairs.items():
        x = x0 + R @ outline["xyz"][at[str(node)]]
        nodes.append(f"structural: {mb}, static, {_numbers(x)}, {rot}, null, null;")
    where = (str(modal_node) if modal_node is not None
             else f"clamped, position, {_numbers(x0)}, orientation, {rot}")
    card = [f"joint: {label}, modal, {where},", f"    {outline['modes']}, from file, "
            f"{_damping_card(damping)},", f'    "{name}",', f"    {len(pairs)}"]
    card += [f'    , "{node}", {mb}, null' for node, mb in pairs.items()]
    return MBDynCards("\n".join(nodes) + "\n" if nodes else "",
                      "\n".join(card) + ";\n", len(nodes), 1, dict(pairs), modal_node)


def _interface_labels(interface, modal_node, first_label) -> dict:
    if isinstance(interface, dict):
        pairs = {int(k): int(v) for k, v in interface.items()}
    else:
        start = first_label if first_label is not None else (modal_node or 0) + 1
        pairs = {int(k): start + i for i, k in enumerate(interface)}
    labels = list(pairs.values()) + ([modal_node] if modal_node is not None else [])
    if len(set(labels)) != len(labels) or min(labels, default=1) < 0:
        raise InputError(f"MBDyn node labels must be distinct and not negative: {labels}")
    if len(pairs) != len(list(interface)):
        raise InputError("interface: a FEM node is given twice")
    return pairs


def _damping_card(damping) -> str:
    if isinstance(damping, str) and damping == "from file":
        return "damping from file"
    if damping is None:
        return "no damping"
    v = np.asarray(damping, float) if not isinstance(damping, str) else np.array([np.nan])
    if v.shape in ((), (2,)) and np.all(np.isfinite(v)) and np.all(v >= 0):
        return (f"single factor damping, {_numbers(v)}" if v.shape == ()
                else f"rayleigh damping, {_numbers(v)}")
    raise InputError(f"damping {damping!r}: expected 'from file', None, a ratio of critical "
                     "or (alpha [1/s], beta [s]), finite and not negative")


def _orientation(R) -> np.ndarray:
    if R is None:
        return np.eye(3)
    R = np.asarray(R, float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(
            R.T @ R, np.eye(3), rtol=0, atol=1e-9) or np.linalg.det(R) < 0:
        raise InputError("orientation: expected a (3, 3) rotation matrix (orthonormal, "
                         "determinant +1)")
    return R


def _vector(v, what) -> np.ndarray:
    v = np.asarray(v, float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{what}: expected three finite numbers [m]")
    return v


def _numbers(values) -> str:
    return ", ".join(_ZERO.sub("0", f"{v + 0.0:.16e}") for v in np.ravel(values))



@dataclass(frozen=True)
class ChainCards:
    """The main-input cards of a chain of bodies (:func:`chain_cards`): ``nodes`` go in
    ``begin: nodes``, ``elements`` in ``begin: elements``, with ``structural_nodes`` and
    ``joints`` of them. ``labels`` maps each FEM node id made a structural node (the
    cut nodes, then the ones asked for) to its label, the place for loads; ``bodies``:
    per body, the interface nodes its modal element lists ``{FEM node id: label}``."""

    nodes: str
    elements: str
    structural_nodes: int
    joints: int
    labels: dict
    bodies: tuple


def chain_cards(description: dict, folder: str | Path, *, nodes=(),
                damping="from file") -> ChainCards:
    """The MBDyn cards that join the bodies of a chain: each body a clamped ``modal``
    joint (label ``k + 1``) of its own ``.fem`` file (its fixed supports are zero rows of
    its modes, so clamping the element holds them, as :func:`main_input` does), every
    cut node one ``static`` structural node at its FEM position that the modal elements
    of the bodies sharing it list as their interface node: MBDyn's joint of a modal
    element and its interface node then makes the node's motion each body's motion
    there, which joins the bodies.

    A modal element ties all six components of an interface node. Where a cut joins
    fewer (a planar line: ux, uz, ry), each body but the first gets its own node at the
    cut instead, and a ``total joint`` ties it to the first body's in exactly the joined
    components: the out-of-plane ones, zero in every body, would otherwise be held twice
    (a singular Jacobian: measured on EN 50318 in 3 bodies, MBDyn's frequencies 1.3 %
    off, and spurious ones; with the total joint within 2e-8).

    ``description``: the ``chain.json`` content (:mod:`catenary_io.chain_file`), each
    body with ``files: {"mbdyn": name}``; ``folder``: where those files are (the cards
    name them relative to it: run MBDyn there). ``nodes``: more FEM node ids to make
    structural nodes (loads, contact), each on the first body whose file lists it.
    ``damping``: each modal element's, as :func:`main_input` takes it.
    """
    folder = Path(folder)
    names = _fem_names(description, folder)
    outlines = [fem_outline(folder / name) for name in names]
    shared = _cut_nodes(description)
    where = [{v: i for i, v in enumerate(o["nodes"])} for o in outlines]
    owners = {n: owner for n, (owner, _) in shared.items()}
    for node in (int(v) for v in nodes):
        if node not in owners:
            k = next((k for k, w in enumerate(where) if str(node) in w), None)
            if k is None:
                raise InputError(Problem(f"FEM node {node} is in no body's .fem node list",
                                         str(folder), entity=f"node {node}"))
            owners[node] = k
    labels = {node: i + 1 for i, node in enumerate(owners)}
    per_body: list[dict] = [{} for _ in names]
    lines = [_node_card(labels[n], _fem_xyz(outlines[k], where[k], n, names[k]), n, k)
             for n, k in owners.items()]
    ties = []
    for node, (owner, tied) in shared.items():
        for k, comps in tied.items():
            x = _fem_xyz(outlines[k], where[k], node, names[k])
            if not np.allclose(x, _fem_xyz(outlines[owner], where[owner], node, names[owner]),
                               rtol=0, atol=1e-9 * max(1.0, float(np.abs(x).max()))):
                raise InputError(Problem(f"cut node {node} is not at the same place in "
                                         f"{names[owner]} and {names[k]}", str(folder),
                                         entity=f"node {node}"))
            if comps == set(COMPONENTS):
                per_body[k][node] = labels[node]
                continue
            copy = len(owners) + len(ties) + 1
            per_body[k][node] = copy
            lines.append(_node_card(copy, x, node, k))
            ties.append(_total_joint(len(names) + len(ties) + 1, labels[node], copy, comps))
    for node, k in owners.items():
        per_body[k][node] = labels[node]
    modal = [main_input(folder / name, label=k + 1, interface=per_body[k], damping=damping,
                        file_name=name).elements for k, name in enumerate(names)]
    return ChainCards("\n".join(lines) + "\n", "".join(modal + ties), len(lines),
                      len(modal) + len(ties), labels, tuple(per_body))


def _fem_names(description: dict, folder: Path) -> list[str]:
    """Each body's ``.fem`` file name from the description."""
    bodies = description.get("bodies") if isinstance(description, dict) else None
    if not isinstance(bodies, list) or not bodies:
        raise InputError(Problem("no bodies listed", str(folder / "chain.json"),
                                 field="bodies"))
    names = []
    for k, body in enumerate(bodies):
        name = (body.get("files") or {}).get("mbdyn") if isinstance(body, dict) else None
        if not isinstance(name, str) or not name:
            raise InputError(Problem("no MBDyn .fem file listed (files.mbdyn): write the "
                                     "chain with its MBDyn files", str(folder / "chain.json"),
                                     field="bodies", entity=f"body {k}"))
        names.append(name)
    return names


def _cut_nodes(description: dict) -> dict:
    """``{node id: (first body holding it, {other body: set of components joined})}``
    from the description's joints; every other body is tied to the first."""
    joined: dict = {}
    for j in description.get("joints") or []:
        a, b = sorted(int(v) for v in j["bodies"])
        for entry in j["nodes"]:
            joined.setdefault(int(entry["node"]), {})[(a, b)] = set(entry["components"])
    out = {}
    for node, pairs in sorted(joined.items()):
        owner = min(a for a, _ in pairs)
        tied = {b: comps for (a, b), comps in sorted(pairs.items()) if a == owner}
        for (_, b), comps in sorted(pairs.items()):
            tied.setdefault(b, comps)  # a body sharing it with others but not the first
        out[node] = (owner, tied)
    return out


def _fem_xyz(outline: dict, where: dict, node: int, name: str) -> np.ndarray:
    if str(node) not in where:
        raise InputError(Problem(f"FEM node {node} is not in the file's node list (record "
                                 "group 2)", name, entity=f"node {node}"))
    return outline["xyz"][where[str(node)]]


def _node_card(label: int, x, node: int, body: int) -> str:
    return (f"structural: {label}, static, {_numbers(x)}, eye, null, null;  "
            f"# FEM node {node}, body {body + 1}")


def _total_joint(label: int, node_1: int, node_2: int, components) -> str:
    """A ``total joint`` of two coincident nodes holding the components given, in the
    global axes (the nodes' orientation is the identity)."""
    act = ["active" if c in components else "inactive" for c in COMPONENTS]
    return (f"joint: {label}, total joint,\n    {node_1}, position, reference, node, null,\n"
            f"    {node_2}, position, reference, other node, null,\n"
            f"    position constraint, {', '.join(act[:3])}, null,\n"
            f"    orientation constraint, {', '.join(act[3:])}, null;\n")


def chain_main_input(description: dict, folder: str | Path, *, loads=None,
                     eigenanalysis: bool = False, damping="from file",
                     final_time: float | None = None, time_step: float = 1e-3,
                     ramp_time: float = 1.0, title: str = "") -> str:
    """A complete MBDyn main input of the chain (:func:`chain_cards`): an initial-value
    problem from t = 0 to ``final_time`` [s] (default one ``time_step``).

    ``loads``: ``{FEM node id: (fx, fy, fz)}`` [N], each on a structural node at that
    node, ramped from zero at t = 0 to its value at ``ramp_time`` [s] (a load there at
    the initial time does not converge, see :func:`main_input`); for a static
    deflection give the modes ``damping=1.0`` (critical) and run several ramp times.
    ``eigenanalysis``: MBDyn's eigenanalysis at t = 0 (LAPACK; dense, so a chain of a few
    thousand coordinates at most), all eigenvalues in the ``.out`` file to 16 digits."""
    loads = {} if loads is None else dict(loads)
    forces = {}
    for node, f in loads.items():
        f = np.asarray(f, float)
        if f.shape != (3,) or not np.all(np.isfinite(f)) or not np.any(f):
            raise InputError(f"load at node {node}: expected three finite numbers [N], "
                             "not all zero")
        forces[int(node)] = f
    for what, v in (("time step", time_step), ("ramp time", ramp_time),
                    ("final time", time_step if final_time is None else final_time)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"{what} {v}: expected a positive number of seconds")
    cards = chain_cards(description, folder, nodes=list(forces), damping=damping)
    force_cards = "".join(
        f"force: {k + 1}, absolute, {cards.labels[node]}, position, null,\n"
        f"    {_numbers(f / np.linalg.norm(f))}, ramp, {_numbers(np.linalg.norm(f) / ramp_time)},"
        f" 0., {_numbers(ramp_time)}, 0.;  # FEM node {node} [N]\n"
        for k, (node, f) in enumerate(forces.items()))
    head = " ".join(str(title or description.get("model") or "chain").split())[:200]
    comment = (f"MBDyn main input: {head}, {len(cards.bodies)} reduced bodies joined at "
               f"their cut\nnodes, written by catenary-toolkit {__version__}; SI units (m, "
               "kg, s, N); run MBDyn in this folder")
    return input_file(cards, forces=force_cards, final_time=final_time, time_step=time_step,
                      eigenanalysis=eigenanalysis, comment=comment)


def input_file(cards, *, final_time: float | None = None, time_step: float = 1e-3,
               forces: str = "", eigenanalysis: bool = False, comment: str = "") -> str:
    """A complete MBDyn main input around ``cards`` (:class:`MBDynCards` or
    :class:`ChainCards`): an initial-value problem from t = 0 to ``final_time`` [s]
    (default one ``time_step``), Newton to 1e-6 with UMFPACK, output to 16 digits, the
    ``forces`` cards (text) after the elements and, with ``eigenanalysis``, MBDyn's
    (LAPACK) at t = 0. ``comment``: lines put first as ``#`` comments."""
    n_forces = len(re.findall(r"^\s*force:", forces, re.M))
    eig = ("    eigenanalysis: 0., use lapack, results output precision, 16;\n"
           if eigenanalysis else "")
    lines = "".join(f"# {line}\n" for line in comment.splitlines())
    return f"""{lines}begin: data; problem: initial value; end: data;
begin: initial value;
    initial time: 0.; final time: {_numbers(time_step if final_time is None else final_time)};
    time step: {_numbers(time_step)};
    max iterations: 20; tolerance: 1.e-6;
    linear solver: umfpack;
{eig}end: initial value;
begin: control data;
    structural nodes: {cards.structural_nodes}; joints: {cards.joints};
{f"    forces: {n_forces};{chr(10)}" if n_forces else ""}    output precision: 16;
    default orientation: orientation vector;
end: control data;
begin: nodes;
{cards.nodes}end: nodes;
begin: elements;
{cards.elements}{forces}end: elements;
"""
