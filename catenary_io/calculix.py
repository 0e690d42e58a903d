"""CalculiX (ccx 2.20) input deck of a model, and its results read back.

The deck reproduces the model as the reference solver sees it, for a tool-against-tool
check:

* wires: B31 beams with a square section whose side ``a = sqrt(12 EI / EA)`` and modulus
  ``E = EA / a^2`` give exactly the model's EA and EI (CalculiX expands beams into bricks,
  where a square section is represented exactly); density ``mu / a^2``;
* droppers: T3D2 trusses on the wire nodes; each has its own material whose expansion
  coefficient gives its initial strain from the mean temperature of its two nodes;
* no point masses: ccx 2.20 rejects MASS elements on beam nodes in a perturbation
  frequency step (and *EQUATION ties to beam nodes lock them there), so a model with
  point masses is refused; compare on a model without them;
* unstressed lengths as initial strains through temperatures: ``dT = (L0 / L_ref - 1) /
  alpha`` on the nodes of each wire or dropper (all elements of a wire must share one
  strain: true unless form-finding changed wire lengths);
* step 1: *STATIC, NLGEOM with gravity (*DLOAD GRAV) and the anchor tensions (*CLOAD);
  step 2: *FREQUENCY as a PERTURBATION of step 1 (tangent with stress stiffening);
* planar models: uy, rx and rz fixed on every beam node, as the reference solver's x-z mode.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from catenary_io.atomic import write_text
from catenary_io.errors import FormatError, Problem
from catenary_io.model import Model
from catenary_io.results import ModesResult, StaticResult


def calculix_deck(model: Model, unstressed: np.ndarray, *, n_modes: int = 0,
                  f_max: float | None = None, increments: int = 4,
                  truss_wires: bool = False) -> str:
    """The .inp text (see the module docstring). ``unstressed``: L0 per element [m].

    ``truss_wires``: wires as T3D2 trusses (no bending), for a comparison of the string
    physics with a model whose EI is negligible in both tools.
    """
    strain = model.element_lengths() / unstressed - 1.0  # initial strain at the reference
    lines = _heading(model, "deck", "NWIRE")
    temps: dict[int, float] = {}  # node id -> temperature [K]
    sets = []
    for w_idx, w in enumerate(model.wires):
        if w.role != "dropper":
            cards, wire_temps = _wire_cards(model, w_idx, strain, truss_wires)
            lines += cards
            temps.update(wire_temps)
            sets.append(f"W{w_idx}")
    # droppers share the wire nodes (ccx 2.20 locks beam nodes tied by *EQUATION in a
    # perturbation frequency step); a dropper's initial strain then comes from its own
    # expansion coefficient times the mean temperature of its two wire nodes
    for k, e in enumerate(np.where(model.element_roles == "dropper")[0]):
        lines += _dropper_cards(model, e, f"D{k}", unstressed[e], strain[e], temps)
        sets.append(f"D{k}")
    if len(model.masses):
        raise FormatError(Problem("point masses cannot be written to a CalculiX frequency deck "
                                  "(ccx 2.20 rejects MASS elements on beam nodes in a "
                                  "perturbation step): remove them from both models"))
    next_el = int(model.elements.ids.max()) + 1
    lines += _constraints(model, next_el, translations_only=truss_wires, nset="NWIRE")
    lines.append("*INITIAL CONDITIONS, TYPE=TEMPERATURE")
    lines += [f"{node},0." for node in sorted(temps)]
    lines += ["*ELSET, ELSET=EGRAV"] + sets
    loads = _gravity_load(model.gravity, "EGRAV") + ["*TEMPERATURE"]
    loads += [f"{node},{t:.10g}" for node, t in sorted(temps.items())]
    lines += _static_step(model, loads, increments=increments, nset="NWIRE")
    lines += _frequency_step(n_modes, f_max)
    return "\n".join(lines) + "\n"


def _heading(model: Model, what: str, nset: str) -> list[str]:
    """The heading and the *NODE block of every node (the node set ``nset``)."""
    lines = [f"** catenary-toolkit: CalculiX {what} of {model.name}", "*HEADING", model.name,
             f"*NODE, NSET={nset}"]
    return lines + [f"{i},{x:.10g},{y:.10g},{z:.10g}" for i, (x, y, z) in
                    zip(model.nodes.ids, model.nodes.xyz, strict=True)]


def _element_line(model: Model, e: int) -> str:
    """The data line of element position ``e``: its id and its two nodes."""
    return f"{model.elements.ids[e]},{model.elements.nodes[e, 0]},{model.elements.nodes[e, 1]}"


def _material(name: str, E: float, density: float, alpha: float) -> list[str]:
    """A *MATERIAL ``M{name}``: modulus ``E`` [Pa] (Poisson 0.3), ``density`` [kg/m^3],
    expansion coefficient ``alpha`` [1/K]."""
    return [f"*MATERIAL, NAME=M{name}", "*ELASTIC", f"{E:.10g},0.3", "*DENSITY",
            f"{density:.10g}", "*EXPANSION", f"{alpha:.10g}"]


def _wire_cards(model: Model, w_idx: int, strain: np.ndarray,
                truss_wires: bool) -> tuple[list[str], dict[int, float]]:
    """The element set ``W{w_idx}`` of one wire with its material and section, and the
    temperature of its nodes [K] that gives it its initial strain (one for the wire)."""
    w = model.wires[w_idx]
    sel = np.where(model.elements.wire == w_idx)[0]
    c = model.conductors[w.conductor]
    eps = float(np.mean(strain[sel]))
    if np.max(np.abs(strain[sel] - eps)) > 1e-9:
        raise FormatError(Problem(f"wire {w.name}: elements with different initial strains "
                                  "cannot share nodal temperatures in a CalculiX deck"))
    name = f"W{w_idx}"
    lines = [f"*ELEMENT, TYPE={'T3D2' if truss_wires else 'B31'}, ELSET={name}"]
    lines += [_element_line(model, e) for e in sel]
    if truss_wires:
        area, E = c.area, c.youngs_modulus
        section = [f"*SOLID SECTION, ELSET={name}, MATERIAL=M{name}", f"{area:.10g}"]
    else:  # the square section of the model's EA and EI (module docstring)
        a = float(np.sqrt(12 * c.bending_stiffness / c.axial_stiffness))
        area, E = a**2, c.axial_stiffness / a**2
        section = [f"*BEAM SECTION, ELSET={name}, MATERIAL=M{name}, SECTION=RECT",
                   f"{a:.10g},{a:.10g}", "0.,1.,0."]
    alpha = max(c.thermal_expansion, 1e-6)
    lines += _material(name, E, c.mass_per_length / area, alpha) + section
    return lines, {int(node): -eps / alpha for node in model.elements.nodes[sel].reshape(-1)}


def _dropper_cards(model: Model, e: int, name: str, unstressed: float, strain: float,
                   temps: dict[int, float]) -> list[str]:
    """The T3D2 element set ``name`` of the dropper at element position ``e``, with its own
    material: the expansion coefficient that turns the mean of its nodes' ``temps`` into
    its initial ``strain``, the modulus that gives its stiffness k at ``unstressed`` [m]."""
    w = model.wires[model.elements.wire[e]]
    c = model.conductors[w.conductor]
    k_axial = w.stiffness if np.isfinite(w.stiffness) else None
    area = c.area
    E = (k_axial * unstressed / area) if k_axial else c.youngs_modulus
    mean_t = 0.5 * sum(temps.get(int(n_), 0.0) for n_ in model.elements.nodes[e])
    if abs(mean_t) < 1e-9:
        raise FormatError(Problem(f"dropper {w.name}: its wires carry no initial strain, so "
                                  "no temperature can give it one in a CalculiX deck"))
    alpha = strain / -mean_t if abs(strain) > 0 else 0.0
    return ([f"*ELEMENT, TYPE=T3D2, ELSET={name}", _element_line(model, e)]
            + _material(name, E, c.mass_per_length / area, alpha)
            + [f"*SOLID SECTION, ELSET={name}, MATERIAL=M{name}", f"{area:.10g}"])


def _gravity_load(g: np.ndarray, elset: str) -> list[str]:
    """*DLOAD GRAV of the gravity vector ``g`` [m/s^2] on ``elset`` (none without gravity)."""
    gnorm = float(np.linalg.norm(g))
    if not gnorm:
        return []
    return ["*DLOAD", f"{elset},GRAV,{gnorm:.10g},{g[0] / gnorm:.6g},{g[1] / gnorm:.6g},"
                      f"{g[2] / gnorm:.6g}"]


def _static_step(model: Model, loads: list[str], *, increments: int, nset: str) -> list[str]:
    """Step 1: NLGEOM static in ``increments`` equal increments under the anchor tensions
    (*CLOAD) and ``loads`` (cards, or further *CLOAD lines), printing U of ``nset``."""
    return (["*STEP, NLGEOM, INC=1000", "*STATIC", f"{1 / increments:.6g},1.", "*CLOAD"]
            + _anchor_loads(model) + loads + [f"*NODE PRINT, NSET={nset}", "U", "*END STEP"])


def _frequency_step(n_modes: int, f_max: float | None = None) -> list[str]:
    """Step 2: the ``n_modes`` lowest modes (up to ``f_max`` [Hz]) as a perturbation of
    step 1; none for ``n_modes`` 0."""
    if not n_modes:
        return []
    return ["*STEP, PERTURBATION", "*FREQUENCY",
            f"{n_modes},0.,{f_max:.10g}" if f_max else f"{n_modes}", "*END STEP"]


def _constraints(model: Model, next_el: int, *, translations_only: bool,
                 nset: str) -> list[str]:
    """*BOUNDARY of the model's constraints (and uy, rx, rz of planar models on the node
    set ``nset`` of all nodes), and its grounded springs as SPRING1 elements numbered from
    ``next_el``."""
    lines = ["*BOUNDARY"]
    cpos = model.nodes.index(model.constraints.node)
    for node, dofs in zip(model.nodes.ids[cpos], model.constraints.dofs, strict=True):
        for k in np.where(dofs[:3] if translations_only else dofs)[0]:
            lines.append(f"{node},{k + 1},{k + 1}")
    if model.is_planar:
        lines += [f"{nset},{k},{k}" for k in ((2,) if translations_only else (2, 4, 6))]
    for node, kxyz in zip(model.springs.node, model.springs.stiffness, strict=True):
        for k in np.where(kxyz > 0)[0]:
            lines += [f"*ELEMENT, TYPE=SPRING1, ELSET=SP{next_el}", f"{next_el},{node}",
                      f"*SPRING, ELSET=SP{next_el}", f"{k + 1}", f"{kxyz[k]:.10g}"]
            next_el += 1
    return lines


def _anchor_loads(model: Model) -> list[str]:
    """*CLOAD lines of the anchor tensions."""
    fpos = model.nodes.index(model.forces.node)
    return [f"{node},{k + 1},{vec[k]:.10g}"
            for node, vec in zip(model.nodes.ids[fpos], model.forces.vector, strict=True)
            for k in range(3) if vec[k]]


def _f(x: float) -> str:
    """A real for ccx: always with a decimal point (ccx reads '5' on a spring card as a
    degree of freedom)."""
    return f"{x:.12e}"


def axial_spring_constants(model: Model, unstressed: np.ndarray) -> np.ndarray:
    """Axial stiffness of every element ``(m,)`` [N/m] as the reference solver takes it
    (:func:`solvers.assembly.axial_spring_constant`): a dropper's given k, else
    ``EA / L0`` with ``L0`` from ``unstressed``."""
    given = np.array([w.stiffness for w in model.wires])[model.elements.wire]
    return np.where(np.isnan(given), model.element_property("axial_stiffness") / unstressed,
                    given)


def lumped_wire_mass(model: Model) -> np.ndarray:
    """Each node's lumped share of the wires' mass ``(n_nodes,)`` [kg]: half of every
    element's ``mu L`` at each of its ends, summed in the order of the reference solver's
    lumped mass matrix (``solvers.assembly.prepare(model, mass='lumped')``: first ends,
    then second ends, each in element order), so the two agree to the last bit."""
    half = 0.5 * (model.element_property("mass_per_length") * model.element_lengths())
    ends = model.nodes.index(model.elements.nodes)
    return np.bincount(np.concatenate([ends[:, 0], ends[:, 1]]),
                       weights=np.concatenate([half, half]), minlength=len(model.nodes))


def spring_deck(model: Model, unstressed: np.ndarray, *, n_modes: int = 0) -> str:
    """The model as prestressed axial springs and lumped masses (the string physics; no
    bending): the frequency comparison deck.

    ccx 2.20 expands beams and trusses into bricks, and in a perturbation frequency step
    its expanded elements gave wrong spectra: a plain taut T3D2 string fixed out of plane
    comes out 2.18x too high (free out of plane it is right), B31 beams and trussed
    catenaries stiffened. Springs are not expanded. Here every element is a SPRINGA whose
    force-elongation line ``F = N0 + k d`` carries its force at the reference geometry
    (``N0 = k (L - L0)``, ``k`` the reference solver's axial stiffness
    (:func:`axial_spring_constants`), ``L0`` from ``unstressed``); the mass is lumped at the
    nodes (MASS elements of :func:`lumped_wire_mass`, the reference solver's
    ``mass='lumped'``); gravity is the nodal weight (*CLOAD), as in the reference solver;
    step 1 NLGEOM static, step 2 *FREQUENCY as a perturbation. Compare against the
    reference solver with negligible bending stiffness and lumped mass.
    """
    if len(model.masses):
        raise FormatError(Problem("point masses: remove them from both models (this deck "
                                  "lumps the wires' own mass only)"))
    k = axial_spring_constants(model, unstressed)
    N0 = k * (model.element_lengths() - unstressed)
    lines = _heading(model, "spring-mass deck", "NALL")
    for i, (e, (a, b)) in enumerate(zip(model.elements.ids, model.elements.nodes,
                                        strict=True)):
        d = unstressed[i]
        lines += [f"*ELEMENT, TYPE=SPRINGA, ELSET=E{e}", f"{e},{a},{b}",
                  f"*SPRING, ELSET=E{e}, NONLINEAR", f"{_f(N0[i] - k[i] * d)},{_f(-d)}",
                  f"{_f(N0[i] + k[i] * d)},{_f(d)}"]
    mass = lumped_wire_mass(model)
    next_el = int(model.elements.ids.max()) + 1
    for node, m in zip(model.nodes.ids, mass, strict=True):
        if m > 0:
            lines += [f"*ELEMENT, TYPE=MASS, ELSET=M{next_el}", f"{next_el},{node}",
                      f"*MASS, ELSET=M{next_el}", _f(m)]
            next_el += 1
    lines += _constraints(model, next_el, translations_only=True, nset="NALL")
    weights = [f"{node},{c + 1},{_f(m * model.gravity[c])}"
               for node, m in zip(model.nodes.ids, mass, strict=True) for c in range(3)
               if m > 0 and model.gravity[c]]
    lines += _static_step(model, weights, increments=4, nset="NALL")
    lines += _frequency_step(n_modes)
    return "\n".join(lines) + "\n"


def write_calculix(model: Model, path: str | Path, unstressed: np.ndarray, *,
                   springs: bool = False, **kw) -> Path:
    """Write the deck atomically (``springs``: :func:`spring_deck`)."""
    text = (spring_deck(model, unstressed, **kw) if springs
            else calculix_deck(model, unstressed, **kw))
    return write_text(path, text)


def read_calculix_dat(path: str | Path, node_ids: np.ndarray) -> tuple[StaticResult,
                                                                         ModesResult | None]:
    """The last static displacement block and the eigenvalues from a ccx ``.dat`` file."""
    text = Path(path).read_text(errors="replace")
    eig_at = text.find("E I G E N V A L U E   O U T P U T")
    static_text = text if eig_at < 0 else text[:eig_at]
    blocks = [m.start() for m in re.finditer(r"displacements \(vx,vy,vz\)", static_text)]
    if not blocks:
        raise FormatError(Problem("no displacement output in the CalculiX .dat file",
                                  str(path)))
    body = static_text[blocks[-1]:].split("\n", 2)[2]
    disp = {}
    for line in body.splitlines():
        parts = line.split()
        if len(parts) != 4:
            if disp:
                break
            continue
        try:
            disp[int(parts[0])] = [float(p) for p in parts[1:]]
        except ValueError:
            break
    u = np.zeros((1, len(node_ids), 6))
    for i, node in enumerate(node_ids):
        if int(node) in disp:
            u[0, i, :3] = disp[int(node)]
    static = StaticResult(node_ids=np.asarray(node_ids), displacements=u,
                          load_factors=np.array([1.0]), title="CalculiX")
    modes = None
    if eig_at >= 0:
        vals = []
        for line in text[eig_at:].splitlines()[1:]:
            parts = line.split()
            if len(parts) >= 4 and parts[0].isdigit():
                vals.append(float(parts[1]))
            elif vals:
                break
        modes = ModesResult(node_ids=np.asarray(node_ids), eigenvalues=np.array(vals),
                            shapes=np.zeros((len(vals), 0, 6)), title="CalculiX")
    return static, modes
