"""SID_FEM export of a reduced catenary (Standard Input Data, Wallrapp 1994), and a reader.

The SID describes a flexible body by Taylor expansions in the modal coordinates q of
everything the multibody equations need: ``part / new modal`` with ``refmod`` (mass,
number and names of the shapes), ``frame`` with one ``new node`` per exported node
(``origin``, translational shapes ``phi``, rotational shapes ``psi``, orientation ``AP``),
then the body's inertia invariants ``mdCM``, ``J``, ``Ct``, ``Cr``, the modal mass ``Me``,
the gyroscopic and centrifugal terms ``Gr``, ``Ge``, ``Oe``, the modal force of the
reference stresses ``ksigma``, the modal stiffness ``Ke`` and damping ``De``. Each Taylor
block ``M(q) = M0 + sum_j M1_j q_j`` states ``order`` (0, or 1 with a first-order part),
``nrow``, ``ncol``, ``nq``, ``nqn`` and ``structure`` (0 zero, 1 diagonal, 2 symmetric,
3 full, 4 unit), then its entries ``m0(i, k) = v`` and ``m1(i, j, k) = v``: row i,
**mode j**, column k (1-based).

What this export puts there (SI units; the reduced coordinates are the Craig-Bampton
ones, interface constraint modes first, then the fixed-interface modes, then any residual
attachment vectors):

* inertia invariants from the lumped translational mass of every node of the model (the
  wires' rotary inertia is negligible); ``J`` with its exact first-order term;
* ``Me``, ``Ke`` (at the reduction tensions) and ``De`` (Rayleigh) of the body;
* the prestress: ``Ke`` already holds the geometric stiffness of the tensions; its part per
  unit tension of each group (contact wire, messenger, stitch wire) is also written as
  unit-load geometric stiffening: the first-order ``phi`` term of each anchor node that
  pulls that group, along its pull direction, carries ``K_G,g / n_g`` (n_g such nodes), so
  that the sum over the anchors of force times ``phi.m1`` is ``T_g K_G,g``; ``ksigma`` is
  zero (the reference state is the equilibrium);
* ``Gr``, ``Ge``, ``Oe`` are written as zero matrices (structure 0): the line's reference
  frame does not rotate, so the gyroscopic and centrifugal terms never act.

The layout is the one of real SID_FEM files and of the readers that take them; sources
(learned from, none copied):

* files: ``cartopPragV32.SID_FEM`` (FEMBS-style; vwaurich/EMBS_ModelicaLib,
  ``EMBSlib/Resources/Data/``, at commit 76b56fc) and ``balken1m.SID_FEM``,
  ``Beam_3m.SID_FEM`` there (written by a second writer, "PY_SID");
* readers: that library's C reader ``EMBSlib/Resources/Include/ReadSID_C.h`` (and its
  Modelica use in ``EMBSlib/Components.mo``), its earlier readers
  ``ReadSID/ReadSID/src/main.c`` and ``Resources/src/ReadSIDLib/readSID.cpp``, and the
  FEMBeam MATLAB reader (jgeisler0303/FEMBeam, ``read_sid.m``); ebranlard/welib
  (``welib/yams/sid.py``) writes the older ``new frame`` / ``m1(row, col, mode)`` form
  this module wrote before.

What follows from them:

* first line ``N M :No. nodes, No. modes:`` (the C reader sizes its node array from it),
  then a free text: here ``Geo_Stiff= yes`` (the flag the earlier readers look for: the
  nodes' ``phi`` carry stiffening) and the title; nothing else is a comment: no ``!``
  lines (the FEMBeam reader stops at any line that is not a keyword; the C reader matches
  keywords as substrings anywhere in a line);
* ``frame`` (not ``new frame``); ``new node = id`` with the model's node ids;
* ``m1(row, mode, col)``, as the files and the C reader's ``M1[nrow, nq, ncol]``;
* ``J`` as a 6x1 column in the order xx, yy, zz, xy, xz, yz (:data:`J_COMPONENTS`) of
  the inertia tensor ``int (r.r I - r r^T) dm`` (so ``J(4) = -int x y dm``);
* symmetric blocks (structure 2) with both triangles written (a reader that does not
  mirror gets the full matrix); zero entries are left out;
* numbers with Fortran ``D`` exponents (the C reader reads no ``E``), 17 significant
  digits (a double's exact round trip); ``nq`` = the number of modes in every block,
  ``nqn`` = 0;
* ``ielastq(k) = Eigen Mode k : f Hz`` with f the frequency of coordinate k held alone,
  ``sqrt(Ke_kk / Me_kk) / 2 pi`` (for a fixed-interface mode its own frequency).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from catenary_io import __version__, atomic
from catenary_io.errors import FormatError, InputError, Problem
from catenary_io.mbdyn import nodal_shapes

BODY_BLOCKS = ("mdCM", "J", "Ct", "Cr", "Me", "Gr", "Ge", "Oe", "ksigma", "Ke", "De")
NODE_BLOCKS = ("origin", "phi", "psi", "AP")
TAYLOR_FIELDS = ("order", "nrow", "ncol", "nq", "nqn", "structure")
# rows of the 6x1 ``J``: the inertia tensor's (row, column), 0-based
J_COMPONENTS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
FIRST_LINE = ":No. nodes, No. modes:"
KEY_WIDTH = 48  # the column of "=" (FEMBS)
TITLE_BYTES = 80  # the C reader reads 511 bytes a line: the first line stays well short


def inertia_tensor(j6) -> np.ndarray:
    """The ``(3, 3, ...)`` inertia tensor of a ``J`` column ``(6, ...)`` in the SID order."""
    j6 = np.asarray(j6, float)
    out = np.zeros((3, 3) + j6.shape[1:])
    for c, (a, b) in enumerate(J_COMPONENTS):
        out[a, b] = out[b, a] = j6[c]
    return out


def _skew(v):
    """Cross-product matrices ``(..., 3, 3)`` of vectors ``(..., 3)``."""
    v = np.asarray(v, float)
    S = np.zeros(v.shape + (3,))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


def _number(v: float) -> str:
    return f"{v: .16E}".replace("E", "D")


def _field(indent: int, key: str, value: str) -> str:
    left = " " * indent + key
    return f"{left:<{KEY_WIDTH}}={value}" if len(left) < KEY_WIDTH else f"{left} ={value}"


def _taylor(name, indent, nq, m0, m1=None, structure=3):
    """Lines of one Taylor block: ``m0`` (nrow, ncol), ``m1`` (nrow, nq, ncol) or None."""
    m0 = np.atleast_2d(np.asarray(m0, float))
    if structure == 2:
        m0 = 0.5 * (m0 + m0.T)  # the symmetric part (round-off aside), both triangles
    nrow, ncol = m0.shape
    order = 0 if m1 is None else 1
    lines = [" " * indent + name]
    lines += [_field(26, key, f"{value:4d}") for key, value in
              zip(TAYLOR_FIELDS, (order, nrow, ncol, nq, 0, structure), strict=True)]
    if structure != 0:
        lines += [_field(26, f"m0({i + 1:2d},{k + 1:2d})", _number(m0[i, k]))
                  for i, k in np.argwhere(m0 != 0)]
        if m1 is not None:
            lines += [_field(26, f"m1({i + 1:2d},{j + 1:2d},{k + 1:2d})", _number(m1[i, j, k]))
                      for i, j, k in np.argwhere(m1 != 0)]
    lines.append(" " * indent + f"end {name}")
    return lines


def _first_line(n_nodes: int, body, stiffening: bool, title: str) -> str:
    n_b, n_m = len(body.interface_dofs), len(body.fixed_interface_hz)
    parts = [f"1-{n_b} interface DOF", f"{n_b + 1}-{n_b + n_m} fixed-interface modes"]
    if body.size > n_b + n_m:
        parts.append(f"{n_b + n_m + 1}-{body.size} attachment vectors")
    name = " ".join((title or "reduced catenary").split())
    name = name.encode("utf-8")[:TITLE_BYTES].decode("utf-8", "ignore")
    return (f"{n_nodes:5d} {body.size:4d}    {FIRST_LINE} "
            f"Geo_Stiff= {'yes' if stiffening else 'no'} : {name}: Craig-Bampton body "
            f"written by catenary-toolkit {__version__}, SI units; coordinates "
            f"{', '.join(parts)}; node numbers are the model's node ids")


def sid_text(body, node_pos, anchors: dict, damping: np.ndarray, title: str = "") -> str:
    """SID_FEM text of ``body`` exported at node positions ``node_pos`` (indices into
    ``body.node_ids``; the file numbers them by those ids). ``anchors``:
    ``{group index: [(node position, unit pull direction (3,)), ...]}``; ``damping``
    ``(r, r)``."""
    nq = body.size
    x = np.asarray(body.xyz, float)  # (n, 3) [m]
    m = np.asarray(body.node_mass, float)  # (n,) [kg]
    shapes_all = nodal_shapes(body, body.node_ids)  # (nq, n, 6)
    Phi = shapes_all[:, :, :3]  # translations (nq, n, 3)
    mass = float(m.sum())
    mdcm0 = (m[:, None] * x).sum(axis=0)[:, None]
    mdcm1 = np.einsum("n,jni->ij", m, Phi)[:, :, None]  # (3, nq, 1)
    J0 = np.einsum("n,n->", m, np.einsum("ni,ni->n", x, x)) * np.eye(3) \
        - np.einsum("n,ni,nk->ik", m, x, x)
    xphi = np.einsum("ni,jni->jn", x, Phi)  # r . phi_j per node (nq, n)
    J1 = (2 * np.einsum("n,jn->j", m, xphi)[None, None, :] * np.eye(3)[:, :, None]
          - np.einsum("n,ni,jnk->ikj", m, x, Phi)
          - np.einsum("n,jni,nk->ikj", m, Phi, x))  # (3, 3, nq): d J / d q_j
    rows, cols = np.array(J_COMPONENTS).T
    J6_0 = J0[rows, cols][:, None]  # (6, 1)
    J6_1 = J1[rows, cols][:, :, None]  # (6, nq, 1)
    Ct0 = np.einsum("n,jni->ji", m, Phi)  # (nq, 3)
    Cr0 = np.einsum("n,nik,jnk->ji", m, _skew(x), Phi)
    by_node = {}
    for g, items in anchors.items():
        for p, direction in items:
            by_node.setdefault(int(p), []).append((g, np.asarray(direction, float),
                                                   len(items)))
    kk, mm = np.diag(body.K), np.diag(body.M)
    hz = np.sign(kk) * np.sqrt(np.abs(kk) / mm) / (2 * np.pi)
    lines = [_first_line(len(node_pos), body, bool(by_node), title), " part",
             _field(6, "new modal", ""), " " * 11 + "refmod",
             _field(16, "mass", _number(mass)), _field(16, "nelastq", f"{nq:4d}")]
    lines += [_field(16, f"ielastq ({k + 1:4d})", f" Eigen Mode {k + 1:4d} : {f:12.3f} Hz")
              for k, f in enumerate(hz)]
    lines += [" " * 11 + "end refmod", " " * 11 + "frame"]
    shapes = shapes_all[:, node_pos]  # (nq, k, 6)
    for j, p in enumerate(node_pos):
        phi0 = shapes[:, j, :3].T  # (3, nq)
        psi0 = shapes[:, j, 3:].T
        phi1 = None  # (3, nq, nq): row, mode, column
        for g, direction, n_g in by_node.get(int(p), []):
            phi1 = np.zeros((3, nq, nq)) if phi1 is None else phi1
            phi1 += direction[:, None, None] * (body.K_G[g].T / n_g)[None]
        lines += [_field(16, "new node", f"{int(body.node_ids[p]):9d}"),
                  _field(21, "rframe", " body ref")]
        lines += _taylor("origin", 21, nq, x[p][:, None], phi0[:, :, None])
        lines += _taylor("phi", 21, nq, phi0, phi1)
        lines += _taylor("psi", 21, nq, psi0)
        lines += _taylor("AP", 21, nq, np.eye(3), _skew(psi0.T).transpose(1, 0, 2))
        lines.append(" " * 16 + "end node")
    lines.append(" " * 11 + "end frame")
    lines += _taylor("mdCM", 11, nq, mdcm0, mdcm1)
    lines += _taylor("J", 11, nq, J6_0, J6_1)
    lines += _taylor("Ct", 11, nq, Ct0)
    lines += _taylor("Cr", 11, nq, Cr0)
    lines += _taylor("Me", 11, nq, body.M, structure=2)
    lines += _taylor("Gr", 11, nq, np.zeros((3, 3 * nq)), structure=0)
    lines += _taylor("Ge", 11, nq, np.zeros((nq, 3 * nq)), structure=0)
    lines += _taylor("Oe", 11, nq, np.zeros((nq, 6)), structure=0)
    lines += _taylor("ksigma", 11, nq, np.zeros((nq, 1)), structure=0)
    lines += _taylor("Ke", 11, nq, body.K, structure=2)
    lines += _taylor("De", 11, nq, damping, structure=2)
    lines += ["      end modal", " end part"]
    return "\n".join(lines) + "\n"


def write_sid(path: str | Path, body, node_pos, anchors, damping, title="") -> Path:
    """Write the SID_FEM file (atomically); see :func:`sid_text`."""
    return atomic.write_text(path, sid_text(body, node_pos, anchors, damping, title))


_NUMBER = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?)"
_HEAD = re.compile(r"\s*(\d+)\s+(\d+)\s*:No\. nodes, No\. modes:(.*)", re.IGNORECASE)
_ENTRY = re.compile(r"m([01])\(\s*(\d+)\s*,\s*(\d+)\s*(?:,\s*(\d+)\s*)?\)\s*=\s*"
                    + _NUMBER + "$", re.IGNORECASE)
_FIELD = re.compile(r"(\w+)\s*=\s*(-?\d+)$")
_REFMOD = re.compile(r"(mass|nelastq)\s*=\s*" + _NUMBER + "$")
_INDEXED = re.compile(r"ielastq\s*\(\s*(\d+)\s*\)\s*=\s*(.*)$")
_HZ = re.compile(r":\s*" + _NUMBER + r"\s*Hz")
# what opens a level of the outline: keyword -> (the level it belongs in, its name)
_OPENS = {"part": (None, "part"), "new modal": ("part", "modal"), "frame": ("modal", "frame"),
          "new frame": ("modal", "frame")}


def _value(text: str) -> float:
    return float(text.replace("D", "E").replace("d", "e"))


def read_sid(path: str | Path) -> dict:
    """Read a SID_FEM file into::

        {'header': {'nodes', 'modes', 'geo_stiff' (bool or None), 'text'},
         'refmod': {'mass', 'nelastq', 'names', 'hz'},
         'nodes': [{'id', 'rframe', 'origin', 'phi', 'psi', 'AP'}],
         'mdCM': taylor, 'J': taylor, ...}

    Each Taylor block is ``{'order', 'nrow', 'ncol', 'nq', 'nqn', 'structure', 'm0', 'm1'}``
    in the file's convention: ``m0`` ``(nrow, ncol)``, ``m1`` ``(nrow, nq, ncol)`` (row,
    mode, column) or None for order 0; a symmetric block given as one triangle is
    mirrored, a unit block (structure 4) is the identity. ``J`` stays the 6x1 column
    (:func:`inertia_tensor` turns it into the tensor). ``hz``: the frequency of each
    ``ielastq`` name of the form ``... : f Hz`` (NaN where there is none)."""
    path = Path(path)
    where = str(path)
    lines = _lines(path, where)
    out = _header(lines, where)
    outline = _Outline(out, where)
    for number, raw in enumerate(lines[1:], start=2):
        s = raw.strip()
        if s and not s.startswith("!"):  # neither is written; older files had comments
            outline.read(number, s)
    if outline.stack:
        raise InputError(Problem(f"unclosed '{outline.stack[-1]}'", where))
    _check_complete(out, where)
    out["refmod"]["nelastq"] = int(out["refmod"]["nelastq"])
    return out


def _lines(path: Path, where: str) -> list[str]:
    try:
        return path.read_text("utf-8").splitlines()
    except (FileNotFoundError, UnicodeDecodeError) as exc:
        raise FormatError(Problem(f"cannot read ({exc.__class__.__name__})", where)) from None


def _header(lines: list[str], where: str) -> dict:
    """The reader's result with the first line's counts and text (no nodes yet)."""
    head = _HEAD.match(lines[0]) if lines else None
    if head is None:
        raise FormatError(Problem(f"no first line 'N M {FIRST_LINE}': not a SID_FEM file",
                                  where, 1))
    flag = re.search(r"Geo_Stiff=\s*(\w+)", head.group(3))
    return {"header": {"nodes": int(head.group(1)), "modes": int(head.group(2)),
                       "geo_stiff": None if flag is None else flag.group(1) == "yes",
                       "text": head.group(3).strip()},
            "nodes": []}


class _Outline:
    """Reads the lines after the first one into ``out``: the open levels of the outline
    (``stack``: part, modal, frame, refmod), the node and the Taylor block being read."""

    def __init__(self, out: dict, where: str):
        self.out, self.where = out, where
        self.stack: list[str] = []
        self.block: dict | None = None
        self.node: dict | None = None

    def fail(self, number: int, message: str):
        raise InputError(Problem(message, self.where, number))

    def read(self, number: int, s: str) -> None:
        """One stripped, non-empty line ``s`` at line ``number``."""
        if self.block is not None:
            self._block_line(number, s)
            return
        top = self.stack[-1] if self.stack else None
        word = "new modal" if re.fullmatch(r"new modal\s*=?", s) else s
        if word in _OPENS and _OPENS[word][0] == top:
            self.stack.append(_OPENS[word][1])
        elif s in ("end part", "end modal", "end frame"):
            want = s.split()[1]
            if top != want:
                self.fail(number, f"'{s}' without '{want}'")
            self.stack.pop()
        elif s == "refmod" and top == "modal":
            self.out["refmod"] = {"names": []}
            self.stack.append("refmod")
        elif s == "end refmod" and top == "refmod":
            self.stack.pop()
        elif top == "refmod":
            self._refmod_line(number, s)
        else:
            self._node_or_block(number, s, top)

    def _refmod_line(self, number: int, s: str) -> None:
        named, value = _INDEXED.match(s), _REFMOD.match(s)
        if named:
            self.out["refmod"]["names"].append(named.group(2).strip())
        elif value:
            self.out["refmod"][value.group(1)] = _value(value.group(2))
        else:
            self.fail(number, f"unexpected line in refmod: {s[:40]}")

    def _node_or_block(self, number: int, s: str, top: str | None) -> None:
        """A node's start, end or rframe in the frame, or the start of a Taylor block: of
        the node being read, else of the body."""
        node = self.node
        if top == "frame" and s.startswith("new node"):
            self.node = {"id": int(s.split("=")[1])}
        elif top == "frame" and s == "end node" and node is not None:
            self.out["nodes"].append(node)
            self.node = None
        elif node is not None and s.startswith("rframe"):
            node["rframe"] = s.split("=", 1)[1].strip()
        elif s in (NODE_BLOCKS if node is not None else BODY_BLOCKS if top == "modal" else ()):
            self.block = {"name": s, "entries": []}
        else:
            self.fail(number, f"unexpected line: {s[:40]}")

    def _block_line(self, number: int, s: str) -> None:
        """A line of the open Taylor block: an entry, a field or its end."""
        block = self.block
        if s.lower() == f"end {block['name'].lower()}":
            _finish(block, self.fail, number)
            (self.node if self.node is not None else self.out)[block.pop("name")] = block
            self.block = None
            return
        m = _ENTRY.match(s)
        if m:
            block["entries"].append((number,) + m.groups())
            return
        f = _FIELD.match(s)
        if f and f.group(1) in TAYLOR_FIELDS:
            block[f.group(1)] = int(f.group(2))
            return
        self.fail(number, f"unexpected line in Taylor block {block['name']}: {s[:40]}")


def _check_complete(out: dict, where: str) -> None:
    """Every body block and refmod present, the counts those of the first line; sets
    refmod's ``hz``."""
    missing = [b for b in BODY_BLOCKS if b not in out]
    if missing or "refmod" not in out:
        raise InputError(Problem(f"missing blocks: {', '.join(missing or ['refmod'])}",
                                 where))
    refmod = out["refmod"]
    found = [_HZ.search(name) for name in refmod["names"]]
    refmod["hz"] = np.array([_value(f.group(1)) if f else np.nan for f in found])
    problems = []
    if len(out["nodes"]) != out["header"]["nodes"]:
        problems.append(Problem(f"{len(out['nodes'])} nodes, the first line says "
                                f"{out['header']['nodes']}", where, 1))
    if refmod.get("nelastq") != out["header"]["modes"]:
        problems.append(Problem(f"nelastq {refmod.get('nelastq')}, the first line says "
                                f"{out['header']['modes']} modes", where, 1))
    if problems:
        raise InputError(problems)


def _finish(block, fail, number):
    """``m0``, ``m1`` of a Taylor block from its collected entries."""
    for key in TAYLOR_FIELDS:
        if key not in block:
            fail(number, f"Taylor block {block['name']} has no '{key}'")
    shape = (block["nrow"], block["ncol"])
    m0 = np.eye(*shape) if block["structure"] == 4 else np.zeros(shape)
    given = np.zeros(shape, bool)
    m1 = np.zeros((block["nrow"], block["nq"], block["ncol"])) if block["order"] >= 1 else None
    for line, kind, i, j, k, v in block.pop("entries"):
        index = (int(i) - 1, int(j) - 1) + (() if k is None else (int(k) - 1,))
        target = m0 if kind == "0" else m1
        if target is None or len(index) != target.ndim or \
                not all(0 <= a < n for a, n in zip(index, target.shape, strict=True)):
            fail(line, f"Taylor block {block['name']}: entry m{kind}"
                       f"({', '.join(str(a + 1) for a in index)}) outside "
                       f"{'order 0' if target is None else target.shape}")
        target[index] = _value(v)
        if kind == "0":
            given[index] = True
    if block["structure"] == 2 and shape[0] == shape[1]:
        mirror = ~given & given.T  # one triangle given: the other by symmetry
        m0[mirror] = m0.T[mirror]
    block["m0"], block["m1"] = m0, m1
