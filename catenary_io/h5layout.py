"""What every dataset of our HDF5 files holds, in which unit: one table per format.

Every dataset we write carries the attributes ``units`` (UDUNITS-style text, ``1`` for a
pure number, ``none`` for ids, names and flags) and ``description``, so a file read with
``h5dump``, HDFView, MATLAB or Octave explains itself. Large arrays are compressed with
gzip and shuffle, filters every HDF5 build has (LZF, h5py's own, is unreadable elsewhere).
A ``*`` in a table's path stands for one path component (a pantograph index).

Reduced bodies (``catenary-flexbody``): the reduced coordinates of a Craig-Bampton body are
the interface displacements [m] followed by the fixed-interface modal coordinates, whose
shapes are mass-normalised, so a modal coordinate is in kg^(1/2) m: the reduced mass is
kg on the interface block and 1 on the modal one, the stiffness N/m and s^-2.
"""

from __future__ import annotations

import fnmatch

COMPRESSION = {"compression": "gzip", "compression_opts": 1, "shuffle": True}
COMPRESS_ABOVE = 1000  # elements: smaller arrays stay contiguous

RESULTS = {
    "model/node_ids": ("none", "node ids"),
    "model/xyz": ("m", "reference coordinates (x along the track, y lateral, z up)"),
    "model/element_ids": ("none", "element ids"),
    "model/element_nodes": ("none", "node ids of each element's two ends"),
    "model/element_role": ("none", "contact_wire, messenger_wire, stitch_wire or dropper"),
    "model/unstressed_length": ("m", "stress-free length of each element"),
    "static/node_ids": ("none", "node ids of the displacement rows"),
    "static/displacements": ("m (components 0-2), rad (3-5)",
                             "(load step, node, ux uy uz rx ry rz) from the reference geometry"),
    "static/load_factors": ("1", "load factor of each stored step (1: full load)"),
    "static/element_ids": ("none", "element ids of the force columns"),
    "static/axial_force": ("N", "(load step, element) axial force, tension positive"),
    "static/axial_stress": ("Pa", "(load step, element) axial force / conductor area"),
    "static/residual": ("1", "relative load error of every Newton iteration"),
    "static/increment": ("none", "the load increment each iteration belongs to"),
    "static/increment_load_factor": ("1", "load factor each increment aimed at"),
    "static/increment_converged": ("none", "whether each increment converged (1) or not"),
    "static/increment_iterations": ("none", "Newton iterations of each increment"),
    "static/increment_bisections": ("none", "times each increment was halved"),
    "static/displacement_error": ("1", "relative displacement error of every iteration"),
    "static/displacement_error_increment": ("none", "the increment each belongs to"),
    "modes/node_ids": ("none", "node ids of the shape rows"),
    "modes/eigenvalues": ("rad^2/s^2", "eigenvalues omega^2"),
    "modes/frequencies": ("Hz", "natural frequencies"),
    "modes/shapes": ("m kg^(-1/2) (components 0-2), rad kg^(-1/2) (3-5)",
                     "(mode, node, 6) mass-normalised mode shapes"),
    "modes/generalized_mass": ("1", "phi^T M phi of each mode (1: mass-normalised)"),
    "modes/participation": ("kg^(1/2) (x, y, z), kg^(1/2) m (rx, ry, rz)",
                            "phi^T M r for rigid translations and rotations"),
    "modes/effective_mass": ("kg (x, y, z), kg m^2 (rx, ry, rz)", "modal effective mass"),
    "formfinding/dropper_force": ("N", "form-found dropper forces"),
    "formfinding/dropper_length": ("m", "form-found dropper unstressed lengths"),
    "formfinding/dropper_inclination": ("m", "horizontal offset of each dropper's ends"),
    "formfinding/dropper_name": ("none", "dropper names"),
    "formfinding/iterations": ("m", "largest target deviation at each form-finding step"),
    "formfinding/wire_name": ("none", "wire names"),
    "formfinding/wire_tension_N": ("N", "each wire's design tension"),
    "formfinding/wire_min_N": ("N", "each wire's least axial force"),
    "formfinding/wire_max_N": ("N", "each wire's largest axial force"),
    "formfinding/wire_T_over_A_MPa": ("MPa", "each wire's design tension over its area"),
    "formfinding/wire_max_dev": ("1", "each wire's largest |N - N_design| / T"),
}

INTERACTION = {
    "time": ("s", "time of each stored step"),
    "pantographs/*/x": ("m", "contact point along the track"),
    "pantographs/*/force": ("N", "contact force, unfiltered"),
    "pantographs/*/force_filtered": ("N", "contact force low-passed as the statistics"),
    "pantographs/*/head": ("m", "pan-head height"),
    "pantographs/*/contacts": ("none", "number of contact wires touched"),
    "pantographs/*/wire_uplift": ("m", "dynamic uplift of the wire under the contact"),
    "supports/x": ("m", "steady-arm positions along the track"),
    "supports/name": ("none", "steady-arm names"),
    "supports/uplift": ("m", "(time, steady arm) dynamic contact-wire uplift"),
}

BODY = {
    "nodes/ids": ("none", "node ids of the full model"),
    "nodes/xyz": ("m", "equilibrium positions"),
    "nodes/mass": ("kg", "lumped translational mass per node"),
    "free_dofs": ("none", "global DOF (6 * node position + component) of the basis rows"),
    "interface_dofs": ("none", "global DOF of the interface coordinates"),
    "basis": ("1 (interface columns: m/m), m kg^(-1/2) (modal columns)",
              "(free DOF, reduced coordinate) reduced -> free-DOF displacements"),
    "M": ("kg (interface block), 1 (modal block)", "reduced mass"),
    "K": ("N/m (interface block), s^-2 (modal block)",
          "reduced stiffness at the reduction tensions (elastic + geometric)"),
    "K_E": ("N/m (interface block), s^-2 (modal block)", "elastic part of K"),
    "K_G": ("m^-1 (interface block), N^-1 s^-2 (modal block)",
            "(group, r, r) geometric stiffness per newton of each tension group's tension"),
    "tensions": ("N", "tension of each group at the reduction (attribute 'groups')"),
    "fixed_interface_hz": ("Hz", "fixed-interface natural frequencies"),
    "regulated/scales": ("1", "tension scales of the regulated samples, ascending"),
    "regulated/K": ("N/m (interface block), s^-2 (modal block)",
                    "(sample, r, r) stiffness less the droppers' tangent, line regulated at "
                    "each scale"),
    "regulated/M": ("kg (interface block), 1 (modal block)", "(sample, r, r) reduced mass"),
    "regulated/droppers/C": ("1", "(dropper, 3, r) reduced end-translation differences"),
    "regulated/droppers/EA": ("N", "axial rigidity of each dropper"),
    "regulated/droppers/k_given": ("N/m", "given dropper stiffness (NaN: EA / L0 applies)"),
    "regulated/droppers/L0": ("m", "(sample, dropper) unstressed length"),
    "regulated/droppers/length": ("m", "(sample, dropper) length"),
    "regulated/droppers/N": ("N", "(sample, dropper) axial force"),
    "regulated/droppers/axis": ("1", "(sample, dropper, 3) unit axis"),
}


def _lookup(table: dict, name: str):
    if name in table:
        return table[name]
    for pattern, value in table.items():
        if "*" in pattern and fnmatch.fnmatchcase(name, pattern) and \
                name.count("/") == pattern.count("/"):
            return value
    return None


def put(group, name: str, data, table: dict):
    """Create dataset ``name`` under ``group`` with its units and description from
    ``table`` (keyed by the path from the file's root), gzip-compressed when large."""
    import numpy as np

    data = np.asarray(data)
    full = f"{group.name.strip('/')}/{name}".strip("/")
    entry = _lookup(table, full)
    if entry is None:
        raise KeyError(f"dataset '{full}' is not in the documented layout")
    opts = COMPRESSION if data.size > COMPRESS_ABOVE and data.dtype.kind != "S" else {}
    ds = group.create_dataset(name, data=data, **opts)
    ds.attrs["units"], ds.attrs["description"] = entry
    return ds


def layout_text(table: dict) -> str:
    """The table as text (for docstrings and ``catenary info``)."""
    return "\n".join(f"    /{k:<34} [{u}] {d}" for k, (u, d) in table.items())
