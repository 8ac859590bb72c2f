"""The 3D model pushed sideways: the floor slides toward the right under both feet, each leg free.

    python examples/sideways_3d.py [--intervals 8] [--out examples_out]

Beyond the study (whose platform moved backward): gait2392 in 3D with both feet held on the platform, 92
muscles, each leg's excitations its own. On a coarse mesh with free excitations (one value per mesh node) this
takes a few minutes; the figures are that mesh's. The CoM and trunk signals are measured along the direction of
the motion, and the per-leg peaks show the two legs doing different things.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import colloc_balance as cb

PROBLEMS = Path(__file__).resolve().parent.parent / "problems" / "3d"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=8, help="mesh intervals (default 8: a coarse look)")
    ap.add_argument("--out", default="examples_out", help="output folder (default examples_out)")
    args = ap.parse_args()

    problem = cb.load_problem(PROBLEMS / "sideways_right.yaml", {"excitation.parameterisation": "mesh"})
    problem = problem.with_intervals(args.intervals)
    sol = cb.solve(problem, converge=False, print_level=0)
    checks = cb.run_checks(sol)
    summary = cb.write_case(args.out, sol, checks, problem.config_hash())
    print(cb.format_summary(summary))
    legs = summary["peaks_3d"]
    for joint in ("hip_adduction", "knee_flexion", "ankle_dorsiflexion", "subtalar_angle"):
        print(f"{joint}: right {legs[f'{joint}_r_deg']:.1f} deg, left {legs[f'{joint}_l_deg']:.1f} deg")
    print(f"open {Path(args.out) / problem.case / 'index.html'} in a browser")


if __name__ == "__main__":
    main()
