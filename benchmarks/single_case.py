"""Wall time, iterations and NLP size of one case on the default mesh (speed goal: <= 10 s a case).

    python benchmarks/single_case.py [problems/set1_com.yaml] [--intervals N] [--derivatives structured|expanded]

Prints the time of each stage: building the OCP (symbolic, including the structured
derivatives), creating the Ipopt solver (with ``--derivatives expanded``: CasADi's expansion of
the whole NLP to SX and its symbolic Jacobian and Hessian), the Ipopt solve itself with the
wall time spent in each NLP function, and the forward re-check.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca

from colloc_balance.problem import DERIVATIVES, load_problem
from colloc_balance.verify.checks import forward_verdict, run_checks
from timed import timed_solve

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "set1_com.yaml"))
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--derivatives", choices=DERIVATIVES, default=None, help="override solver.derivatives")
    args = ap.parse_args()
    problem = load_problem(args.problem)
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    if args.derivatives:
        problem = replace(problem, solver=replace(problem.solver, derivatives=args.derivatives))
    ocp, solver, sol, secs = timed_solve(problem)
    t = time.perf_counter()
    checks = run_checks(sol)
    t_checks = time.perf_counter() - t
    fv = forward_verdict(sol, checks.stabilised)
    jac = ca.jacobian(ocp.nlp["g"], ocp.nlp["x"])
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"CasADi {ca.__version__}")
    print(f"case {problem.case}: {problem.mesh.intervals} intervals, {problem.mesh.scheme}, tendon {problem.tendon}, "
          f"derivatives {problem.solver.derivatives}")
    print(f"NLP: {ocp.layout.size} variables, {len(ocp.lbg)} constraints, {jac.nnz()} Jacobian non-zeros")
    print(f"build OCP      {secs['build']:8.2f} s")
    print(f"create solver  {secs['create']:8.2f} s")
    print(f"Ipopt solve    {secs['solve']:8.2f} s   {sol.iterations} iterations, {sol.status}, "
          f"{secs['solve'] / max(1, sol.iterations) * 1e3:.0f} ms/iteration")
    ev = solver.eval_times_s()
    print("  of which function evaluations: " + ", ".join(f"{k} {v:.2f} s" for k, v in ev.items()))
    ct = checks.wall_time_s
    print(f"forward checks {t_checks:8.2f} s   stabilised replay {ct['stabilised_replay']:.2f} s "
          f"({ct['stabilised_replay'] / secs['solve']:.2f} x the solve; verdict "
          f"{'accepted' if fv['accepted'] else 'REJECTED: ' + ', '.join(fv['failed'])}, gap {fv['max_joint_gap_deg']:.3f} deg, "
          f"correction {fv['max_feedback_correction']:.4f}), open-loop replay {ct['open_loop_replay']:.2f} s, "
          f"per-interval check {ct['per_interval_check']:.2f} s")
    print(f"total          {sum(secs.values()) + t_checks:8.2f} s   (goal: solve <= 10 s, stretch 5 s)")


if __name__ == "__main__":
    main()
