"""Effort scale of each effort measure by the study's calibration rule (formulation section 6).

The shipped scale (``effort_scale`` in problems/base.yaml, for ``activation_squared``) makes the
effort term of the k_x = 20, k_theta = 100 case (set2_cond3) of the same order as its CoM + trunk
terms. For another measure E the same rule is applied at the same optimum: the scale that gives
the *same effort term* there,

    s_E = s_squared * S[sum a^2] / S[E(a)]        (both integrals along the set2_cond3 optimum),

so that switching the measure changes what effort means, not how much it weighs. The script
solves set2_cond3 with the shipped measure, prints s_E for every measure, then re-solves set2_cond3
with each measure at its own scale and prints effort / (CoM + trunk) at each optimum.

    python benchmarks/effort_scale.py [--intervals N]
"""
from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path


from colloc_balance.problem import cost as cost_mod
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import EFFORT_MEASURES
from colloc_balance.solver.solve import solve

ROOT = Path(__file__).resolve().parent.parent


def effort_integral(sol, measure: str) -> float:
    """S[E(a)] along a solution: the quadrature of the measure of its activations."""
    n_q, n_m = sol.ocp.model.n_q, sol.ocp.model.n_muscles
    a = sol.states[2 * n_q:2 * n_q + n_m]
    return float(cost_mod.effort_sum(a, measure, cost_mod.effort_weights(sol.ocp.model, measure)) @ sol.ocp.quad_window_s)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", type=int, default=None)
    args = ap.parse_args()
    base = load_problem(ROOT / "problems" / "set2_cond3.yaml")
    if args.intervals:
        base = base.with_intervals(args.intervals)
    ref = solve(base, print_level=0)
    print(f"set2_cond3 ({base.effort_measure}, scale {base.effort_scale:g}): {ref.status}, objective "
          f"{ref.objective:.6g}, effort/(CoM+trunk) {ref.terms['effort'] / (ref.terms['com'] + ref.terms['trunk']):.3f}")
    s_ref = effort_integral(ref, base.effort_measure)
    for measure in EFFORT_MEASURES:
        scale = base.effort_scale * s_ref / effort_integral(ref, measure)
        own = solve(replace(base, effort_measure=measure, effort_scale=scale), print_level=0)
        ratio = own.terms["effort"] / (own.terms["com"] + own.terms["trunk"])
        print(f"  {measure:38s} effort_scale {scale:10.1f}   at its own optimum ({own.status}, "
              f"{own.iterations} iterations): effort/(CoM+trunk) {ratio:.3f}")


if __name__ == "__main__":
    main()
