"""What a result file holds: tables, subcases, load steps, modes, matrices; of a reduced
body (HDF5 ``catenary-flexbody``) its size, tension groups and frequencies; of an
interaction run its pantographs and statistics."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def results_info(path: str | Path) -> dict:
    path = Path(path)
    if path.suffix.lower() == ".op4":
        from catenary_io.op4 import read_op4

        statics, modes, matrices = {}, {}, read_op4(path)
        out = {"file": str(path), "format": "OP4"}
    elif path.suffix.lower() == ".op2":
        from catenary_io.op2 import read_op2

        r = read_op2(path)
        statics, modes, matrices = r.statics, r.modes, r.matrices
        out = {"file": str(path), "format": "OP2", "tables": r.tables, "fatal": r.fatal}
    else:
        from catenary_io.flexbody import FORMAT as BODY
        from catenary_io.hdf5 import file_format
        from catenary_io.interaction_file import INTERACTION_FORMAT

        fmt = file_format(path)
        if fmt == BODY:
            return body_info(path)
        if fmt == INTERACTION_FORMAT:
            return interaction_info(path)
        from catenary_io.results_file import read_results

        r = read_results(path)
        statics = {1: r.static} if r.static is not None else {}
        modes = {2: r.modes} if r.modes is not None else {}
        matrices = {}
        out = {"file": str(path), "format": "HDF5 catenary-results", "title": r.title}
    out["static"] = [{"subcase": k, "nodes": int(len(v.node_ids)),
                      "load_steps": int(v.displacements.shape[0]),
                      "load_factors": v.load_factors.tolist(),
                      "max_abs_uz_m": float(np.abs(v.final[:, 2]).max(initial=0.0))}
                     for k, v in sorted(statics.items())]
    out["modes"] = [{"subcase": k, "modes": len(v), "frequencies_hz": v.frequencies.tolist()}
                    for k, v in sorted(modes.items())]
    out["matrices"] = [{"name": k, "shape": list(m.shape), "nonzeros": int(m.nnz),
                        "symmetric": bool(m.shape[0] == m.shape[1] and abs(m - m.T).max()
                                          <= 1e-9 * max(abs(m).max(), 1e-300))}
                       for k, m in sorted(matrices.items())]
    return out


def body_info(path: Path) -> dict:
    """A reduced body: its coordinates, tension groups and free-interface frequencies."""
    from catenary_io.flexbody import read_body

    b = read_body(path)
    f = b.frequencies()
    return {"file": str(path), "format": "HDF5 catenary-flexbody",
            "body": {"coordinates": int(b.size), "interface_dof": int(len(b.interface_dofs)),
                     "modes": int(b.size - len(b.interface_dofs)),
                     "nodes": int(len(b.node_ids)), "free_dof": int(len(b.free_dofs)),
                     "groups": list(b.groups), "tensions_n": b.tensions.tolist(),
                     "frequencies_hz": f.tolist(),
                     "fixed_interface_hz": b.fixed_interface_hz.tolist(),
                     "regulated_scales": None if b.sample_scales is None
                     else b.sample_scales.tolist(),
                     "checks": {k: v.tolist() if isinstance(v, np.ndarray) else
                                v.item() if isinstance(v, np.generic) else v
                                for k, v in b.checks.items()},
                     "checks_text": checks_text(b)},
            "static": [], "modes": [], "matrices": []}


def checks_text(body) -> str:
    """The checks stored with a body in words: a single body's (against the full model),
    or for a body of a chain its place and the joined chain's."""
    c = body.checks
    if "chain_body" in c:
        x0, x1 = (float(v) for v in c.get("extent_m", (np.nan, np.nan)))
        text = f"body {c['chain_body']} of a chain of {c['chain_bodies']}, x {x0:.1f}-{x1:.1f} m"
        if "chain_max_frequency_error" in c:
            text += (f"; the joined chain: {c['chain_full_modes_below_fmax']} modes below "
                     f"{c['fmax_hz']:g} Hz within {100 * c['chain_max_frequency_error']:.3g} % "
                     f"(pairs by MAC), static deflection within "
                     f"{100 * c.get('chain_static_deflection_error', np.nan):.2g} %, mass "
                     f"{c.get('chain_mass_error', np.nan):.1e} from the model's")
        return text
    if "max_frequency_error" in c and "interface_dof" in c:
        from converters.reduce import summary

        return summary(body)
    return ""


def interaction_info(path: Path) -> dict:
    """An interaction run: speed, time span, and per pantograph its statistics."""
    from catenary_io.interaction_file import read_interaction

    record = read_interaction(path)
    r = record.result
    stats = [{"name": p.name, "behind_m": p.behind, "static_force_N": p.static_force,
              **{k: v for k, v in st.as_dict().items() if isinstance(v, int | float)}}
             for p, st in zip(r.pans, record.statistics, strict=True)]
    return {"file": str(path), "format": "HDF5 catenary-interaction",
            "interaction": {"speed_kmh": r.settings.speed_kmh,
                            "time_s": [float(r.t[0]), float(r.t[-1])],
                            "steps": int(len(r.t)), "supports": len(r.support_x),
                            "pantographs": stats},
            "static": [], "modes": [], "matrices": []}


def format_results_info(d: dict) -> str:
    lines = [f"file        {d['file']} ({d['format']})"]
    if d.get("fatal"):
        lines.append("warning     the file ends with a Nastran FATAL marker")
    if "body" in d:
        b = d["body"]
        f = [x for x in b["frequencies_hz"] if x > 0]
        groups = ", ".join(f"{g} {t / 1e3:.4g} kN" for g, t in zip(b["groups"], b["tensions_n"],
                                                                   strict=True))
        lines.append(f"body        {b['interface_dof']} interface DOF + {b['modes']} modes = "
                     f"{b['coordinates']} coordinates ({b['free_dof']} free DOF of "
                     f"{b['nodes']} nodes)")
        lines.append(f"tensions    {groups or 'none'}")
        if f:
            lines.append(f"frequencies free interface {f[0]:.4g} to {f[-1]:.4g} Hz")
        if b["regulated_scales"]:
            s = b["regulated_scales"]
            lines.append(f"regulated   {len(s)} tension scales {s[0]:g} to {s[-1]:g}")
        if b.get("checks_text"):
            lines.append(f"checks      {b['checks_text']}")
    if "interaction" in d:
        r = d["interaction"]
        lines.append(f"interaction {r['speed_kmh']} km/h, {r['steps']} steps, t = "
                     f"{r['time_s'][0]:g} to {r['time_s'][1]:g} s, {r['supports']} supports")
        for p in r["pantographs"]:
            mean, std = p.get("mean", float("nan")), p.get("std", float("nan"))
            lines.append(f"pantograph  {p.get('name', '?')}: mean {mean:.1f} N, sigma "
                         f"{std:.1f} N")
    for s in d["static"]:
        lf = s["load_factors"]
        lines.append(f"static      subcase {s['subcase']}: {s['load_steps']} load step(s) "
                     f"(load factors {lf[0]:g}..{lf[-1]:g}), {s['nodes']} nodes, max |uz| "
                     f"{s['max_abs_uz_m'] * 1e3:.3f} mm")
    for m in d["modes"]:
        f = m["frequencies_hz"]
        head = ", ".join(f"{x:.4g}" for x in f[:6])
        lines.append(f"modes       subcase {m['subcase']}: {m['modes']} modes, "
                     f"{f[0]:.4g} to {f[-1]:.4g} Hz ({head}{', ...' if len(f) > 6 else ''})"
                     if f else f"modes       subcase {m['subcase']}: none")
    for m in d["matrices"]:
        lines.append(f"matrix      {m['name']}: {m['shape'][0]} x {m['shape'][1]}, "
                     f"{m['nonzeros']} nonzeros{', symmetric' if m['symmetric'] else ''}")
    if d.get("tables"):
        lines.append("tables      " + ", ".join(d["tables"]))
    return "\n".join(lines)
