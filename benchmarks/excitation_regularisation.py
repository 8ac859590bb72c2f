"""What the optional excitation regularisation (``effort.excitation_weight`` r) does to converged answers:
for each case and each r, the mesh-converged solve (meshes, final interval count, iterations, time), the
objective, the study's part of it (the objective without the ``excitation_effort`` term) and every peak, with
the peaks' differences from r = 0 (the study's cost) — so a user sees what the smoothing costs in accuracy and
buys in time.

    python benchmarks/excitation_regularisation.py [--cases set1_trunk,set3_high_cond4] [--weights 0,0.01,0.1]
        [--set KEY=VALUE ...] [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.dotted import parse_assignment
from colloc_balance.solver.refinement import PEAK_KEYS
from colloc_balance.solver.solve import solve
from colloc_balance.transcription.outcomes import peaks

ROOT = Path(__file__).resolve().parent.parent
SHORT = {"com_cm": "CoM cm", "trunk_deg": "trunk", "hip_flexion_deg": "hip", "knee_flexion_deg": "knee",
         "ankle_dorsiflexion_deg": "ankle+", "ankle_plantarflexion_deg": "ankle-"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="set1_trunk,set3_high_cond4")
    ap.add_argument("--weights", default="0,0.01,0.1", help="values of effort.excitation_weight, 0 first")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", default=None, help="write every figure to this file")
    args = ap.parse_args()
    overrides = dict(parse_assignment(a) for a in args.set)
    weights = [float(v) for v in args.weights.split(",")]
    out = {}
    print("| case | r | converged | meshes (intervals) | iterations | time s | objective | study's part | "
          + " | ".join(SHORT[k] for k in PEAK_KEYS) + " | largest peak change vs r=0 |")
    print("|" + "---|" * (9 + len(PEAK_KEYS)))
    for case in args.cases.split(","):
        ref = None
        for r in weights:
            problem = load_problem(ROOT / "problems" / f"{case}.yaml", {**overrides, "effort.excitation_weight": r})
            t = time.perf_counter()
            sol = solve(problem, print_level=0, converge=True, log=lambda line: print("   ", line, flush=True))
            total = time.perf_counter() - t
            mc = sol.mesh_convergence or {"converged": None, "history": [{"intervals": len(sol.ocp.nodes) - 1,
                                                                         "iterations": sol.iterations}]}
            pk = peaks(sol)
            study = sol.objective - sol.terms.get("excitation_effort", 0.0)
            if ref is None:
                ref = pk
            change = {k: abs(pk[k] - ref[k]) for k in PEAK_KEYS}
            worst = max(change, key=change.get)
            meshes = " > ".join(str(h["intervals"]) for h in mc["history"])
            its = sum(h["iterations"] for h in mc["history"])
            print(f"| {case} | {r:g} | {mc['converged']} | {meshes} | {its} | {total:.1f} | {sol.objective:,.1f} | "
                  f"{study:,.1f} | " + " | ".join(f"{pk[k]:.3f}" for k in PEAK_KEYS)
                  + f" | {SHORT[worst]} {change[worst]:.3f} |", flush=True)
            out[f"{case}@{r:g}"] = {"case": case, "excitation_weight": r, "converged": mc["converged"],
                                    "meshes": [h["intervals"] for h in mc["history"]], "iterations": its,
                                    "time_s": total, "objective": sol.objective, "study_objective": study,
                                    "terms": dict(sol.terms), "peaks": pk, "peak_change_vs_first": change}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
