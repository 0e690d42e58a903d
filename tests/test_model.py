"""Construction-time checks of the model: each names the offending entity; its arrays are
read-only and edits give new models."""

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from catenary_io.errors import ModelError
from catenary_io.library import builtin_library
from catenary_io.model import (
    Constraints,
    Elements,
    Forces,
    Model,
    Nodes,
    PointMasses,
    Springs,
    SurveyPoints,
    Wire,
)


def tiny(**changes):
    lib = builtin_library()
    parts = dict(
        name="tiny",
        nodes=Nodes([1, 2, 3], [[0, 0, 5], [1, 0, 5], [2, 0, 5]]),
        elements=Elements([1, 2], [[1, 2], [2, 3]], [0, 0]),
        wires=(Wire("CW", "contact_wire", "S1", "AC-100-Cu", 10e3),),
        conductors={"AC-100-Cu": lib.conductors["AC-100-Cu"]},
        constraints=Constraints([1, 3], [[1, 1, 1, 1, 0, 0], [0, 1, 1, 1, 0, 0]]),
        forces=Forces([3], [[10e3, 0, 0]], [0]),
    )
    parts.update(changes)
    return Model(**parts)


def problems(**changes):
    with pytest.raises(ModelError) as err:
        tiny(**changes)
    return [str(p) for p in err.value.problems]


def test_valid_model_and_derived_quantities():
    m = tiny()
    assert m.is_planar
    assert np.allclose(m.element_lengths(), [1, 1])
    assert m.total_mass() == pytest.approx(2 * 0.889)
    assert list(m.wire_nodes(0)) == [1, 2, 3]
    assert m.replace(name="other").name == "other"


def test_duplicate_node_ids():
    msgs = problems(nodes=Nodes([1, 1, 3], [[0, 0, 5], [1, 0, 5], [2, 0, 5]]))
    assert any("node id 1 is used more than once" in m for m in msgs)


def test_nan_coordinates():
    msgs = problems(nodes=Nodes([1, 2, 3], [[0, 0, 5], [np.nan, 0, 5], [2, 0, 5]]))
    assert any("node 2" in m and "not finite" in m for m in msgs)


def test_dangling_element_node():
    msgs = problems(elements=Elements([1, 2], [[1, 2], [2, 9]], [0, 0]))
    assert any("element 2 (wire CW)" in m and "node that does not exist" in m for m in msgs)


def test_zero_length_element():
    msgs = problems(nodes=Nodes([1, 2, 3], [[0, 0, 5], [0, 0, 5], [2, 0, 5]]))
    assert any("element 1 (wire CW): has zero length" in m for m in msgs)


def test_unknown_conductor_and_negative_tension():
    msgs = problems(wires=(Wire("CW", "contact_wire", "S1", "NOPE", -5.0),))
    assert any("conductor 'NOPE' is not defined" in m for m in msgs)
    assert any("tension -5.0 N" in m for m in msgs)


def test_non_positive_area():
    bad = dataclasses.replace(builtin_library().conductors["AC-100-Cu"], area=0.0)
    msgs = problems(conductors={"AC-100-Cu": bad})
    assert any("conductor AC-100-Cu" in m and "area must be positive" in m for m in msgs)


def test_floating_part_is_named():
    nodes = Nodes([1, 2, 3, 4, 5], [[0, 0, 5], [1, 0, 5], [2, 0, 5], [0, 0, 7], [1, 0, 7]])
    wires = (Wire("CW", "contact_wire", "S1", "AC-100-Cu", 10e3),
             Wire("MW", "messenger_wire", "S1", "AC-100-Cu", 10e3))
    msgs = problems(nodes=nodes, wires=wires,
                    elements=Elements([1, 2, 3], [[1, 2], [2, 3], [4, 5]], [0, 0, 1]))
    assert any("node 4" in m and "not connected to any support" in m and "wire MW" in m
               for m in msgs)


def test_unused_node_and_spring_reference():
    nodes = Nodes([1, 2, 3, 4], [[0, 0, 5], [1, 0, 5], [2, 0, 5], [9, 9, 9]])
    msgs = problems(nodes=nodes)
    assert any("node 4: is not connected to any element" in m for m in msgs)
    msgs = problems(springs=Springs([7], [[0, 0, 1e4]], ["support"], ["x"]))
    assert any("spring" in m and "node 7" in m for m in msgs)


def test_dropper_must_be_one_element():
    wires = (Wire("D1", "dropper", "S1", "AC-100-Cu", 0.0),)
    msgs = problems(wires=wires, forces=Forces([3], [[1, 0, 0]], [0]))
    assert any("a dropper is one element, found 2" in m for m in msgs)


def every_table():
    """``tiny`` with every optional table filled and unstressed lengths."""
    return tiny(masses=PointMasses([2], [1.5], ["clamp"], ["CW:clamp"]),
                springs=Springs([2], [[0, 0, 1e4]], ["support"], ["CW:support"], [[0, 0, 0.01]]),
                points=SurveyPoints([1, 2], [0, 0], [[0, 0, 5], [1, 0, 5]], ["anchor", "support"],
                                    ["a", "b"], ["", ""], [np.nan, np.nan]),
                unstressed_length=[0.999, 0.999])


def model_arrays(model):
    """``{'table.field': array}`` for every array the model and its tables hold."""
    found = {}
    for f in dataclasses.fields(model):
        value = getattr(model, f.name)
        if isinstance(value, np.ndarray):
            found[f.name] = value
        elif dataclasses.is_dataclass(value):
            found.update({f"{f.name}.{g.name}": getattr(value, g.name)
                          for g in dataclasses.fields(value)
                          if isinstance(getattr(value, g.name), np.ndarray)})
    return found


def test_every_array_of_a_model_refuses_an_in_place_write():
    arrays = model_arrays(every_table())
    assert set(arrays) == {  # a new array field must be added here (and be read-only)
        "nodes.ids", "nodes.xyz", "elements.ids", "elements.nodes", "elements.wire",
        "points.node", "points.wire", "points.xyz", "points.role", "points.joint",
        "points.component", "points.mass", "masses.node", "masses.mass", "masses.kind",
        "masses.label", "springs.node", "springs.stiffness", "springs.role", "springs.label",
        "springs.offset", "constraints.node", "constraints.dofs", "forces.node",
        "forces.vector", "forces.wire", "gravity", "unstressed_length"}
    for name, a in arrays.items():
        assert not a.flags.writeable, name
        with pytest.raises(ValueError, match="assignment destination is read-only"):
            a[0] = a[0]
        with pytest.raises(ValueError, match="read-only"):
            a.reshape(-1)[:1] = a.reshape(-1)[:1]  # nor through a view of it
    m = every_table()
    with pytest.raises(ValueError, match="read-only"):
        m.nodes.xyz[:, 2] += 1.0
    with pytest.raises(ValueError, match="read-only"):
        np.multiply(m.unstressed_length, 2.0, out=m.unstressed_length)


@pytest.mark.parametrize("copied", [lambda m: pickle.loads(pickle.dumps(m)), copy.deepcopy],
                         ids=["pickle", "deepcopy"])
def test_a_pickled_or_deep_copied_model_keeps_its_arrays_read_only(copied):
    m = every_table()
    other = copied(m)  # how a worker process gets its model
    arrays = model_arrays(other)
    assert len(arrays) == 28 and not any(a.flags.writeable for a in arrays.values())
    for name, a in model_arrays(m).items():
        np.testing.assert_array_equal(arrays[name], a, err_msg=name)


def test_the_callers_arrays_stay_writable_and_cannot_change_the_model():
    xyz = np.array([[0.0, 0, 5], [1, 0, 5], [2, 0, 5]])
    ends = np.array([[1, 2], [2, 3]])
    lengths = np.array([0.999, 0.999])
    m = tiny(nodes=Nodes([1, 2, 3], xyz), elements=Elements([1, 2], ends, [0, 0]),
             unstressed_length=lengths)
    xyz[1, 2] = 4.0  # the caller's arrays are theirs: writable, and not the model's
    ends[1] = [3, 2]
    lengths[:] = 5.0
    assert m.nodes.xyz[1, 2] == 5.0
    assert m.elements.nodes[1].tolist() == [2, 3]
    assert m.unstressed_length.tolist() == [0.999, 0.999]


def test_another_models_arrays_are_shared_not_copied():
    m = every_table()
    moved = Nodes(m.nodes.ids, m.nodes.xyz + [0, 0, 1])
    assert np.shares_memory(moved.ids, m.nodes.ids)
    other = m.replace(nodes=moved)
    assert other.elements is m.elements and other.points is m.points


def test_replace_gives_a_new_model_and_leaves_the_old_one_unchanged():
    m = every_table()
    before = {name: a.copy() for name, a in model_arrays(m).items()}
    xyz = m.nodes.xyz.copy()
    xyz[1, 2] = 4.9
    other = m.replace(nodes=dataclasses.replace(m.nodes, xyz=xyz),
                      unstressed_length=m.unstressed_length * 1.001,
                      springs=dataclasses.replace(m.springs, offset=[[0, 0, 0.02]]))
    assert other is not m
    assert other.nodes.xyz[1, 2] == 4.9 and other.springs.offset[0, 2] == 0.02
    assert other.unstressed_length == pytest.approx([0.999999, 0.999999])
    for name, a in model_arrays(m).items():
        np.testing.assert_array_equal(a, before[name], err_msg=name)
    assert all(not a.flags.writeable for a in model_arrays(other).values())
    with pytest.raises(ModelError):  # and re-runs the checks
        m.replace(unstressed_length=[1.0, -1.0])
