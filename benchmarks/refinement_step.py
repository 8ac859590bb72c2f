"""Where a refined mesh's iterations go: one refinement step of a finished case (its final mesh -> the mesh the
convergence loop would solve next), warm-started exactly as the loop does (``carry_over``, ``warm_mu_init``),
under Ipopt option variants.

    python benchmarks/refinement_step.py CASE_FOLDER [--variant NAME:KEY=VALUE,KEY=VALUE ...] [--max-iterations N]

Each variant is solved from the same carried start, its objective scaled as from the default guess as the loop
scales it (``refinement.guess_objective_scaling``); the pseudo-option ``objective_scaling=own`` leaves Ipopt's own
gradient-based scaling at the carried point instead. ``shipped`` (no options changed) is always first. Per variant
it prints the status, iterations, wall time and time per iteration, the objective, the iterations with an inertia
correction (the regularisation column of Ipopt's log is not '-') and Ipopt's own timers (search directions, back
solves, function evaluations); then the largest violation of the carried start by constraint block (collocation
defects, the rest: point equalities, support rows, law rows).
"""
from __future__ import annotations

import argparse
import re
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from colloc_balance.solver.ipopt import Solver
from colloc_balance.solver.carry_over import carry_over
from colloc_balance.solver.refinement import guess_objective_scaling
from colloc_balance.solver.refinement_rules import next_mesh as loop_next_mesh, refinement_rule
from colloc_balance.studies.case import load_case
from colloc_balance.transcription.ocp import build_ocp

TIMERS = ("ComputeSearchDirection", "LinearSystemBackSolve", "Function Evaluations", "OverallAlgorithm")


def parse_variant(text: str) -> tuple[str, dict]:
    """``"mu11:mu_init=1e-11,mu_strategy=adaptive"`` -> ("mu11", {"mu_init": 1e-11, "mu_strategy": "adaptive"})."""
    name, _, opts = text.partition(":")
    out = {}
    for item in filter(None, opts.split(",")):
        k, _, v = item.partition("=")
        try:
            out[k] = int(v) if re.fullmatch(r"-?\d+", v) else float(v)
        except ValueError:
            out[k] = v
    return name, out


def next_mesh(sol) -> np.ndarray:
    """The node times (s) the convergence loop would solve after ``sol``'s mesh, by the problem's own rule
    (``refinement_rule``: the excitation indicator under free excitations, every interval halved under the spline)."""
    return loop_next_mesh(sol, sol.problem.mesh.convergence, refinement_rule(sol.problem))[1]


def start_violation(ocp, problem, w: np.ndarray) -> dict:
    """Largest constraint violation of ``w`` in the defect rows and in all the other rows."""
    g = ca.Function("g", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["g"]])
    v = np.array(g(w, ocp.parameters(problem))).ravel()
    viol = np.maximum(ocp.lbg - v, 0) + np.maximum(v - ocp.ubg, 0)
    n_def = (len(ocp.times) - 1) * len(ocp.x_scale)  # the defects come first, one block of n_x per point step
    return {"defects": float(viol[:n_def].max()), "other rows": float(viol[n_def:].max()),
            "other rows above 1e-3": int((viol[n_def:] > 1e-3).sum())}


def solve_variant(problem, guess, options: dict, max_iterations: int) -> dict:
    """One solve from ``guess`` (the carried start, warm at ``warm_mu_init``) or, ``guess`` None, from the default
    guess as a cold solve."""
    log = Path(tempfile.mkstemp(suffix=".log")[1])
    options = dict(options)
    own_scaling = options.pop("objective_scaling", "") == "own"
    extra = {**problem.solver.ipopt, **options, "print_timing_statistics": "yes", "output_file": str(log),
             "file_print_level": 5}
    p = replace(problem, solver=replace(problem.solver, ipopt=extra, max_iterations=max_iterations))
    warm = guess is not None
    ocp = build_ocp(p)
    scaling = None if not warm or own_scaling else guess_objective_scaling(ocp, p, guess.w)
    solver = Solver(ocp, warm=warm, print_level=0, obj_scaling_factor=scaling,
                    **({"mu_init": p.mesh.convergence.warm_mu_init} if warm else {}))
    t = time.perf_counter()  # the solve only, not the build
    sol = solver.solve(p, guess)
    wall = time.perf_counter() - t
    text = log.read_text()
    log.unlink()
    timers = {}
    for k in TIMERS:
        m = re.search(rf"^\s*{re.escape(k)}\.*:\s*[\d.]+ \(sys:\s*[\d.]+ wall:\s*([\d.]+)\)", text, re.M)
        timers[k] = float(m.group(1)) if m else float("nan")
    rows = [ln.split() for ln in text.splitlines() if re.match(r"^\s*\d+r?\s", ln)]
    corrected = sum(1 for c in rows if len(c) >= 10 and c[6] != "-")
    return {"status": sol.status, "iterations": sol.iterations, "wall_s": wall, "objective": sol.objective,
            "corrected": corrected, **timers}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case_folder", help="a finished case folder (summary.json, solution.npz) solved with mesh convergence")
    ap.add_argument("--variant", action="append", default=[], help="NAME:KEY=VALUE,... raw Ipopt options")
    ap.add_argument("--max-iterations", type=int, default=1000)
    ap.add_argument("--cold", action="store_true", help="also solve the refined mesh from the default guess (what "
                    "the loop does under the spline), first")
    args = ap.parse_args()
    sol = load_case(args.case_folder)
    nodes = next_mesh(sol)
    problem = sol.problem.with_nodes(nodes)
    ocp = build_ocp(problem)
    guess = carry_over(sol, ocp)
    print(f"{args.case_folder}: {len(sol.ocp.nodes) - 1} -> {len(nodes) - 1} intervals ({ocp.w0.size} variables), "
          f"warm_mu_init {problem.mesh.convergence.warm_mu_init:g}", flush=True)
    print("carried start, largest violation:", start_violation(ocp, problem, guess.w), flush=True)
    print("| variant | status | iterations | wall s | s / iteration | objective | inertia-corrected iterations | "
          "search directions s | back solves s | evaluations s |\n|---|---|---|---|---|---|---|---|---|---|", flush=True)
    runs = ([("cold (default guess)", {}, None)] if args.cold else []) + [("shipped", {}, guess)] + \
        [(*parse_variant(v), guess) for v in args.variant]
    for name, options, start in runs:
        r = solve_variant(problem, start, options, args.max_iterations)
        print(f"| {name} {options or ''} | {r['status']} | {r['iterations']} | {r['wall_s']:.1f} | "
              f"{r['wall_s'] / max(r['iterations'], 1):.2f} | {r['objective']:.10g} | {r['corrected']} | "
              f"{r['ComputeSearchDirection']:.1f} | {r['LinearSystemBackSolve']:.1f} | {r['Function Evaluations']:.1f} |",
              flush=True)


if __name__ == "__main__":
    main()
