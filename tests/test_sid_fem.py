"""SID_FEM export against the layout of real SID_FEM files and of the readers that take them.

Reference layout (written down here from the sources, not from our writer):
vwaurich/EMBS_ModelicaLib's example files ``EMBSlib/Resources/Data/cartopPragV32.SID_FEM``
(FEMBS-style, at commit 76b56fc) and ``balken1m.SID_FEM`` (a second writer, "PY_SID"), its
C reader ``EMBSlib/Resources/Include/ReadSID_C.h`` (``M1`` indexed row, mode, column; the
first line gives the node and mode counts; numbers with ``D`` exponents), its earlier
reader ``Resources/src/ReadSIDLib/readSID.cpp`` (``Geo_Stiff= yes`` on the first line,
``ielastq = Eigen Mode k : f Hz``) and jgeisler0303/FEMBeam's ``read_sid.m`` (every line
inside ``part`` is a keyword: no comments, ``frame`` not ``new frame``).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as la

from catenary_io.design import generate
from catenary_io.mbdyn import nodal_shapes
from catenary_io.mesh import build_model
from catenary_io.presets import en50318
from converters.consumers import export_nodes, tension_anchors
from solvers.formfinding import form_find
from solvers.reduction import craig_bampton, interface_dofs

FMAX = 12.0
MIRROR = Path("/work/.mirror/vwaurich+EMBS_ModelicaLib/repo")  # a fetched bare mirror

# --- the reference layout ------------------------------------------------------------------
FIRST_LINE = re.compile(r"^\s*(\d+)\s+(\d+)\s+:No\. nodes, No\. modes:(.*)$")
HEADER = ["order", "nrow", "ncol", "nq", "nqn", "structure"]  # in this order, every block
NODE = ["origin", "phi", "psi", "AP"]
BODY = ["mdCM", "J", "Ct", "Cr", "Me", "Gr", "Ge", "Oe", "ksigma", "Ke", "De"]
FORTRAN = re.compile(r"^-?\d\.\d+D[+-]\d{2,3}$")  # cartopPragV32: "= 1.00500000000D+00"
MODE_NAME = re.compile(r"^Eigen Mode\s+(\d+) :\s+(-?\d+\.\d+) Hz$")


def shapes(nq):
    """``(nrow, ncol)`` of each block (Wallrapp's SID; J a 6x1 column as in both files)."""
    return {"origin": (3, 1), "phi": (3, nq), "psi": (3, nq), "AP": (3, 3), "mdCM": (3, 1),
            "J": (6, 1), "Ct": (nq, 3), "Cr": (nq, 3), "Me": (nq, nq), "Gr": (3, 3 * nq),
            "Ge": (nq, 3 * nq), "Oe": (nq, 6), "ksigma": (nq, 1), "Ke": (nq, nq),
            "De": (nq, nq)}


def parse(text: str) -> dict:
    """A minimal strict reader of the reference layout (independent of ``read_sid``): the
    first line, the outline of keywords, each Taylor block's header fields in file order
    and its entries as ``{(kind, i, j[, k]): value}`` (1-based, as written)."""
    lines = text.splitlines()
    head = FIRST_LINE.match(lines[0])
    assert head, lines[0]
    out = {"first": head.groups(), "outline": [], "nodes": [], "body": {}, "names": [],
           "numbers": []}
    block = node = None
    for number, raw in enumerate(lines[1:], start=2):
        s = raw.strip()
        key, eq, value = (part.strip() for part in s.partition("="))
        if block is not None:
            if s == f"end {block['name']}":
                (node if node is not None else out["body"])[block["name"]] = block
                out["outline"].append(s)
                block = None
            elif m := re.fullmatch(r"m([01])\(\s*(\d+),\s*(\d+)(?:,\s*(\d+))?\)", key):
                index = tuple(int(v) for v in m.groups()[1:] if v is not None)
                out["numbers"].append(value)
                block["entries"][(int(m.group(1)),) + index] = float(value.replace("D", "E"))
            elif key in HEADER and eq:
                block["fields"].append(key)
                block[key] = int(value)
            else:
                raise AssertionError(f"line {number}: not a Taylor line: {s!r}")
            continue
        if key in NODE + BODY and not eq:
            block = {"name": key, "fields": [], "entries": {}}
        elif key == "new node":
            node = {"id": int(value)}
        elif s == "end node":
            out["nodes"].append(node)
            node = None
        elif key.startswith("ielastq"):
            out["names"].append(value)
            key = "ielastq"
        elif key == "mass":
            out["mass"] = float(value.replace("D", "E"))
        elif key == "nelastq":
            out["nelastq"] = int(value)
        elif s not in ("part", "refmod", "end refmod", "frame", "end frame", "end modal",
                       "end part", "new modal =") and key not in ("new modal", "rframe"):
            raise AssertionError(f"line {number}: not a keyword of the layout: {s!r}")
        out["outline"].append(key)
    return out


def dense(block, nq):
    """``m0`` ``(nrow, ncol)`` and ``m1`` ``(nrow, nq, ncol)`` of a parsed block."""
    m0 = np.zeros((block["nrow"], block["ncol"]))
    m1 = np.zeros((block["nrow"], nq, block["ncol"]))
    for (kind, *index), v in block["entries"].items():
        (m0 if kind == 0 else m1)[tuple(i - 1 for i in index)] = v
    return m0, m1


def skew(v):
    x, y, z = v
    return np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from catenary_io.sid import write_sid

    ff = form_find(build_model(generate(en50318(2).with_changes(element_length=1.0))))
    model = ff.model
    sup = np.unique(model.points.node[np.isin(model.points.role, ["support", "steady_arm"])])
    body = craig_bampton(model, ff.static, interface_dofs(model, sup, (2,)), FMAX)
    pos = export_nodes(model, body, "interface")
    anchors = tension_anchors(model, body)
    pos = np.union1d(pos, [p for items in anchors.values() for p, _ in items])
    damping = body.rayleigh_damping(0.02)
    path = write_sid(tmp_path_factory.mktemp("sid") / "line.SID_FEM", body, pos, anchors,
                     damping, title="EN 50318 Cr J Ke")  # block names in the title: harmless
    return model, body, pos, anchors, damping, path


def test_layout_follows_the_reference_files(exported):
    """First line, keyword outline, Taylor headers, m1 index order (row, mode, column),
    J 6x1, full symmetric blocks, D exponents, node ids and mode names as in the
    reference files and readers named in the module docstring."""
    _, body, pos, _, _, path = exported
    text = path.read_text()
    nq = body.size
    sid = parse(text)
    assert sid["first"][:2] == (str(len(pos)), str(nq))
    assert "Geo_Stiff= yes" in sid["first"][2]
    assert "\n!" not in text and "new frame" not in text
    node_outline = ["new node", "rframe"] + [k for b in NODE for k in (b, f"end {b}")]
    assert sid["outline"] == (["part", "new modal", "refmod", "mass", "nelastq"]
                              + ["ielastq"] * nq + ["end refmod", "frame"]
                              + (node_outline + ["end node"]) * len(pos) + ["end frame"]
                              + [k for b in BODY for k in (b, f"end {b}")]
                              + ["end modal", "end part"])
    assert [n["id"] for n in sid["nodes"]] == list(body.node_ids[pos])  # the model's ids
    assert sid["nelastq"] == nq
    for k, name in enumerate(sid["names"], start=1):
        m = MODE_NAME.match(name)
        assert m and int(m.group(1)) == k, name
    assert all(FORTRAN.match(v) for v in sid["numbers"])
    want = shapes(nq)
    blocks = [(b, n[b]) for n in sid["nodes"] for b in NODE] + list(sid["body"].items())
    for name, block in blocks:
        assert block["fields"] == HEADER, name
        assert (block["nrow"], block["ncol"]) == want[name], name
        assert block["nq"] == nq and block["nqn"] == 0, name
        for kind, *index in block["entries"]:
            # m1(row, mode, col): the mode index runs to nq, the column to ncol
            bound = (block["nrow"], block["ncol"]) if kind == 0 else \
                (block["nrow"], nq, block["ncol"])
            assert len(index) == len(bound) and all(1 <= i <= n for i, n in
                                                    zip(index, bound, strict=True)), name
    for node in sid["nodes"]:
        psi = dense(node["psi"], nq)[0]
        ap0, ap1 = dense(node["AP"], nq)
        assert node["AP"]["order"] == 1 and np.array_equal(ap0, np.eye(3))
        for j in range(nq):  # AP's first-order term: the skew matrix of mode j's rotation
            assert np.array_equal(ap1[:, j, :], skew(psi[:, j]))
        phi0 = dense(node["phi"], nq)[0]
        assert np.array_equal(dense(node["origin"], nq)[1][:, :, 0], phi0)
    for name in ("Me", "Ke", "De"):  # symmetric, both triangles written
        block = sid["body"][name]
        assert block["structure"] == 2
        keys = {tuple(index) for _, *index in block["entries"]}
        assert keys == {(j, i) for i, j in keys} and len(keys) > nq


def test_values_read_back_by_an_independent_parser(exported):
    """Frequencies of the file's Ke, Me equal the body's; mass, mdCM and J (components
    xx, yy, zz, xy, xz, yz of int (r.r I - r r^T) dm, J(4) = -int x y dm as in
    cartopPragV32) from the model's lumped masses; the anchors' unit-load stiffening."""
    model, body, pos, anchors, damping, path = exported
    nq = body.size
    sid = parse(path.read_text())
    Ke, Me = dense(sid["body"]["Ke"], nq)[0], dense(sid["body"]["Me"], nq)[0]
    lam = la.eigh(Ke, Me, eigvals_only=True)
    f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
    assert np.allclose(f, body.frequencies(), rtol=1e-9, atol=0)
    assert np.allclose(dense(sid["body"]["De"], nq)[0], 0.5 * (damping + damping.T),
                       rtol=1e-15, atol=0)
    hz = np.array([float(MODE_NAME.match(n).group(2)) for n in sid["names"]])
    n_b = len(body.interface_dofs)
    assert np.allclose(hz[n_b:], body.fixed_interface_hz, atol=5e-4)
    m, r = body.node_mass, body.xyz
    assert sid["mass"] == pytest.approx(model.total_mass(), rel=1e-9)
    mdcm0, mdcm1 = dense(sid["body"]["mdCM"], nq)
    assert mdcm0[:, 0] == pytest.approx((m[:, None] * r).sum(axis=0), rel=1e-12)
    shift = nodal_shapes(body, body.node_ids)[:, :, :3]  # (nq, n, 3)
    assert np.allclose(mdcm1[:, :, 0], np.einsum("n,jni->ij", m, shift), rtol=1e-12,
                       atol=1e-12 * m.sum())

    def inertia(r):
        x, y, z = r.T
        return np.array([np.sum(m * (y**2 + z**2)), np.sum(m * (x**2 + z**2)),
                         np.sum(m * (x**2 + y**2)), -np.sum(m * x * y), -np.sum(m * x * z),
                         -np.sum(m * y * z)])

    J0, J1 = dense(sid["body"]["J"], nq)
    scale = inertia(r)[:3].max()
    assert np.allclose(J0[:, 0], inertia(r), rtol=1e-12, atol=1e-12 * scale)
    h = 1e-6
    for k in (0, n_b, nq - 1):  # first-order J by central differences along mode k
        dJ = (inertia(r + h * shift[k]) - inertia(r - h * shift[k])) / (2 * h)
        assert np.allclose(J1[:, k, 0], dJ, rtol=1e-5, atol=1e-8 * scale)
    total = np.zeros((nq, nq))  # generalised force of the anchors' pulls: row k, column j
    for g, items in anchors.items():
        for p, direction in items:
            node = sid["nodes"][list(pos).index(p)]
            assert node["phi"]["order"] == 1
            total += body.tensions[g] * np.einsum("i,ijk->kj", direction,
                                                  dense(node["phi"], nq)[1])
    assert np.allclose(total, np.tensordot(body.tensions, body.K_G, axes=1), rtol=1e-12,
                       atol=1e-12 * np.abs(body.K).max())


DRIVER = r"""
#include <stdarg.h>
#include <stdio.h>
#include "ModelicaUtilities.h"
void ModelicaFormatMessage(const char *string, ...) {
    va_list args;
    va_start(args, string);
    vfprintf(stderr, string, args);
    va_end(args);
}
#include "ReadSID_C.h"
static void dump(const char *name, taylor t) {
    int i;
    printf("%s %d %d %d\n", name, t.nrow, t.ncol, t.nq);
    for (i = 0; i < t.nrow * t.ncol; i++) printf("%.17g ", t.M0[i]);
    printf("\n");
    for (i = 0; i < t.nrow * t.nq * t.ncol; i++) printf("%.17g ", t.M1[i]);
    printf("\n");
}
int main(int argc, char **argv) {
    SID_Data *sid = (SID_Data *)SIDFileConstructor_C(argv[1]);
    int n;
    printf("size %d %d %.17g\n", sid->numNodes, sid->numModes, sid->mass);
    for (n = 0; n < sid->numNodes; n++) {
        printf("node %d\n", sid->nodes[n].id);
        dump("psi", sid->nodes[n].psi);
        dump("AP", sid->nodes[n].AP);
    }
    dump("mdCM", sid->mdCM); dump("J", sid->J); dump("Me", sid->Me); dump("Ke", sid->Ke);
    return 0;
}
"""


def mirror_file(path: str, into: Path) -> Path:
    """A file of the fetched EMBS_ModelicaLib mirror (a bare git directory), or skip."""
    if shutil.which("git") is None or not MIRROR.is_dir():
        pytest.skip(f"no git or no EMBS_ModelicaLib mirror at {MIRROR} (fetch "
                    "github:vwaurich/EMBS_ModelicaLib to run this check)")
    rev, _, name = path.partition(":")
    shown = subprocess.run(["git", f"--git-dir={MIRROR}", "show", f"{rev}:{name}"],
                           capture_output=True)
    if shown.returncode:
        pytest.skip(f"{path} not in the mirror: {shown.stderr.decode()[:200]}")
    out = into / Path(name).name
    out.write_bytes(shown.stdout)
    return out


def test_the_embslib_c_reader_reads_our_file(exported, tmp_path):
    """EMBSlib's C reader (compiled here from the fetched mirror, not kept in the project)
    reads our file: counts, node ids, mass, J, mdCM and AP first-order terms in its
    ``M1[mode][row][col]`` storage, and Ke/Me without mirroring (both triangles)."""
    _, body, pos, _, _, path = exported
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.skip("no C compiler (gcc/cc) to build the EMBSlib reader")
    for name in ("ReadSID_C.h", "ModelicaUtilities.h"):
        mirror_file(f"HEAD:EMBSlib/Resources/Include/{name}", tmp_path)
    (tmp_path / "driver.c").write_text(DRIVER)
    exe = tmp_path / "readsid"
    # the 2020 reader relies on C89 leniency (implicit declarations): compile it as such
    built = subprocess.run([gcc, "-std=gnu89", "-w", "-O1", "-o", str(exe),
                            str(tmp_path / "driver.c"), "-lm"], capture_output=True, text=True)
    if built.returncode:
        pytest.skip(f"the EMBSlib reader does not compile here: {built.stderr[:300]}")
    run = subprocess.run([str(exe), str(path)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-500:]
    lines = run.stdout.splitlines()
    nq = body.size
    n_nodes, n_modes, mass = lines[0].split()[1:]
    assert (int(n_nodes), int(n_modes)) == (len(pos), nq)
    assert float(mass) == pytest.approx(body.node_mass.sum(), rel=1e-14)
    blocks, ids, at = {}, [], 1
    while at < len(lines):
        head = lines[at].split()
        if head[0] == "node":
            ids.append(int(head[1]))
            at += 1
            continue
        values = [np.array(lines[at + i].split(), float) for i in (1, 2)]
        blocks.setdefault(head[0], []).append((tuple(map(int, head[1:])), *values))
        at += 3
    assert ids == list(body.node_ids[pos])
    (shape, Ke0, _), = blocks["Ke"]
    assert shape == (nq, nq, nq)
    assert np.allclose(Ke0.reshape(nq, nq), 0.5 * (body.K + body.K.T), rtol=1e-14, atol=0)
    assert np.allclose(blocks["Me"][0][1].reshape(nq, nq), 0.5 * (body.M + body.M.T),
                       rtol=1e-14, atol=0)
    m, r = body.node_mass, body.xyz
    x, y, z = r.T
    J = np.array([np.sum(m * (y**2 + z**2)), np.sum(m * (x**2 + z**2)),
                  np.sum(m * (x**2 + y**2)), -np.sum(m * x * y), -np.sum(m * x * z),
                  -np.sum(m * y * z)])
    assert blocks["J"][0][0] == (6, 1, nq)
    assert np.allclose(blocks["J"][0][1], J, rtol=1e-12, atol=1e-12 * J.max())
    shift = nodal_shapes(body, body.node_ids)[:, :, :3]
    mdcm1 = blocks["mdCM"][0][2].reshape(nq, 3)  # M1[mode][row][col]
    assert np.allclose(mdcm1, np.einsum("n,jni->ji", m, shift), rtol=1e-12,
                       atol=1e-12 * m.sum())
    for (_, psi0, _), (_, _, ap1) in zip(blocks["psi"], blocks["AP"], strict=True):
        psi = psi0.reshape(3, nq)
        ap1 = ap1.reshape(nq, 3, 3)
        assert all(np.allclose(ap1[j], skew(psi[:, j]), rtol=1e-14, atol=0)
                   for j in range(nq))


@pytest.mark.parametrize("name", ["76b56fc:EMBSlib/Resources/Data/cartopPragV32.SID_FEM",
                                  "HEAD:EMBSlib/Resources/Data/balken1m.SID_FEM"])
def test_read_sid_reads_the_reference_files(name, tmp_path):
    """Our reader takes the reference files themselves (from the mirror): counts, node
    ids, J 6x1, and the ``Eigen Mode k : f Hz`` names against the frequencies of their
    Ke, Me (Me given as a unit matrix, structure 4)."""
    from catenary_io.sid import read_sid

    sid = read_sid(mirror_file(name, tmp_path))
    assert len(sid["nodes"]) == sid["header"]["nodes"]
    assert sid["refmod"]["nelastq"] == sid["header"]["modes"]
    assert sid["J"]["m0"].shape == (6, 1)
    lam = la.eigh(sid["Ke"]["m0"], sid["Me"]["m0"], eigvals_only=True)
    assert np.allclose(np.sqrt(lam) / (2 * np.pi), sid["refmod"]["hz"], atol=1e-3)
