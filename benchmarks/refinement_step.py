"""Where a refined mesh's iterations go: one refinement step of a finished case (its final mesh -> the mesh the
convergence loop would solve next), warm-started exactly as the loop does (``carry_over``, ``warm_mu_init``),
under Ipopt option variants.

    python benchmarks/refinement_step.py CASE_FOLDER [--variant NAME:KEY=VALUE,KEY=VALUE ...] [--max-iterations N]
    python benchmarks/refinement_step.py --mesh CHECKPOINT/mesh_00.npz --problem PROBLEM.yaml [--set KEY=VALUE] ...

Each variant is solved from the same carried start (but see ``multipliers`` below), its objective scaled as from the default guess as the loop
scales it (``refinement.guess_objective_scaling``); the pseudo-option ``objective_scaling=own`` leaves Ipopt's own
gradient-based scaling at the carried point instead, and ``multipliers=least-squares`` starts from the carried
constraint multipliers corrected to make the Lagrangian's gradient as small as they can (``least_squares_multipliers``).
``shipped`` (no options changed) is always first. Per variant
it prints the status, iterations, wall time and time per iteration, the objective, the iterations with an inertia
correction (the regularisation column of Ipopt's log is not '-') and Ipopt's own timers (search directions, back
solves, function evaluations); then the largest violation of the carried start by constraint block (collocation
defects, the rest: point equalities, support rows, law rows) and its dual residual (the Lagrangian's gradient),
before and after that correction. ``--mesh`` reads a mesh a convergence loop kept in its checkpoint folder
(``mesh_NN.npz``) as the solution of ``--problem`` on that mesh, for a step the loop has not finished.
"""
from __future__ import annotations

import argparse
import json
import re
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from colloc_balance.solver.ipopt import Solver, solution_from_vectors
from colloc_balance.solver.carry_over import Guess, carry_over
from colloc_balance.solver.local_sensitivity import _derivative_functions, _sparse
from colloc_balance.problem.dotted import parse_assignment
from colloc_balance.problem.problem_file import load_problem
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


def dual_residual(ocp, problem, guess) -> tuple[np.ndarray, np.ndarray, object]:
    """(r, grad f, J) at ``guess``: r = grad f + J^T lam_g + lam_x, the Lagrangian's gradient (zero at an optimum)."""
    grad_f, jac_g, _ = _derivative_functions(ocp)
    p = ocp.parameters(problem)
    g = np.array(grad_f(guess.w, p)[1]).ravel()
    jac = _sparse(jac_g(guess.w, p)[1]).tocsr()
    return g + jac.T @ guess.lam_g + guess.lam_x, g, jac


def least_squares_multipliers(guess, residual: tuple, damping: float = 1e-8) -> Guess:
    """``guess`` with its constraint multipliers corrected by the d minimising |r + J^T d|^2 + damping' |d|^2
    (damping' = ``damping`` times the largest diagonal entry of J J^T; ``residual``: ``dual_residual`` at
    ``guess``): the carried multipliers keep what the rows' Jacobian cannot see, and lose what leaves the
    Lagrangian's gradient off zero."""
    r, _, jac = residual
    normal = (jac @ jac.T).tocsc()
    normal = normal + sp.identity(normal.shape[0], format="csc") * (damping * normal.diagonal().max())
    d = splu(normal, permc_spec="COLAMD").solve(-(jac @ r))
    return Guess(guess.w, guess.lam_g + d, guess.lam_x)


def dual_summary(ocp, residual: tuple, first_points: int = 3) -> dict:
    """The size of ``residual`` (``dual_residual``'s): its largest entry relative to the objective's largest
    gradient entry, and how many state and control entries past the first ``first_points`` points are above 1 %
    of it."""
    r, g, _ = residual
    scale = np.abs(g).max()
    x_idx, u_idx = (np.asarray(a).astype(int) for a in ocp.layout.split(np.arange(ocp.w0.size, dtype=float))[:2])
    inner = np.r_[np.abs(r[x_idx[:, first_points:]]).ravel(), np.abs(r[u_idx[:, first_points:]]).ravel()]
    return {"max |r| / max |grad f|": float(np.abs(r).max() / scale),
            "interior entries above 1 %": int((inner > 1e-2 * scale).sum())}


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
    inf_pr = (sol.history or {}).get("inf_pr") or [float("nan")]
    return {"status": sol.status, "iterations": sol.iterations, "wall_s": wall, "objective": sol.objective,
            "infeasibility": float(inf_pr[-1]), "corrected": corrected, **timers}


def kept_mesh(npz: str, problem_file: str, sets: list[str]):
    """The Solution of ``problem_file`` (with ``sets`` overrides) on the mesh of a loop's kept ``mesh_NN.npz``."""
    overrides = dict(parse_assignment(item) for item in sets)
    with np.load(npz) as data:
        w, lam_g, lam_x, nodes = (data[k] for k in ("w", "lam_g", "lam_x", "nodes_s"))
        meta = json.loads(str(data["meta"])) if "meta" in data.files and data["meta"].ndim == 0 else {}
    problem = load_problem(problem_file, overrides or None).with_nodes(nodes)
    ocp = build_ocp(problem)
    if ocp.w0.size != w.size or lam_x.size != w.size or len(ocp.lbg) != lam_g.size:
        raise SystemExit(f"{npz}: its vectors ({w.size} variables, {lam_g.size} rows) are not {problem_file}'s NLP on "
                         f"that mesh ({ocp.w0.size}, {len(ocp.lbg)}): another configuration")
    sol = solution_from_vectors(ocp, problem, w, lam_g, lam_x)
    kept = meta.get("objective")  # an NLP of the same size but other weights (a missing --set) gives another value
    if kept is not None and abs(sol.objective - kept) > 1e-6 * max(1.0, abs(kept)):
        raise SystemExit(f"{npz}: its objective was {kept:.10g}, {problem_file} gives {sol.objective:.10g} at its "
                         "vectors: another configuration (an override missing from --set?)")
    return sol


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case_folder", nargs="?", help="a finished case folder (summary.json, solution.npz) solved with "
                    "mesh convergence")
    ap.add_argument("--mesh", help="instead: a mesh a loop kept in its checkpoint folder (mesh_NN.npz), with --problem")
    ap.add_argument("--problem", help="the problem file of --mesh")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an override of --problem")
    ap.add_argument("--variant", action="append", default=[], help="NAME:KEY=VALUE,... raw Ipopt options")
    ap.add_argument("--max-iterations", type=int, default=1000)
    ap.add_argument("--cold", action="store_true", help="also solve the refined mesh from the default guess (what "
                    "the loop does under the spline), first")
    args = ap.parse_args()
    if (args.case_folder is None) == (args.mesh is None) or (args.mesh is None) != (args.problem is None) or \
            (args.set and args.mesh is None):
        ap.error("give a case folder, or --mesh with --problem (and any --set)")
    variants = [(text, *parse_variant(text)) for text in args.variant]
    for text, _, opts in variants:
        if opts.get("multipliers", "least-squares") != "least-squares":
            ap.error(f"--variant {text}: multipliers=least-squares is the only value")
    try:
        sol = load_case(args.case_folder) if args.mesh is None else kept_mesh(args.mesh, args.problem, args.set)
    except ValueError as exc:  # a malformed --set
        ap.error(str(exc))
    nodes = next_mesh(sol)
    problem = sol.problem.with_nodes(nodes)
    ocp = build_ocp(problem)
    guess = carry_over(sol, ocp)
    print(f"{args.case_folder or args.mesh}: {len(sol.ocp.nodes) - 1} -> {len(nodes) - 1} intervals ({ocp.w0.size} variables), "
          f"warm_mu_init {problem.mesh.convergence.warm_mu_init:g}", flush=True)
    print("carried start, largest violation:", start_violation(ocp, problem, guess.w), flush=True)
    residual = dual_residual(ocp, problem, guess)
    print("carried start, dual residual:", dual_summary(ocp, residual), flush=True)
    corrected = None
    if any("multipliers" in opts for _, _, opts in variants):  # a sparse LU of J J^T: minutes on the 3D model
        t = time.perf_counter()
        corrected = least_squares_multipliers(guess, residual)
        print(f"least-squares multipliers ({time.perf_counter() - t:.0f} s), dual residual:",
              dual_summary(ocp, dual_residual(ocp, problem, corrected)), flush=True)
    print("| variant | status | iterations | wall s | s / iteration | objective | last infeasibility | "
          "inertia-corrected iterations | search directions s | back solves s | evaluations s |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|", flush=True)
    runs = ([("cold (default guess)", {}, None)] if args.cold else []) + [("shipped", {}, guess)] + \
        [(text, opts, corrected if opts.pop("multipliers", None) else guess) for text, _, opts in variants]
    for label, options, start in runs:
        r = solve_variant(problem, start, options, args.max_iterations)
        print(f"| {label} | {r['status']} | {r['iterations']} | {r['wall_s']:.1f} | "
              f"{r['wall_s'] / max(r['iterations'], 1):.2f} | {r['objective']:.10g} | {r['infeasibility']:.2g} | "
              f"{r['corrected']} | "
              f"{r['ComputeSearchDirection']:.1f} | {r['LinearSystemBackSolve']:.1f} | {r['Function Evaluations']:.1f} |",
              flush=True)


if __name__ == "__main__":
    main()
