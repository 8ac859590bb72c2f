"""Wall time, iterations and NLP size of one case on the default mesh (speed goal: <= 10 s a case).

    python benchmarks/single_case.py [problems/set1_com.yaml] [--intervals N] [--derivatives structured|expanded]
    python benchmarks/single_case.py --all [problems/table2.yaml] [--intervals N]

``--all`` solves every case of the sweep file from the default guess (cold), each in its own
process (so the peak memory printed is that case's), and prints one row per case with the median
and the largest time.

Prints the time of each stage: building the OCP (symbolic, including the structured
derivatives), creating the Ipopt solver (with ``--derivatives expanded``: CasADi's expansion of
the whole NLP to SX and its symbolic Jacobian and Hessian), the Ipopt solve itself with the
wall time spent in each NLP function, and the forward re-check.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import DERIVATIVES
from colloc_balance.verify.checks import forward_verdict, run_checks
from timed import timed_solve

ROOT = Path(__file__).resolve().parent.parent


def all_cases(sweep: Path, intervals: int | None) -> None:
    """Every case of ``sweep`` cold, one process each; a table with median and largest times."""
    import yaml

    cases = [sweep.parent / c["problem"] for c in yaml.safe_load(sweep.read_text())["cases"]]
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"CasADi {ca.__version__}; {len(cases)} cases of {sweep.name}, cold starts, one process each")
    print(f"{'case':<16} {'iterations':>10} {'Ipopt s':>8} {'set-up s':>8} {'checks s':>8} {'objective':>12} "
          f"{'peak MB':>8}  status / verdicts")
    rows = []
    for f in cases:
        cmd = [sys.executable, __file__, str(f), "--json"] + (["--intervals", str(intervals)] if intervals else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        rows.append(r)
        verdicts = f"colloc {'ok' if r['collocation_accepted'] else 'REJECTED'}, forward {'ok' if r['forward_accepted'] else 'REJECTED'}"
        print(f"{r['case']:<16} {r['iterations']:>10d} {r['solve_s']:>8.1f} {r['build_s'] + r['create_s']:>8.1f} "
              f"{r['checks_s']:>8.1f} {r['objective']:>12.2f} {r['peak_mb']:>8.0f}  {r['status']}; {verdicts}", flush=True)
    solve = [r["solve_s"] for r in rows]
    total = [r["solve_s"] + r["build_s"] + r["create_s"] for r in rows]
    print(f"Ipopt: median {statistics.median(solve):.1f} s, largest {max(solve):.1f} s "
          f"({max(rows, key=lambda r: r['solve_s'])['case']}), sum {sum(solve):.0f} s; with set-up: median "
          f"{statistics.median(total):.1f} s, largest {max(total):.1f} s; iterations median "
          f"{statistics.median([r['iterations'] for r in rows]):.0f}; peak memory largest "
          f"{max(r['peak_mb'] for r in rows):.0f} MB (goal: median <= 10 s, none > 20 s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "set1_com.yaml"))
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--derivatives", choices=DERIVATIVES, default=None, help="override solver.derivatives")
    ap.add_argument("--all", action="store_true", help="every case of the sweep file given as PROBLEM "
                    "(default problems/table2.yaml)")
    ap.add_argument("--json", action="store_true", help="print one JSON line of figures (used by --all)")
    args = ap.parse_args()
    if args.all:
        given = args.problem != ap.get_default("problem")
        all_cases(Path(args.problem if given else ROOT / "problems" / "table2.yaml").resolve(), args.intervals)
        return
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
    if args.json:
        from colloc_balance.verify.checks import collocation_verdict

        cv = collocation_verdict(sol)
        print(json.dumps({"case": problem.case, "iterations": sol.iterations, "status": sol.status,
                          "objective": sol.objective, "build_s": secs["build"], "create_s": secs["create"],
                          "solve_s": secs["solve"], "checks_s": t_checks, "forward_accepted": bool(fv["accepted"]),
                          "collocation_accepted": bool(cv["accepted"]),
                          "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
        return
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
    print(f"total          {secs['build'] + secs['create'] + secs['solve'] + t_checks:8.2f} s   (goal: solve <= 10 s, stretch 5 s)")


if __name__ == "__main__":
    main()
