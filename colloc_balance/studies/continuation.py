"""Continuation along one cost weight: one built NLP, each point warm-started from the previous
optimum (``colloc-balance continue``)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from colloc_balance.output.folders import check_output_folder
from colloc_balance.problem.problem_file import Problem
from colloc_balance.studies.case import attempt_record, solve_with_fallback, write_checked_case


def run_continuation(problem: Problem, param: str, values: list[float], out: str | Path, log=print,
                     print_level: int = 0) -> list[dict]:
    """Walk ``param`` (a cost weight) through ``values`` with one built NLP, each point warm-started
    from the previous solution; writes ``OUT/<case>_<param>_<value>/`` per point. With mesh convergence
    on, the first point converges its mesh and the walk runs on that mesh (one NLP for the whole path).
    ``print_level``: Ipopt's, for every solve."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.refinement import solve_converged
    from colloc_balance.output.results import format_summary
    from colloc_balance.solver.ipopt import Solver

    if param not in problem.weights:
        raise ValueError(f"--param {param!r}: expected one of {sorted(problem.weights)}")
    out = check_output_folder(out, n_cases=len(values), n_points=problem.n_points)
    solvers: dict = {}
    prev = None
    summaries = []
    for k, v in enumerate(values):
        name = f"{problem.case}_{param}_{v:g}"
        p = replace(problem.with_weights(**{param: v}), case=name)
        if k == 0 and problem.mesh.convergence.enabled:
            sol = solve_converged(p, print_level=print_level, log=lambda line: log("    " + line))
            attempts = [attempt_record("default guess", sol)]
            problem = problem.on_fixed_mesh(sol.ocp.nodes)
            log(f"the walk goes on on the converged mesh of {name} ({len(sol.ocp.nodes) - 1} intervals)")
        else:
            if "ocp" not in solvers:
                solvers["ocp"] = build_ocp(p)

            def solver(warm: bool):  # one compiled solver of each kind for the whole path
                if warm not in solvers:
                    solvers[warm] = Solver(solvers["ocp"], warm=warm, print_level=print_level)
                return solvers[warm]
            sol, attempts = solve_with_fallback(p, lambda: solver(False), lambda: solver(True), prev,
                                                "warm from previous point")
        summ = write_checked_case(out, p, sol, attempts)
        log(format_summary(summ))
        summaries.append(summ)
        prev = sol if sol.success else prev
    return summaries
