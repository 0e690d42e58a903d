"""A long line as a chain of bodies within a cap, against today's single body.

    python benchmarks/chain_benchmark.py              # the 2.2 km example at 30 Hz: chain
                                                      # (cap 2000) against the single body
    python benchmarks/chain_benchmark.py --scaling    # also the chain of Re200 lines of
                                                      # 0.5-4 km (tension sections of ~1.2 km)
    python benchmarks/chain_benchmark.py --checks     # also the chain's checks against the
                                                      # full model (a full modal solve)
    python benchmarks/chain_benchmark.py --exudyn     # also the chain joined in Exudyn: its
                                                      # first 50 frequencies and a point load

Both reduce the same form-found line with the same interface (vertical DOF at supports and
steady arms), attachment vectors at the contact wire's survey points and fixed-interface
modes below 2.5 x fmax; each writes its files (the chain: chain.json and one HDF5 body
file per body; the single body: one HDF5 file). Form-finding is done once beforehand and
not timed. Each run is its own process, so its peak memory (max RSS) is its own. Prints
wall time, peak memory, total file size, and the ratios; and the machine's load average
beside each figure (other work on the machine slows both).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CAP = 2000


def _line(case: str, cache: Path):
    """The form-found line (cached in ``cache`` for the runs that follow)."""
    if cache.exists():
        return pickle.loads(cache.read_bytes())
    from catenary_io.design import generate, layout_sections
    from catenary_io.mesh import build_model
    from catenary_io.presets import EXAMPLES, re200
    from solvers.formfinding import form_find

    if case == "laka":
        design = EXAMPLES["laka"]()
    else:  # re200-<km>: Re200 spans of 65 m, sections of about 1.2 km overlapping 3 spans
        km = float(case.split("-")[1])
        n = max(int(round(km * 1000 / 65)), 4)
        sections = max(1, int(round(km / 1.2)))
        design = re200(n)
        if sections > 1:
            design = design.with_changes(sections=layout_sections(n, sections, 3))
    ff = form_find(build_model(generate(design)))
    cache.write_bytes(pickle.dumps((ff.model, ff.static)))
    return ff.model, ff.static


def run(case: str, tool: str, fmax: float, cache: Path, out: Path) -> dict:
    import numpy as np

    model, static = _line(case, cache)
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire])
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    att = np.unique(pts.node[cw])
    t0 = time.perf_counter()
    if tool == "chain":
        from catenary_io.chain_file import write_chain
        from solvers.chain import reduce_chain

        chain = reduce_chain(model, static, 2.5 * fmax, CAP, interface_nodes=sup,
                             attachment_nodes=att)
        write_chain(out, chain, model.name)
        info = {"bodies": len(chain.bodies), "largest": max(b.size for b in chain.bodies),
                "size": chain.size}
    else:
        from catenary_io.flexbody import write_body
        from solvers.reduction import craig_bampton, interface_dofs

        body = craig_bampton(model, static, interface_dofs(model, sup, (2,)), 2.5 * fmax,
                             attachment=interface_dofs(model, att, (2,)))
        out.mkdir(parents=True, exist_ok=True)
        write_body(out / "body.h5", body, model.name)
        info = {"bodies": 1, "largest": body.size, "size": body.size}
    seconds = time.perf_counter() - t0
    size = sum(p.stat().st_size for p in out.iterdir())
    info.update(seconds=seconds, peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                / 1024, file_mb=size / 2**20, km=float(np.ptp(model.nodes.xyz[:, 0])) / 1000,
                load=os.getloadavg()[0])
    return info


def checks(case: str, fmax: float, cache: Path, out: Path) -> dict:
    """The chain in ``out`` against the full model (its modes below fmax)."""
    import numpy as np

    from catenary_io.chain_file import read_chain
    from solvers.assembly import prepare
    from solvers.chain import chain_checks
    from solvers.modes import EigenRequest, solve_modes

    model, static = _line(case, cache)
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire])
    asm = prepare(model)
    t0 = time.perf_counter()
    full = solve_modes(model, static, EigenRequest(0.0, fmax), assembly=asm)
    t_full = time.perf_counter() - t0
    c = chain_checks(read_chain(out), model, asm, static, full, fmax,
                     load_nodes=np.unique(pts.node[cw]))
    c = {k: v for k, v in c.items() if np.isscalar(v)}
    c.update(full_modes_seconds=t_full, peak_mb=resource.getrusage(
        resource.RUSAGE_SELF).ru_maxrss / 1024)
    return c


def exudyn_check(case: str, fmax: float, cache: Path, out: Path) -> dict:
    """The chain in ``out`` joined in Exudyn: its first 50 eigenfrequencies and the static
    deflection under a vertical point load at mid-line on the contact wire, against ours
    (the assembled chain, scipy)."""
    import exudyn as exu
    import numpy as np
    import scipy.sparse.linalg as sla

    from catenary_io.chain_file import read_chain
    from converters.exudyn_body import add_chain, chain_coordinates, chain_force
    from solvers.chain import node_row

    model, _ = _line(case, cache)
    chain = read_chain(out)
    K, M = chain.assemble()
    lam = sla.eigsh(K.tocsc(), k=50, M=M.tocsc(), sigma=0.0, which="LM")[0]
    ours = np.sqrt(np.sort(lam)) / (2 * np.pi)
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    t0 = time.perf_counter()
    item = add_chain(mbs, chain)
    mbs.Assemble()
    ev, _ = mbs.ComputeODE2Eigenvalues(useSparseSolver=True, numberOfEigenvalues=50)
    f_exu = np.sqrt(np.abs(np.sort(ev)[:50])) / (2 * np.pi)
    pts = model.points
    cw = np.array([model.wires[w].role == "contact_wire" for w in pts.wire])
    xs = pts.xyz[cw, 0]
    node = int(pts.node[cw][np.argmin(np.abs(xs - xs.mean()))])
    obj, fv = chain_force(chain, model, item, node, -100.0)
    mbs.SetObjectParameter(obj, "forceVector", fv.tolist())
    settings = exu.SimulationSettings()
    settings.solutionSettings.writeSolutionToFile = False
    settings.staticSolver.verboseMode = 0
    mbs.SolveStatic(settings)
    q = chain_coordinates(mbs, chain, item)
    row = node_row(chain, model, node)
    mine = row @ sla.spsolve(K.tocsc(), -100.0 * row)
    return {"frequency_error": float(np.max(np.abs(f_exu / ours - 1))),
            "static_error": float(abs(row @ q / mine - 1)), "seconds":
            time.perf_counter() - t0, "coordinates": chain.size}


def _child(*args) -> dict:
    proc = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True,
                          text=True, cwd=ROOT)
    if proc.returncode:
        raise SystemExit(proc.stderr)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmax", type=float, default=30.0)
    ap.add_argument("--scaling", action="store_true")
    ap.add_argument("--checks", action="store_true")
    ap.add_argument("--exudyn", action="store_true")
    ap.add_argument("--no-single", action="store_true", help="skip the single body")
    ap.add_argument("--line", default="laka", help="laka (default) or re200-KM")
    ap.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        what, case, fmax, cache, out = args.child
        step = {"checks": checks, "exudyn": exudyn_check}.get(what)
        result = (step(case, float(fmax), Path(cache), Path(out)) if step
                  else run(case, what, float(fmax), Path(cache), Path(out)))
        print(json.dumps(result))
        return
    # its folders hold the bodies' files (5.6 GB for the 2.2 km line): removed at the end
    tmp = Path(tempfile.mkdtemp(prefix="chain-bench-"))
    try:
        _cases(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _cases(args, tmp: Path) -> None:
    """Every case's rows (and the checks and Exudyn rows asked for), files under ``tmp``."""
    cases = [args.line] + (["re200-0.5", "re200-1", "re200-2", "re200-4"] if args.scaling
                           else [])
    print(f"{'line':10} {'tool':7} {'km':>5} {'bodies':>6} {'largest':>7} {'coords':>6} "
          f"{'time s':>7} {'s/km':>6} {'peak MB':>8} {'files MB':>8} {'load':>5}")
    for case in cases:
        cache = tmp / f"{case}.pkl"
        tools = ["chain"] + ([] if args.no_single or case != args.line else ["single"])
        rows = {}
        for tool in tools:
            r = _child(tool, case, str(args.fmax), str(cache), str(tmp / f"{case}-{tool}"))
            rows[tool] = r
            print(f"{case:10} {tool:7} {r['km']:5.2f} {r['bodies']:6d} {r['largest']:7d} "
                  f"{r['size']:6d} {r['seconds']:7.1f} {r['seconds'] / r['km']:6.1f} "
                  f"{r['peak_mb']:8.0f} {r['file_mb']:8.0f} {r['load']:5.1f}", flush=True)
        if "single" in rows:
            c, s = rows["chain"], rows["single"]
            print(f"{'':10} single / chain: time {s['seconds'] / c['seconds']:.2f}x, peak "
                  f"memory {s['peak_mb'] / c['peak_mb']:.2f}x, files "
                  f"{s['file_mb'] / c['file_mb']:.2f}x", flush=True)
        if args.checks and case == args.line:
            c = _child("checks", case, str(args.fmax), str(cache), str(tmp / f"{case}-chain"))
            print(f"{'':10} chain vs full model: {c['full_modes_below_fmax']} modes, max "
                  f"frequency error {100 * c['max_frequency_error']:.3f} % (MAC pairs; "
                  f"subspace >= {c['subspace_min']:.5f}), static "
                  f"{100 * c['static_deflection_error']:.2g} %, mass {c['mass_error']:.1e}; "
                  f"full modes {c['full_modes_seconds']:.0f} s, checks "
                  f"{c['check_seconds']:.0f} s, peak {c['peak_mb']:.0f} MB", flush=True)
        if args.exudyn and case == args.line:
            e = _child("exudyn", case, str(args.fmax), str(cache), str(tmp / f"{case}-chain"))
            print(f"{'':10} chain in Exudyn ({e['coordinates']} coordinates): first 50 "
                  f"frequencies within {e['frequency_error']:.1e}, static point load "
                  f"{e['static_error']:.1e} ({e['seconds']:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
