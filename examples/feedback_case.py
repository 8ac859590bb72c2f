"""A delayed-feedback case: instead of a planned excitation pattern, a law that reads the CoM and trunk signals
100 ms late sets every excitation; the law's gains are optimised, and the policy replay runs the law through its
own delay in a forward simulation.

    python examples/feedback_case.py [--intervals 20] [--out examples_out]

``problems/feedback/set1_com.yaml``: the set1_com weighting with the shared law of ``problems/feedback/law.yaml``.
The mesh loop is off here: a coarse look (the shipped law is designed on 90 intervals).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import colloc_balance as cb

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=20, help="mesh intervals (default 20)")
    ap.add_argument("--out", default="examples_out", help="output folder (default examples_out)")
    args = ap.parse_args()

    problem = cb.load_problem(PROBLEMS / "feedback" / "set1_com.yaml").with_intervals(args.intervals)
    sol = cb.solve(problem, converge=False, print_level=0)
    checks = cb.run_checks(sol)
    summary = cb.write_case(args.out, sol, checks, problem.config_hash())
    print(cb.format_summary(summary))


if __name__ == "__main__":
    main()
