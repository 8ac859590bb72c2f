"""One case end to end: build, solve, forward re-check, write the result folder."""
from __future__ import annotations

from pathlib import Path

from .problem import Problem, load_problem
from .results import format_summary, write_case
from .simulate import forward_simulate, interval_check
from .solve import Solution, solve


def run_case(problem: Problem | str | Path, out_dir: str | Path, guess: Solution | None = None,
             print_level: int | None = None, log=print) -> tuple[Solution, dict]:
    """Solve ``problem``, re-check it by forward simulation and write ``out_dir/<case>/``."""
    if not isinstance(problem, Problem):
        problem = load_problem(problem)
    sol = solve(problem, guess=guess, print_level=print_level)
    fwd = forward_simulate(sol)
    summ = write_case(out_dir, sol, fwd, problem.config_hash(), interval_errors_deg=interval_check(sol))
    log(format_summary(summ))
    log(f"wrote {Path(out_dir) / problem.case}/")
    return sol, summ
