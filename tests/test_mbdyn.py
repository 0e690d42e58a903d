"""MBDyn modal-element database (.fem) read the way MBDyn reads it.

``mbdyn_parse`` below is written from the rules of ``ReadModal`` in
``mbdyn/struct/modal.cc`` of MBDyn 1.7.3 (github alex-marinov/mbdyn, ``build/version``
1.7.3) and of the development branch (github Shimul-Baidya/MBDyn 59e50fa, a mirror of
GitLab's develop; Rahuldrabit/MBDyn's copy parses alike), independently of
``catenary_io.mbdyn``: one C++ input stream over the file;
the scan reads whole lines (``getline`` into char[BUFSIZ], 8192 bytes: a longer line
stops the parse), skips every line but those starting ``** RECORD GROUP k`` and stops at
``** END OF FILE``; a group's values are then read with ``>>`` (blank-separated, across
lines) right after its header line, except that group 1 discards one line before its
counts and group 8 reads one line (empty or ``**``) before each mode and the rest of the
mode's last line after it; 1.7.3 stops at any group above 13. What MBDyn does with the
groups (inertia invariants summed over group 11's nodes; group 12 the rigid-body mass,
centre of mass and inertia about it) is the manual's ``modal-fem-format.tex``. MBDyn
itself runs the files in tests/test_mbdyn_run.py.
"""

import itertools
import re

import numpy as np
import pytest
import scipy.linalg as la
from hypothesis import given
from hypothesis import strategies as st

from catenary_io.errors import InputError
from catenary_io.mbdyn import fem_outline, main_input, read_mbdyn_fem, write_mbdyn_fem
from tests.fuzz import FUZZ, byte_mutation, refused_or_valid, text_mutation
from tests.lines import en50318_body, straight_wire

FMAX = 20.0
BUFSIZ = 8192
CXX_DOUBLE = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"  # what >> into a double takes
CXX_DOUBLES = re.compile(f"{CXX_DOUBLE}(?: {CXX_DOUBLE})*")
WORD = re.compile(r"\S+")


class CxxStream:
    """A C++ ``std::istream`` over ``text``: ``getline`` and ``>>``."""

    def __init__(self, text):
        self.text, self.pos = text, 0

    def getline(self):
        if self.pos >= len(self.text):
            return None
        end = self.text.find("\n", self.pos)
        end = len(self.text) if end < 0 else end
        line, self.pos = self.text[self.pos:end], end + 1
        assert len(line) < BUFSIZ, "a line MBDyn reads whole overflows char[BUFSIZ]"
        return line

    def words(self, k):
        got = list(itertools.islice(WORD.finditer(self.text, self.pos), k))
        assert len(got) == k, "the file ends inside a record group"
        self.pos = got[-1].end()
        return [m.group() for m in got]

    def doubles(self, k):
        w = self.words(k)
        assert CXX_DOUBLES.fullmatch(" ".join(w)), f"not a number where MBDyn reads one: " \
            f"{next(x for x in w if not re.fullmatch(CXX_DOUBLE, x))!r}"
        return np.array(w, float)

    def unsigned(self, k):
        w = self.words(k)
        assert all(re.fullmatch(r"\d+", x) for x in w), f"not a count: {w}"
        return [int(x) for x in w]


def mbdyn_parse(text):
    """``(groups {k: values}, order [k], skipped lines)`` as MBDyn reads ``text``."""
    s = CxxStream(text)
    groups, order, skipped = {}, [], []
    while (line := s.getline()) is not None and not line.startswith("** END OF FILE"):
        if not line.startswith("** RECORD GROUP "):
            skipped.append(line)
            continue
        k = int(re.match(r"\s*[+-]?\d+", line[len("** RECORD GROUP "):]).group())
        assert k not in groups and (k == 1 or 1 in groups), f"record group {k} out of order"
        assert 1 <= k <= 13, f"MBDyn 1.7.3 stops at record group {k} (unhandled)"
        order.append(k)
        if k == 1:
            groups[1] = {"discarded": s.getline(), "rev": s.words(1)[0]}
            n, normal, attached, constraint, rejected = s.unsigned(5)
            r = normal + attached + constraint - rejected
            groups[1].update(n=n, modes=r, rejected=rejected)
        elif k == 2:
            groups[2] = s.words(n)
        elif k in (3, 4):
            groups[k] = s.doubles(r)
        elif k in (5, 6, 7):
            groups[k] = s.doubles(n)
        elif k == 8:
            modes = []
            for _ in range(rejected + r):
                sep = s.getline()
                assert sep == "" or sep.startswith("**"), f"mode separator {sep[:30]!r}"
                modes.append(s.doubles(6 * n).reshape(n, 6))
                assert s.getline().strip() == "", "values left on a mode's last line"
            groups[8] = np.array(modes[rejected:])
        elif k in (9, 10, 13):
            groups[k] = s.doubles(r * r).reshape(r, r)
        elif k == 11:
            groups[11] = s.doubles(6 * n).reshape(n, 6)
        elif k == 12:
            v = s.doubles(13)
            groups[12] = (v[0], v[1:4], v[4:].reshape(3, 3))
    return groups, order, skipped


@pytest.fixture(scope="module")
def reduced():
    model, _, body, load_node = en50318_body(FMAX)
    pos = np.union1d(np.arange(0, len(model.nodes), 7), body.interface_dofs // 6)
    return model, body, load_node, model.nodes.ids[pos], body.xyz[pos]


@pytest.fixture(scope="module")
def exported(reduced, tmp_path_factory):
    _, body, _, nodes, xyz = reduced
    path = write_mbdyn_fem(tmp_path_factory.mktemp("mbdyn") / "line.fem", body, nodes, xyz,
                           damping=body.rayleigh_damping(0.02), title="test")
    return path, mbdyn_parse(path.read_text())


def body_inertia(body):
    """Mass, centre of mass and inertia about it of the nodal masses, by way of the
    inertia about the origin and the parallel-axis theorem."""
    m, x = body.node_mass, body.xyz
    mass = m.sum()
    c = (m[:, None] * x).sum(axis=0) / mass
    J_o = sum(mi * (xi @ xi * np.eye(3) - np.outer(xi, xi)) for mi, xi in zip(m, x, strict=True))
    return mass, c, J_o - mass * (c @ c * np.eye(3) - np.outer(c, c))


def test_mbdyn_reads_every_value_where_the_file_has_it(reduced, exported):
    _, body, _, nodes, _ = reduced
    path, (groups, order, skipped) = exported
    assert order == list(range(1, 14))  # no group 19: 1.7.3 would stop there
    # every line MBDyn skips is a comment or blank: no count or value went unread, and
    # no comment sits where MBDyn reads a number (the parse would have failed)
    assert all(line == "" or line.startswith("**") for line in skipped)
    assert groups[1]["discarded"].startswith("**") and groups[1]["rev"] == "REV0"
    assert groups[1]["modes"] == body.size and groups[1]["rejected"] == 0
    labels = np.array(groups[2], int)
    assert np.array_equal(labels[: len(nodes)], nodes)  # the nodes asked for first
    assert path.read_text().endswith("** END OF FILE\n")


def test_inertia_groups_are_the_bodys_nodal_masses(reduced, exported):
    _, body, _, _, _ = reduced
    _, (groups, _, _) = exported
    labels = np.array(groups[2], int)
    node_pos = {int(i): p for p, i in enumerate(body.node_ids)}
    pos = np.array([node_pos[i] for i in labels])
    # group 11 lists every node that carries mass, with its mass
    assert set(np.flatnonzero(body.node_mass > 0)) <= set(pos)
    lumped = groups[11]
    assert np.array_equal(lumped[:, 0], body.node_mass[pos])
    assert np.array_equal(lumped[:, 1], lumped[:, 0]) and np.array_equal(lumped[:, 2],
                                                                         lumped[:, 0])
    assert not lumped[:, 3:].any()
    xyz = np.column_stack([groups[5], groups[6], groups[7]])
    assert np.array_equal(xyz, body.xyz[pos])
    mass, c, J = body_inertia(body)
    got_mass, got_c, got_J = groups[12]
    assert got_mass == pytest.approx(mass, rel=1e-12)
    np.testing.assert_allclose(got_c, c, rtol=0, atol=1e-12 * np.abs(body.xyz).max())
    np.testing.assert_allclose(got_J, J, rtol=0, atol=1e-10 * np.abs(J).max())
    assert np.array_equal(got_J, got_J.T)
    # what MBDyn sums from group 11 for a moving modal node: the first-order coupling
    # sum_i m_i phi_i (its invariant 3) equals the whole body's, from the basis itself
    inv3 = np.einsum("n,knc->ck", lumped[:, 0], groups[8][:, :, :3])
    want = np.zeros((3, body.size))
    node, comp = np.divmod(body.free_dofs, 6)
    t = comp < 3
    np.add.at(want, comp[t], body.node_mass[node[t], None] * body.basis[t])
    np.testing.assert_allclose(inv3, want, rtol=0, atol=1e-10 * np.abs(want).max())


def test_frequencies_of_groups_9_and_10_are_the_bodys(reduced, exported):
    _, body, _, _, _ = reduced
    _, (groups, _, _) = exported
    M, K = groups[9], groups[10]
    assert np.array_equal(M, M.T) and np.array_equal(K, K.T)  # MBDyn warns otherwise
    lam = la.eigh(K, M, eigvals_only=True)
    f = np.sign(lam) * np.sqrt(np.abs(lam)) / (2 * np.pi)
    want = body.frequencies()
    np.testing.assert_allclose(f, want, rtol=0, atol=1e-9 * want.max())


def test_library_reader_agrees_with_the_mbdyn_rules(reduced, exported):
    _, body, _, _, _ = reduced
    path, (groups, _, _) = exported
    back = read_mbdyn_fem(path)
    assert back["header"] == {"revision": "REV0", "nodes": len(groups[2]),
                              "normal": body.size, "attachment": 0, "constraint": 0,
                              "rejected": 0}
    assert np.array_equal(back["nodes"], np.array(groups[2], int))
    assert np.array_equal(back["shapes"], groups[8])
    for key, k in (("M", 9), ("K", 10), ("D", 13), ("lumped_mass", 11), ("q0", 3)):
        assert np.array_equal(back[key], groups[k])
    assert back["inertia"]["mass"] == groups[12][0]
    assert np.array_equal(back["inertia"]["J"], groups[12][2])


def test_clamped_export_and_other_tensions(reduced, tmp_path):
    _, body, _, nodes, xyz = reduced
    tensions = 0.8 * body.tensions
    path = write_mbdyn_fem(tmp_path / "clamped.fem", body, nodes, xyz, tensions=tensions,
                           all_masses=False, title="x\n** RECORD GROUP 19, injected")
    groups, order, _ = mbdyn_parse(path.read_text())
    assert order == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12]  # rigid-body inertia only
    assert np.array_equal(np.array(groups[2], int), nodes)
    assert groups[12][0] == pytest.approx(body.node_mass.sum(), rel=1e-12)
    lam = la.eigh(groups[10], groups[9], eigvals_only=True)
    want = body.frequencies(tensions)
    np.testing.assert_allclose(np.sqrt(lam) / (2 * np.pi), want, rtol=0,
                               atol=1e-9 * want.max())
    assert not np.allclose(want, body.frequencies(), rtol=1e-3)


def test_reader_rejects_what_mbdyn_rejects(reduced, tmp_path):
    _, body, _, nodes, xyz = reduced
    keep = nodes[:3]
    text = write_mbdyn_fem(tmp_path / "small.fem", body, keep, xyz[:3],
                           all_masses=False).read_text()
    # the review's finding: a comment where MBDyn reads the values
    bad = tmp_path / "comment.fem"
    bad.write_text(text.replace("** RECORD GROUP 10, MODAL STIFFNESS MATRIX\n",
                                "** RECORD GROUP 10, MODAL STIFFNESS MATRIX\n** per unit\n"))
    with pytest.raises(InputError, match="record group 10.*no comment here") as info:
        read_mbdyn_fem(bad)
    assert info.value.line == text.splitlines().index(
        "** RECORD GROUP 10, MODAL STIFFNESS MATRIX") + 2
    # a group 1.7.3 does not know
    bad.write_text(text.replace("**\n** END OF FILE", "** RECORD GROUP 19, X\n1\n1\n"))
    with pytest.raises(InputError, match="record group 19: MBDyn 1.7.3 reads"):
        read_mbdyn_fem(bad)
    # a value too many: MBDyn would skip it in silence
    bad.write_text(text.replace("** RECORD GROUP 5, NODAL X COORDINATES\n",
                                "** RECORD GROUP 5, NODAL X COORDINATES\n1.0\n"))
    with pytest.raises(InputError, match="more than record group 5"):
        read_mbdyn_fem(bad)


def test_normal_coordinates_are_the_same_body(reduced, tmp_path):
    _, body, load_node, nodes, xyz = reduced
    D = body.rayleigh_damping(0.02)
    path = write_mbdyn_fem(tmp_path / "normal.fem", body, nodes, xyz, damping=D,
                           coordinates="normal")
    groups, order, _ = mbdyn_parse(path.read_text())
    assert order == list(range(1, 14))
    M, K, C = groups[9], groups[10], groups[13]
    # diagonal exactly, as MBDyn checks (it prints a note for any off-diagonal term)
    for A in (M, K, C):
        assert not (A - np.diag(np.diag(A))).any()
    assert np.array_equal(np.diag(M), np.ones(body.size))
    want = body.frequencies()
    np.testing.assert_allclose(np.sqrt(np.diag(K)) / (2 * np.pi), want, rtol=1e-12)
    # Rayleigh damping a M + b K is a + b w^2 on each mass-normalised mode
    a, b = np.linalg.lstsq(np.column_stack([np.ones(body.size), np.diag(K)]), np.diag(C),
                           rcond=None)[0]
    np.testing.assert_allclose(np.diag(C), a + b * np.diag(K), rtol=1e-9)
    # the shapes are the body's modes at the nodes: the body's eigenvectors through its
    # basis, up to each mode's sign (mass-normalised: the same length)
    lam, V = la.eigh((body.K + body.K.T) / 2, (body.M + body.M.T) / 2)  # as written
    node_pos = {int(i): p for p, i in enumerate(body.node_ids)}
    k = node_pos[load_node]
    rows = np.searchsorted(body.free_dofs, 6 * k + np.array([0, 2]))  # x, z: in plane
    want_shape = (body.basis[rows] @ V).T  # (r, 2)
    got = groups[8][:, list(nodes).index(load_node), [0, 2]]
    sign = np.sign(np.sum(got * want_shape, axis=1))
    np.testing.assert_allclose(got, sign[:, None] * want_shape, rtol=0,
                               atol=1e-8 * np.abs(want_shape).max())


def test_main_input_cards(reduced, exported, tmp_path):
    _, body, load_node, nodes, _ = reduced
    path, (groups, _, _) = exported
    outline = fem_outline(path)
    assert outline["modes"] == body.size and outline["groups"] == frozenset(range(1, 14))
    assert outline["nodes"] == groups[2]
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    x0 = np.array([10.0, 20.0, 0.5])
    cards = main_input(path, modal_node=7, interface=[load_node, int(nodes[0])],
                       position=x0, orientation=R, file_name="line.fem")
    assert cards.interface == {load_node: 8, int(nodes[0]): 9}
    assert (cards.structural_nodes, cards.joints) == (3, 1)
    node_cards = [c for c in cards.nodes.split(";") if c.strip()]
    words = [[w.strip() for w in c.split(",")] for c in node_cards]
    assert [w[:2] for w in words] == [["structural: 7", "modal"], ["structural: 8", "static"],
                                      ["structural: 9", "static"]]
    p = list(body.node_ids).index(load_node)
    np.testing.assert_allclose(np.array(words[1][2:5], float), x0 + R @ body.xyz[p],
                               rtol=0, atol=1e-12)
    assert words[1][5:15] == ["matr"] + [f"{v:.16e}".replace("0.0000000000000000e+00", "0")
                                         for v in R.ravel()] and words[0][-2:] == ["null"] * 2
    joint = " ".join(cards.elements.split())
    assert joint.startswith(f'joint: 1, modal, 7, {body.size}, from file, damping from file, '
                            f'"line.fem", 2 , "{load_node}", 8, null , "{nodes[0]}", 9, null;')
    clamped = main_input(path, interface={load_node: 3}, damping=(0.1, 0.002))
    assert clamped.modal_node is None and clamped.structural_nodes == 1
    assert "clamped, position, 0, 0, 0, orientation, eye," in clamped.elements
    assert f'rayleigh damping, 1.0000000000000001e-01, 2.0000000000000000e-03,\n    "{path}"' \
        in clamped.elements
    assert "single factor damping, 5.0000000000000000e-01," in main_input(
        path, damping=0.5).elements


def test_main_input_refuses_what_mbdyn_would(reduced, tmp_path):
    _, body, load_node, nodes, xyz = reduced
    bare = write_mbdyn_fem(tmp_path / "bare.fem", body, nodes[:3], xyz[:3], all_masses=False)
    text = bare.read_text()
    start = text.index("** RECORD GROUP 12")
    no_inertia = tmp_path / "no_inertia.fem"
    no_inertia.write_text(text[:start] + text[text.index("** END OF FILE"):])
    with pytest.raises(InputError) as info:
        main_input(no_inertia, modal_node=1, interface=[load_node])
    messages = [p.message for p in info.value.problems]
    assert any("neither record group 11 nor 12" in m for m in messages)
    assert any("no record group 13" in m for m in messages)  # damping from file
    assert any(f"FEM node {load_node} is not in the file" in m for m in messages)
    assert all(p.file == str(no_inertia) for p in info.value.problems)
    for bad in ({"orientation": np.diag([1.0, 1.0, -1.0])}, {"orientation": 2 * np.eye(3)},
                {"position": (0.0, np.nan, 0.0)}, {"damping": (-1.0, 0.0)},
                {"damping": "rayleigh"}, {"interface": {int(nodes[0]): 1, int(nodes[1]): 1}},
                {"file_name": 'a"b.fem'}):
        with pytest.raises(InputError):
            main_input(bare, **({"damping": None} | bad))


def small_body_file(path):
    """A small body's file at ``path`` (a 10 m wire, one interface DOF, every record
    group): the start of the property tests."""
    from solvers.reduction import craig_bampton, interface_dofs
    from solvers.statics import solve_static

    model = straight_wire(10.0, 10e3, h=1.0, gravity=9.81, points=((5.0, "dropper"),))
    mid = model.points.node[model.points.role == "dropper"]
    body = craig_bampton(model, solve_static(model), interface_dofs(model, mid, (2,)), 12.0)
    return write_mbdyn_fem(path, body, body.node_ids, body.xyz,
                           damping=body.rayleigh_damping(0.02))


@pytest.fixture(scope="module")
def small_fem(tmp_path_factory):
    return small_body_file(tmp_path_factory.mktemp("small") / "small.fem").read_text()


def refused_or_read(path):
    """The file through the reader and the outline: refused by both, or read by both with
    the invariants MBDyn needs (sizes agreeing with the header, finite numbers)."""
    got = refused_or_valid(read_mbdyn_fem, path, line=True)
    outline = refused_or_valid(fem_outline, path, line=True)
    if got is None:
        return
    assert outline is not None  # what the whole reader takes, the outline takes
    n, r = len(got["nodes"]), got["M"].shape[0]
    assert n >= 1 and r >= 1 and outline["modes"] == r and len(outline["nodes"]) == n
    shapes = {"xyz": (n, 3), "shapes": (r, n, 6), "M": (r, r), "K": (r, r), "q0": (r,),
              "qdot0": (r,)}
    for key, shape in shapes.items():
        assert got[key].shape == shape and np.all(np.isfinite(got[key])), key
    for key in ("D", "lumped_mass"):
        if got[key] is not None:
            assert np.all(np.isfinite(got[key])), key


@FUZZ
@given(data=st.data())
def test_damaged_text_is_refused_at_its_line(small_fem, tmp_path, data):
    path = tmp_path / "damaged.fem"
    path.write_text(data.draw(text_mutation(small_fem)), encoding="utf-8")
    refused_or_read(path)


@FUZZ
@given(data=st.data())
def test_damaged_bytes_are_refused_at_their_line(small_fem, tmp_path, data):
    path = tmp_path / "damaged.fem"
    path.write_bytes(data.draw(byte_mutation(small_fem.encode())))
    refused_or_read(path)


def test_reader_refuses_the_damage_fuzzing_found(small_fem, tmp_path):
    """One case per defect class the property tests and MBDyn's echo found."""
    import time

    path = tmp_path / "bad.fem"

    def refused(text, match):
        path.write_text(text)
        start = time.perf_counter()
        with pytest.raises(InputError, match=match) as info:
            read_mbdyn_fem(path)
        assert time.perf_counter() - start < 2.0 and info.value.line is not None
        return info.value

    lines = small_fem.splitlines(keepends=True)
    at = {k: next(i for i, s in enumerate(lines) if s.startswith(f"** RECORD GROUP {k},"))
          for k in (1, 5, 10, 11)}

    def edit(k, offset, new):  # replace the line ``offset`` after group k's header
        out = list(lines)
        out[at[k] + offset] = new
        return "".join(out)

    # a 200 000-digit token ending in a letter (the number pattern backtracked: minutes)
    refused(edit(5, 2, "1" + "9" * 200_000 + "x\n"), "is not a number")
    # beyond a double (C++ >> fails; float() gave inf)
    assert refused(edit(5, 2, "1e400\n"), "beyond the range of a double").line == at[5] + 3
    # unequal masses (MBDyn warns and takes the first), a negative one
    refused(edit(11, 1, "1.0 1.0 2.0 0 0 0\n"), "three equal masses")
    refused(edit(11, 1, "-1.0 -1.0 -1.0 0 0 0\n"), "no negative value")
    # an asymmetric stiffness matrix (MBDyn warns)
    row = lines[at[10] + 1].split()
    row[1] = "1.5"
    assert refused(edit(10, 1, " ".join(row) + "\n"), r"row 2, column 1 .* its mirror 1.5: a "
                   "symmetric matrix").line == at[10] + 3
    # no modes left after the rejected ones, a count past 32 bits
    refused(edit(1, 2, "REV0 11 3 0 0 3\n"), "MBDyn needs one of each")
    refused(edit(1, 2, "REV0 99999999999 3 0 0 0\n"), "is not a count")
    # an empty file: refused at line 1; a group missing: where MBDyn stops reading
    assert refused("", "not an MBDyn FEM file").line == 1
    head = small_fem.index("** RECORD GROUP 10")
    gone = refused(small_fem[:head], r"record group 10 \(MODAL STIFFNESS MATRIX\) is missing")
    assert gone.line == small_fem[:head].count("\n")
    # node labels beyond 64 bits are words (they crashed the int conversion)
    label = "9" * 30
    path.write_text(small_fem.replace("\n1 2 3 4 5 6\n", f"\n{label} 2 3 4 5 6\n"))
    assert list(read_mbdyn_fem(path)["nodes"][:2]) == [label, "2"]
