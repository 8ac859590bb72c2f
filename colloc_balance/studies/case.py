"""One case end to end: build, solve, forward re-check, write the result folder; and the record of
each start a case was solved from (``attempts`` in summary.json), shared by sweeps and sensitivity."""
from __future__ import annotations

from pathlib import Path

from colloc_balance.output.folders import check_output_folder, remove_partial_folders
from colloc_balance.problem.problem_file import Problem, load_problem
from colloc_balance.output.results import format_summary
from colloc_balance.solver.ipopt import Solution
from colloc_balance.solver.solve import solve


def attempt_record(label: str, sol) -> dict:
    """One start of a case as recorded in summary.json ``attempts`` (with mesh convergence: summed over
    its meshes, and its final mesh size)."""
    from colloc_balance.solver.refinement import mesh_totals
    from colloc_balance.transcription.outcomes import peaks

    iterations, wall = mesh_totals(sol)
    rec = {"start": label, "status": sol.status, "success": bool(sol.success), "iterations": iterations,
           "wall_time_s": wall, "objective": float(sol.objective), "peaks": peaks(sol),
           "intervals": int(len(sol.ocp.nodes) - 1)}
    if sol.mesh_convergence is not None:
        rec["mesh_converged"] = bool(sol.mesh_convergence["converged"])
    return rec


def solve_with_fallback(problem: Problem, cold, warm_factory, guess, label: str):
    """Warm start from ``guess`` (when given); on failure retry from the default guess.
    Returns (solution, attempts); ``cold()`` and ``warm_factory()`` give the solvers on demand."""
    attempts = []
    if guess is not None:
        sol = warm_factory().solve(problem, guess)
        attempts.append(attempt_record(label, sol))
        if sol.success:
            return sol, attempts
    sol = cold().solve(problem)
    attempts.append(attempt_record("default guess", sol))
    return sol, attempts


def write_checked_case(out, problem: Problem, sol, attempts: list) -> dict:
    """Forward re-check and the atomic case folder, with the primal-dual solution for warm starts."""
    from colloc_balance.output.results import write_case
    from colloc_balance.verify.checks import run_checks

    return write_case(out, sol, run_checks(sol), problem.config_hash(), attempts,
                      extra_files={"solution.npz": {"w": sol.w, "lam_g": sol.lam_g, "lam_x": sol.lam_x,
                                                    "nodes_s": sol.ocp.nodes}})


def run_case(problem: Problem | str | Path, out_dir: str | Path, guess: Solution | None = None,
             print_level: int | None = None, log=print) -> tuple[Solution, dict]:
    """Solve ``problem``, re-check it by forward simulation and write ``out_dir/<case>/``
    (with ``solution.npz``, so a later sweep can resume from or warm-start on it)."""
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    out_dir = check_output_folder(out_dir, n_cases=1, n_points=problem.n_points)  # before a minute of solving
    remove_partial_folders(out_dir)
    sol = solve(problem, guess=guess, print_level=print_level, log=log)
    start = "default guess" if guess is None else "warm from the given solution"
    summ = write_checked_case(out_dir, problem, sol, [{**attempt_record(start, sol), "chosen": True}])
    log(format_summary(summ))
    log(f"wrote {Path(out_dir) / problem.case}/")
    return sol, summ
