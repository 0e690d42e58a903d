"""Craig-Bampton reduction cost: ours against Exudyn's Hurty-Craig-Bampton, same matrices.

    python benchmarks/reduction_benchmark.py            # EN 50318 line, 10 Hz band
    python benchmarks/reduction_benchmark.py --laka     # also the 2.2 km example, 5 Hz band
    python benchmarks/reduction_benchmark.py --regulated   # also bodies regulated over a
                                                           # tension range (no peer has them)

Both reduce the same prestressed tangent stiffness and mass (planar: ux, uz, ry per node,
which Exudyn's node-based interface takes as its three DOF per node; constrained DOF get a
penalty spring for Exudyn, which has no constraints) and keep the same number of
fixed-interface modes (ours: every mode below 2.5 x fmax, found by spectrum slicing;
Exudyn: that many modes from one shift-invert Lanczos run). The interfaces differ in kind
(ours: the vertical DOF at supports and steady arms; Exudyn: one rigid RBE2 interface per
support node), which changes the static part only. Each run is in its own process so the
peak memory (max RSS) is its own. Prints wall time, peak memory and the ratio.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _model(case):
    from catenary_io.design import generate
    from catenary_io.mesh import build_model
    from catenary_io.presets import EXAMPLES, en50318
    from solvers.formfinding import form_find

    design = EXAMPLES["laka"]() if case == "laka" else en50318()
    ff = form_find(build_model(generate(design)))
    return ff.model, ff.static


REGULATED_RANGE = {"en50318": (0.6, 2.0), "laka": (0.75, 2.0)}


def run(case: str, tool: str, fmax: float) -> dict:
    import numpy as np

    from solvers.reduction import craig_bampton, interface_dofs

    model, static = _model(case)
    pts = model.points
    sup = np.unique(pts.node[np.isin(pts.role, ["support", "steady_arm"])])
    t0 = time.perf_counter()
    if tool == "ours":
        body = craig_bampton(model, static, interface_dofs(model, sup, (2,)), 2.5 * fmax)
        out = {"modes": body.checks["modes"], "size": body.size}
    elif tool == "regulated":
        from solvers.assembly import prepare
        from solvers.body_checks import regulated_checks
        from solvers.regulated import regulated_samples, regulated_scales

        # the range each line can hang in: below it the messenger would sag onto the
        # contact wire (EN 50318 at 0.55 T, the La-Ka line's 74.9 m span at 0.65 T)
        span = REGULATED_RANGE[case]
        samples = regulated_samples(model, regulated_scales(span), prepare(model).dof.free)
        body = craig_bampton(model, static, interface_dofs(model, sup, (2,)), 2.5 * fmax,
                             tension_scales=span, scale_band=fmax, samples=samples)
        seconds = time.perf_counter() - t0
        c = regulated_checks(body, samples, span, fmax)
        out = {"modes": body.checks["modes"], "size": body.size, "samples": len(samples) + 1,
               "range": list(span), "errors": [float(e) for e in
                                               c["regulated_frequency_errors"]]}
        out.update(seconds=seconds,
                   peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
        return out
    else:
        import scipy.sparse as sp
        from exudyn.FEM import FEMinterface, HCBstaticModeSelection

        from solvers.assembly import internal_force, prepare

        asm = prepare(model)
        _, _, K = internal_force(asm, static.final.reshape(-1), asm.unstressed)
        keep = np.sort(np.concatenate([np.arange(k, asm.n, 6) for k in (0, 2, 4)]))
        K, M = K[keep][:, keep].tocsr(), asm.M[keep][:, keep].tocsr()
        fixed = asm.dof.fixed[keep]
        K = (K + sp.diags(np.where(fixed, 1e6 * abs(K.diagonal()).max(), 0.0))).tocsr()
        M = (M + sp.diags(np.where(fixed, 1e-9 * M.diagonal().max(), 0.0))).tocsr()
        n_modes = int(sys.argv[-1])
        fem = FEMinterface()
        fem.nodes = {"Position": asm.X}
        fem.massMatrix, fem.stiffnessMatrix = M, K
        t0 = time.perf_counter()
        fem.ComputeHurtyCraigBamptonModes(
            boundaryNodesList=[[int(p)] for p in model.nodes.index(sup)], nEigenModes=n_modes,
            useSparseSolver=True, computationMode=HCBstaticModeSelection.RBE2)
        out = {"modes": n_modes, "size": fem.modeBasis["matrix"].shape[1]}
    out.update(seconds=time.perf_counter() - t0,
               peak_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
    return out


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--one":
        print(json.dumps(run(sys.argv[2], sys.argv[3], float(sys.argv[4]))))
        return 0
    ap = argparse.ArgumentParser()
    ap.add_argument("--laka", action="store_true", help="also the 2.2 km example (slow)")
    ap.add_argument("--regulated", action="store_true", help="also a body regulated over "
                    "the tension range the line can hang in (its samples form-found again)")
    args = ap.parse_args()
    cases = [("en50318", 10.0)] + ([("laka", 5.0)] if args.laka else [])
    print(f"{'line':<9}{'band':>7}{'tool':>8}{'modes':>7}{'seconds':>9}{'peak GB':>9}")
    for case, fmax in cases:
        res = {}
        for tool in ("ours", "exudyn"):
            cmd = [sys.executable, __file__, "--one", case, tool, str(fmax)]
            if tool == "exudyn":
                cmd.append(str(res["ours"]["modes"]))
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode:
                print(f"{case} {tool}: failed: {proc.stderr.strip().splitlines()[-1]}")
                continue
            res[tool] = json.loads(proc.stdout.strip().splitlines()[-1])
            r = res[tool]
            print(f"{case:<9}{fmax:6g}Hz{tool:>8}{r['modes']:7d}{r['seconds']:9.2f}"
                  f"{r['peak_gb']:9.2f}", flush=True)
        if len(res) == 2:
            print(f"{case}: Exudyn / ours wall time = "
                  f"{res['exudyn']['seconds'] / res['ours']['seconds']:.1f}")
        if args.regulated:
            proc = subprocess.run([sys.executable, __file__, "--one", case, "regulated",
                                   str(fmax)], capture_output=True, text=True)
            if proc.returncode:
                print(f"{case} regulated: failed: {proc.stderr.strip().splitlines()[-1]}")
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            print(f"{case:<9}{fmax:6g}Hz{'regul.':>8}{r['modes']:7d}{r['seconds']:9.2f}"
                  f"{r['peak_gb']:9.2f}  {r['samples']} samples over "
                  f"{r['range'][0]:g}-{r['range'][1]:g} T; against the full regulated line "
                  + ", ".join(f"{s:g} T {e * 100:.2f} %" for s, e in
                              zip(r["range"], r["errors"], strict=True)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
