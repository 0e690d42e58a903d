"""Small canonical lines built through the real survey -> model path, for solver tests."""

from __future__ import annotations

import math

from catenary_io.library import Conductor, Library, builtin_library
from catenary_io.mesh import build_model
from catenary_io.survey import PointRow, Survey, WireRow


def conductor(name="TEST", mu=1.35, EI=195.0, area=150e-6, E=120e9, alpha=17e-6):
    return Conductor(name, "contact_wire", "test", area, mu, E, alpha, EI, "test conductor")


def straight_wire(length=100.0, tension=10e3, h=0.5, gravity=0.0, cond=None, points=(),
                  end="tension"):
    """One wire from x = 0 (anchor) to x = length ('tension' or 'anchor' end) at z = 0.

    ``points``: extra (x, role) survey points along it (e.g. for a point load node).
    """
    cond = cond or conductor()
    lib = builtin_library().merged(Library({cond.name: cond}, {}))
    pts = [PointRow("W", 0.0, 0.0, 0.0, "anchor")]
    pts += [PointRow("W", float(x), 0.0, 0.0, role) for x, role in points]
    pts += [PointRow("W", float(length), 0.0, 0.0, end)]
    survey = Survey("wire", [WireRow("W", "S1", "contact_wire", cond.name, tension)], pts,
                    library=lib, element_length=h, gravity=gravity)
    return build_model(survey)


def catenary_sag(length, tension, mu_g_ref, EA):
    """Mid-span sag of an elastic catenary (Irvine), for the straight-wire model above.

    The model's wire is stress-free at L0 = L / (1 + T / EA) with weight mu g per
    reference length, i.e. w0 = mu g L / L0 per unstretched length; H = T (the balance
    weight pulls horizontally). Returns (span after loading, mid-span sag).
    """
    L0 = length / (1 + tension / EA)
    w0 = mu_g_ref * length / L0
    H = tension
    V = w0 * L0 / 2
    s = L0 / 2

    def x(s):
        return H * s / EA + H / w0 * (math.asinh(V / H) - math.asinh((V - w0 * s) / H))

    z = w0 * s / EA * (V / w0 - s / 2) + H / w0 * (
        math.sqrt(1 + (V / H) ** 2) - math.sqrt(1 + ((V - w0 * s) / H) ** 2))
    return 2 * x(L0 / 2), z


@__import__("functools").cache
def en50318_body(fmax: float = 20.0):
    """The form-found 3-span EN 50318 line (0.5 m elements) and its Craig-Bampton body
    (interface: vertical DOF at supports, steady arms and a mid-span contact-wire node;
    modes to 2.5 fmax): ``(model, static, body, load_node)``, built once per session."""
    import numpy as np

    from catenary_io.design import generate
    from catenary_io.presets import en50318
    from solvers.formfinding import form_find
    from solvers.reduction import craig_bampton, interface_dofs

    ff = form_find(build_model(generate(en50318(3).with_changes(element_length=0.5))))
    model, static = ff.model, ff.static
    pts = model.points
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    cw = model.wire_nodes(model.wire_index("S1.CW"))
    x = model.nodes.xyz[model.nodes.index(cw), 0]
    load_node = int(cw[np.argmin(np.abs(x - 90.0))])  # mid-span of the second span
    body = craig_bampton(model, static, interface_dofs(model, np.append(sup, load_node), (2,)),
                         2.5 * fmax)
    return model, static, body, load_node


def nastran_files(model, static, folder):
    """What a Nastran user has for ``model`` at equilibrium ``static``: KGG assembled before
    any load (the textbook elastic truss/beam matrix at the GRID geometry) and MGG, in
    g-set order (grid id, six components) as OP4, the SOL 106 OP2 and the deck. Returns
    ``(kgg.op4, sol106.op2, line.bdf)``."""
    import numpy as np

    from catenary_io.bdf import write_deck
    from catenary_io.op2 import write_op2
    from catenary_io.op4 import write_op4
    from solvers.assembly import _two_node_matrix, prepare

    asm = prepare(model)
    d = asm.X[asm.ends[:, 1]] - asm.X[asm.ends[:, 0]]
    L = np.linalg.norm(d, axis=1)
    e = d / L[:, None]
    k = np.where(np.isnan(asm.dropper_stiffness), asm.axial_rigidity / L, asm.dropper_stiffness)
    K_el = (_two_node_matrix(asm, k[:, None, None] * e[:, :, None] * e[:, None, :])
            + asm.K_bend + asm.K_spring).tocsr()
    order = np.argsort(model.nodes.ids, kind="stable")
    g = (6 * order[:, None] + np.arange(6)[None, :]).reshape(-1)  # g-set row -> our DOF
    write_op4(folder / "kgg.op4", {"KGG": K_el[g][:, g], "MGG": asm.M[g][:, g]})
    write_op2(folder / "sol106.op2", static)
    return folder / "kgg.op4", folder / "sol106.op2", write_deck(model, folder / "line.bdf",
                                                                  "sol106")
