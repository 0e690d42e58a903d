"""Tool against tool: frequencies, MAC-paired modes, displacements and forces side by side.

Sources: OP2 files (Nastran's, MYSTRAN's or ours), our HDF5 results, or any model file or
preset, solved on the fly by the reference solver. Results are matched by node and
element id (a result that shares no ids with the others is an error). Modes are paired
by the best modal assurance criterion (MAC), not by index, with the Hungarian algorithm
on the MAC matrix, so swapped close modes are paired correctly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from catenary_io.errors import InputError, Problem
from catenary_io.results import ModesResult, StaticResult
from solvers.mac import mac_matrix, pair_modes


@dataclass
class Source:
    label: str
    static: StaticResult | None = None
    modes: ModesResult | None = None
    xyz: dict = field(default_factory=dict)  # node id -> reference coordinates, if known


def load_source(spec: str, *, eigen=None, unprestressed: bool = False,
                mass: str = "mixed") -> Source:
    """Results from ``spec``: ``.op2``, ``.h5``, or a model (solved now)."""
    path = Path(spec)
    suffix = path.suffix.lower()
    if suffix == ".op2":
        from catenary_io.op2 import read_op2

        r = read_op2(path)
        static = r.statics[min(r.statics)] if r.statics else None
        modes = r.modes[min(r.modes)] if r.modes else None
        return Source(path.name, static, modes)
    if suffix in (".h5", ".hdf5"):
        from catenary_io.results_file import read_results

        r = read_results(path)
        return Source(path.name, r.static, r.modes,
                      r.mesh.positions() if r.mesh is not None else {})
    from catenary_io.formats import read_model
    from solvers.modes import EigenRequest, solve_modes
    from solvers.statics import solve_static

    model = read_model(spec)
    if unprestressed:
        model = model.replace(unstressed_length=model.element_lengths())
        static = None
    else:
        static = solve_static(model)
    modes = solve_modes(model, static, eigen or EigenRequest(), mass=mass)
    label = f"{Path(spec).name} (reference solver{', unprestressed' if unprestressed else ''})"
    return Source(label, static, modes, dict(zip(model.nodes.ids.tolist(), model.nodes.xyz,
                                                 strict=True)))


def _common(a_ids, b_ids, what="node"):
    common, ia, ib = np.intersect1d(a_ids, b_ids, return_indices=True)
    if len(common) == 0:
        raise InputError(Problem(f"the results share no {what} ids: they are not of the same "
                                 "model"))
    return common, ia, ib


def compare_modes(a: ModesResult, b: ModesResult, dofs=(0, 1, 2, 3, 4, 5),
                  max_modes: int = 500) -> dict:
    """Frequencies, MAC matrix and best-MAC pairs of two mode sets on their common nodes."""
    common, ia, ib = _common(a.node_ids, b.node_ids)
    ka, kb = min(len(a), max_modes), min(len(b), max_modes)
    va = a.shapes[:ka][:, ia][:, :, list(dofs)].reshape(ka, -1).T
    vb = b.shapes[:kb][:, ib][:, :, list(dofs)].reshape(kb, -1).T
    mac = mac_matrix(va, vb)
    pairs = pair_modes(mac)
    fa, fb = a.frequencies[:ka], b.frequencies[:kb]
    rows = [{"a": i + 1, "b": j + 1, "f_a_hz": float(fa[i]), "f_b_hz": float(fb[j]),
             "rel_diff": float(fb[j] / fa[i] - 1) if fa[i] else float("nan"), "mac": m}
            for i, j, m in pairs]
    return {"nodes": int(len(common)), "pairs": rows, "mac": mac}


def compare_static(a: StaticResult, b: StaticResult) -> dict:
    """Displacement differences (last step) on common nodes: max, RMS, where."""
    common, ia, ib = _common(a.node_ids, b.node_ids)
    d = b.final[ib, :3] - a.final[ia, :3]
    mag = np.linalg.norm(d, axis=1)
    k = int(np.argmax(mag))
    out = {"nodes": int(len(common)), "max_m": float(mag[k]), "rms_m": float(np.sqrt(np.mean(
        mag**2))), "at_node": int(common[k]),
        "per_component_max_m": np.abs(d).max(axis=0).tolist(),
        "max_abs_a_m": float(np.abs(a.final[ia, :3]).max())}
    if a.axial_force.size and b.axial_force.size:
        ce, ja, jb = np.intersect1d(a.element_ids, b.element_ids, return_indices=True)
        if len(ce):
            df = b.axial_force[-1][jb] - a.axial_force[-1][ja]
            j = int(np.argmax(np.abs(df)))
            out["axial_force"] = {"elements": int(len(ce)), "max_N": float(abs(df[j])),
                                  "at_element": int(ce[j]),
                                  "rms_N": float(np.sqrt(np.mean(df**2)))}
    return out


def compare(sources: list[Source]) -> dict:
    """Every source against the first."""
    if len(sources) < 2:
        raise InputError("compare needs at least two results")
    base = sources[0]
    out = {"reference": base.label, "against": []}
    for s in sources[1:]:
        entry = {"label": s.label}
        if base.modes is not None and s.modes is not None and len(base.modes) and len(s.modes):
            entry["modes"] = compare_modes(base.modes, s.modes)
        if base.static is not None and s.static is not None:
            entry["static"] = compare_static(base.static, s.static)
        if len(entry) == 1:
            raise InputError(f"{s.label} and {base.label} have no result kind in common "
                             "(static displacements or modes)")
        out["against"].append(entry)
    return out


def text_report(result: dict, max_rows: int = 30) -> str:
    lines = [f"reference: {result['reference']}"]
    for entry in result["against"]:
        lines.append(f"\nagainst: {entry['label']}")
        if "modes" in entry:
            m = entry["modes"]
            pairs = m["pairs"]
            rel = np.array([p["rel_diff"] for p in pairs])
            macs = np.array([p["mac"] for p in pairs])
            lines.append(f"  modes paired by MAC on {m['nodes']} common nodes: {len(pairs)} "
                         f"pairs, max |rel. diff| {np.nanmax(np.abs(rel)):.2e}, min MAC "
                         f"{macs.min():.4f}")
            lines.append("     a    b     f_a [Hz]     f_b [Hz]   rel. diff     MAC")
            for p in pairs[:max_rows]:
                lines.append(f"  {p['a']:4d} {p['b']:4d} {p['f_a_hz']:12.6g} {p['f_b_hz']:12.6g}"
                             f"  {p['rel_diff']:+10.2e}  {p['mac']:6.4f}")
            if len(pairs) > max_rows:
                lines.append(f"  ... {len(pairs) - max_rows} more pairs (--json for all)")
        if "static" in entry:
            s = entry["static"]
            lines.append(f"  displacements on {s['nodes']} common nodes: max difference "
                         f"{s['max_m'] * 1e3:.4f} mm at node {s['at_node']}, rms "
                         f"{s['rms_m'] * 1e3:.4f} mm (largest displacement "
                         f"{s['max_abs_a_m'] * 1e3:.3f} mm)")
            if "axial_force" in s:
                f = s["axial_force"]
                lines.append(f"  axial forces on {f['elements']} common elements: max "
                             f"difference {f['max_N']:.4g} N at element {f['at_element']}, "
                             f"rms {f['rms_N']:.4g} N")
    return "\n".join(lines)


def json_ready(result: dict) -> dict:
    """The result without the (large) MAC matrices."""
    out = {"reference": result["reference"], "against": []}
    for entry in result["against"]:
        e = dict(entry)
        if "modes" in e:
            e["modes"] = {k: v for k, v in e["modes"].items() if k != "mac"}
        out["against"].append(e)
    return out


def write_report(result: dict, sources: list[Source], folder: Path) -> list[Path]:
    """PNG plots: frequency scatter, MAC heat map, deflection along the line."""
    from converters.plots import _figure, save

    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for k, entry in enumerate(result["against"], start=1):
        if "modes" in entry:
            pairs = entry["modes"]["pairs"]
            fig, ax = _figure(6, 6)
            fa = [p["f_a_hz"] for p in pairs]
            fb = [p["f_b_hz"] for p in pairs]
            ax.plot(fa, fb, ".", ms=4)
            top = max(max(fa), max(fb))
            ax.plot([0, top], [0, top], "k-", lw=0.5)
            ax.set_xlabel(f"{result['reference']} [Hz]")
            ax.set_ylabel(f"{entry['label']} [Hz]")
            ax.set_title("paired frequencies")
            ax.grid(alpha=0.3)
            files.append(save(fig, folder / f"frequencies_{k}.png"))
            fig, ax = _figure(6, 5)
            mac = entry["modes"]["mac"][:100, :100]
            im = ax.imshow(mac, vmin=0, vmax=1, cmap="viridis", origin="lower")
            fig.colorbar(im, ax=ax, label="MAC")
            ax.set_xlabel(f"mode of {entry['label']}")
            ax.set_ylabel(f"mode of {result['reference']}")
            ax.set_title("MAC matrix (first 100 modes)")
            files.append(save(fig, folder / f"mac_{k}.png"))
        if "static" in entry:
            a, b = sources[0].static, sources[k].static
            common, ia, ib = _common(a.node_ids, b.node_ids)
            xyz = sources[0].xyz or sources[k].xyz
            x = np.array([xyz[n][0] for n in common]) if xyz else np.arange(len(common))
            order = np.argsort(x, kind="stable")
            fig, ax = _figure(10, 4)
            ax.plot(x[order], a.final[ia, 2][order] * 1e3, ".", ms=2, label=sources[0].label)
            ax.plot(x[order], b.final[ib, 2][order] * 1e3, ".", ms=1, label=sources[k].label)
            ax.set_xlabel("x [m]" if xyz else "node (sorted)")
            ax.set_ylabel("vertical displacement [mm]")
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
            files.append(save(fig, folder / f"deflection_{k}.png"))
    return files
