"""One case on a coarse mesh: solve it, check it by forward simulation, write its folder and page.

    python examples/one_case.py [--intervals 20] [--out examples_out]

The study's set1_com weighting (CoM excursion and effort) on the shipped sagittal model. With mesh convergence
off, the figures are those of this mesh, not the problem's: drop ``converge=False`` to refine until two meshes
agree (a few minutes).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import colloc_balance as cb

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=20, help="mesh intervals (default 20: a coarse look)")
    ap.add_argument("--out", default="examples_out", help="output folder (default examples_out)")
    args = ap.parse_args()

    problem = cb.load_problem(PROBLEMS / "set1_com.yaml").with_intervals(args.intervals)
    sol = cb.solve(problem, converge=False, print_level=0)
    checks = cb.run_checks(sol)
    summary = cb.write_case(args.out, sol, checks, problem.config_hash())
    print(cb.format_summary(summary))
    print(f"open {Path(args.out) / problem.case / 'index.html'} in a browser")


if __name__ == "__main__":
    main()
