"""Mesh convergence per case: every mesh the loop solved (intervals, shortest interval, iterations, time,
objective, peaks), the verdict and the estimated remaining error; optionally the check against a solve on
twice the final mesh (every interval bisected, started as the loop starts a refined mesh, ``refined_start``: the
final optimum carried over; without the loop's iteration budget) and uniform meshes for contrast.

    python benchmarks/mesh_convergence.py [--cases set2_cond4,set3_high_cond4] [--twice] [--uniform 100,200]
        [--set KEY=VALUE ...] [--json OUT.json] [--from SWEEP_DIR]

``--from SWEEP_DIR`` takes each case's converged loop from a finished case folder of a sweep (or solve) instead of
solving it again: its mesh history from summary.json, its final optimum from solution.npz; ``--twice`` then
solves only the bisected mesh.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.dotted import parse_assignment
from colloc_balance.solver.refinement import PEAK_KEYS, agreement, solve_from_carried
from colloc_balance.solver.refinement_rules import refined_start
from colloc_balance.solver.carry_over import carry_over
from colloc_balance.transcription.outcomes import peaks
from colloc_balance.solver.solve import solve
from colloc_balance.studies.case import load_case

ROOT = Path(__file__).resolve().parent.parent
SHORT = {"com_cm": "CoM cm", "trunk_deg": "trunk", "hip_flexion_deg": "hip", "knee_flexion_deg": "knee",
         "ankle_dorsiflexion_deg": "ankle+", "ankle_plantarflexion_deg": "ankle-"}


def row(label: str, intervals: int, h_min_ms: float, it: int, wall: float, obj: float, pk: dict) -> str:
    return (f"| {label} | {intervals} | {h_min_ms:.2f} | {it} | {wall:.1f} | {obj:,.1f} | "
            + " | ".join(f"{pk[k]:.3f}" for k in PEAK_KEYS) + " |")


def converged_loop(problem, case: str, from_dir: str | None):
    """(final solution, its mesh-convergence record, wall time s): the loop solved here, or read back from
    ``from_dir/<case>`` (the time then the loop's own, summed over its meshes)."""
    if from_dir is None:
        t = time.perf_counter()
        sol = solve(problem, print_level=0, converge=True, log=lambda line: print("   ", line, flush=True))
        return sol, sol.mesh_convergence, time.perf_counter() - t
    folder = Path(from_dir) / case
    summ = json.loads((folder / "summary.json").read_text())
    mc = {**summ["mesh"]["convergence"], "history": summ["mesh"]["history"]}
    print(f"    {case}: the converged loop of {folder}")
    return load_case(folder), mc, float(summ["solver"]["wall_time_s"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="set2_cond4,set3_high_cond4")
    ap.add_argument("--twice", action="store_true", help="also solve on twice the final mesh and compare")
    ap.add_argument("--uniform", default="", help="also solve uniform meshes of these interval counts")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--json", default=None, help="write every figure to this file")
    ap.add_argument("--from", dest="from_dir", default=None, metavar="SWEEP_DIR",
                    help="take each case's converged loop from SWEEP_DIR/<case> instead of solving it")
    args = ap.parse_args()
    overrides = dict(parse_assignment(a) for a in args.set)
    out = {}
    head = ("| mesh | intervals | shortest ms | iterations | Ipopt s | objective | "
            + " | ".join(SHORT[k] for k in PEAK_KEYS) + " |")
    for case in args.cases.split(","):
        problem = load_problem(ROOT / "problems" / f"{case}.yaml", overrides)
        sol, mc, total = converged_loop(problem, case, args.from_dir)
        print(f"\n{case}: {'converged' if mc['converged'] else 'NOT converged: ' + mc['reason']} in {total:.1f} s "
              f"({sum(r['iterations'] for r in mc['history'])} iterations over {len(mc['history'])} meshes)")
        print(head)
        print("|" + "---|" * (6 + len(PEAK_KEYS)))
        for k, r in enumerate(mc["history"]):
            print(row(f"round {k}", r["intervals"], 1e3 * r["min_interval_s"], r["iterations"], r["wall_time_s"],
                      r["objective"], r["peaks"]))
        est = mc["estimate"]
        print("estimated limit: objective " + ("?" if est["objective"]["limit"] is None else
                                                f"{est['objective']['limit']:,.1f}")
              + ", remaining error " + ", ".join(f"{SHORT.get(k, k)} {'?' if v is None else f'{v:.4g}'}"
                                                for k, v in mc["remaining_error"].items()))
        rec = {"history": mc["history"], "converged": mc["converged"], "total_s": total,
               "estimate": est, "remaining_error": mc["remaining_error"]}
        if args.twice:
            nodes = sol.ocp.nodes
            twice = np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])])
            t = time.perf_counter()
            fp = problem.with_nodes(twice)
            focp = build_ocp(fp)
            start = refined_start(problem)
            if start == "default":  # as the loop solves a refined mesh
                fine = solve(fp, print_level=0, converge=False)
            else:
                fine = solve_from_carried(focp, fp, carry_over(sol, focp), start, print_level=0)
            wall = time.perf_counter() - t
            ok, diffs = agreement({"objective": sol.objective, "peaks": peaks(sol)},
                                  {"objective": fine.objective, "peaks": peaks(fine)}, problem.mesh.convergence)
            print(row("twice the final", len(twice) - 1, 1e3 * np.diff(twice).min(), fine.iterations, wall,
                      fine.objective, peaks(fine)))
            print(f"final mesh against twice it: {'within' if ok else 'OUTSIDE'} the tolerances; objective "
                  f"{100 * diffs['objective_rel']:.3f} %, peaks " +
                  ", ".join(f"{SHORT[k]} {diffs[k]:.3f}" for k in PEAK_KEYS))
            rec["twice"] = {"objective": fine.objective, "peaks": peaks(fine), "iterations": fine.iterations,
                            "wall_time_s": wall, "within_tolerances": ok, "differences": diffs}
        for n in [int(v) for v in args.uniform.split(",") if v]:
            p = problem.with_intervals(n)
            u = solve(p, print_level=0, converge=False)
            print(row(f"uniform {n}", n, 1e3 * np.diff(u.ocp.nodes).min(), u.iterations, u.wall_time_s,
                      u.objective, peaks(u)))
            rec[f"uniform_{n}"] = {"objective": u.objective, "peaks": peaks(u), "iterations": u.iterations,
                                   "wall_time_s": u.wall_time_s}
        out[case] = rec
        print(flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
