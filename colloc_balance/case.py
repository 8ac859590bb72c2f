"""One case end to end: build, solve, forward re-check, write the result folder."""
from __future__ import annotations

from pathlib import Path

from .output_folder import check_output_folder, remove_partial_folders
from .problem import Problem, load_problem
from .results import format_summary
from .solve import Solution, solve
from .sweep import _attempt, write_checked_case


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
    summ = write_checked_case(out_dir, problem, sol, [{**_attempt(start, sol), "chosen": True}])
    log(format_summary(summ))
    log(f"wrote {Path(out_dir) / problem.case}/")
    return sol, summ
