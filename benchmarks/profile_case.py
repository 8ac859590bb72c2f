"""Where one solve's time goes: set-up, function and derivative evaluations, symbolic and numeric
factorisations, back-solves, inertia corrections, Python overhead, and the KKT system's size.

    python benchmarks/profile_case.py [CASE or PROBLEM.yaml] [--intervals N] [--ipopt KEY=VALUE ...]
        [--set KEY=VALUE ...]

Ipopt's own timing statistics and problem statistics are written to a log file (its
``output_file`` option) and read back; iterations with an inertia correction are those whose
regularisation column (lg(rg)) is not '-'. ``--ipopt`` sets raw Ipopt options to measure a lever; ``--set`` any problem-file key (e.g.
``solver.compile=true``).
"""
from __future__ import annotations

import argparse
import os
import platform
import re
import resource
import tempfile
from dataclasses import replace
from pathlib import Path

import casadi as ca

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.dotted import parse_assignment
from timed import timed_solve

ROOT = Path(__file__).resolve().parent.parent
TIMERS = ("OverallAlgorithm", "Function Evaluations", "Objective function", "Objective function gradient",
          "Equality constraints", "Inequality constraints", "Equality constraint Jacobian",
          "Inequality constraint Jacobian", "Lagrangian Hessian", "LinearSystemSymbolicFactorization",
          "LinearSystemFactorization", "LinearSystemBackSolve", "LinearSystemScaling", "StdAugSystemSolverMultiSolve",
          "ComputeSearchDirection")
COUNTS = ("Number of nonzeros in equality constraint Jacobian", "Number of nonzeros in inequality constraint Jacobian",
          "Number of nonzeros in Lagrangian Hessian", "Total number of variables", "Total number of equality constraints",
          "Total number of inequality constraints")


def parse_log(text: str) -> dict:
    """Ipopt's wall-clock timers (s), problem counts, and iterations with and without regularisation."""
    out: dict = {"timers_s": {}, "sys_s": {}, "counts": {}}
    for name in TIMERS:
        m = re.search(rf"^\s*{re.escape(name)}\.*:\s*[\d.]+ \(sys:\s*([\d.]+) wall:\s*([\d.]+)\)", text, re.M)
        if m:
            out["sys_s"][name], out["timers_s"][name] = float(m.group(1)), float(m.group(2))
    for name in COUNTS:
        m = re.search(rf"^{re.escape(name)}\.*:\s*(\d+)", text, re.M)
        if m:
            out["counts"][name] = int(m.group(1))
    regularised = total = 0
    for line in text.splitlines():
        cols = line.split()
        if len(cols) >= 10 and re.fullmatch(r"\d+r?", cols[0]) and cols[1] != "objective":
            total += 1
            regularised += cols[6] != "-"
    out["iterations_logged"], out["regularised_iterations"] = total, regularised
    return out


def _option_value(text: str):
    """An Ipopt option value from the command line: int, float or string."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", default="set1_com")
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--ipopt", action="append", default=[], metavar="KEY=VALUE", help="raw Ipopt option")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a problem-file key")
    args = ap.parse_args()
    path = Path(args.case) if args.case.endswith(".yaml") else ROOT / "problems" / f"{args.case}.yaml"
    problem = load_problem(path, dict(parse_assignment(a) for a in args.set))
    if args.intervals:
        problem = problem.with_intervals(args.intervals)
    extra = dict(problem.solver.ipopt)
    for kv in args.ipopt:
        k, v = kv.split("=", 1)
        extra[k] = _option_value(v)
    log = Path(tempfile.mkdtemp()) / "ipopt.log"
    extra.update({"output_file": str(log), "file_print_level": 5, "print_timing_statistics": "yes"})
    problem = replace(problem, solver=replace(problem.solver, ipopt=extra))
    _, _, sol, secs = timed_solve(problem)
    info = parse_log(log.read_text())
    tm, cn = info["timers_s"], info["counts"]
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    n = cn.get("Total number of variables", 0)
    m = cn.get("Total number of equality constraints", 0) + cn.get("Total number of inequality constraints", 0)
    nnz = (cn.get("Number of nonzeros in equality constraint Jacobian", 0)
           + cn.get("Number of nonzeros in inequality constraint Jacobian", 0)
           + cn.get("Number of nonzeros in Lagrangian Hessian", 0))
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
          f"CasADi {ca.__version__}")
    print(f"case {problem.case}: {problem.mesh.intervals} intervals; Ipopt options {args.ipopt or 'default'}")
    print(f"KKT system: {n} variables + {m} constraints (+ slacks of the inequalities), ~{nnz} non-zeros "
          "(Jacobian + lower Hessian)")
    print(f"result: {sol.status}, {sol.iterations} iterations, objective {sol.objective:.10g}")
    ipopt_wall = tm.get("OverallAlgorithm", secs["solve"])
    linear = tm.get("StdAugSystemSolverMultiSolve", 0.0)
    rows = [("set-up: build OCP (symbolic, derivatives)", secs["build"]), ("set-up: create solver", secs["create"]),
            ("Ipopt total", ipopt_wall),
            ("  function evaluations (all)", tm.get("Function Evaluations", 0.0)),
            ("    Lagrangian Hessian", tm.get("Lagrangian Hessian", 0.0)),
            ("    constraint Jacobians", tm.get("Equality constraint Jacobian", 0.0)
             + tm.get("Inequality constraint Jacobian", 0.0)),
            ("    constraints, objective, gradient", tm.get("Equality constraints", 0.0)
             + tm.get("Inequality constraints", 0.0) + tm.get("Objective function", 0.0)
             + tm.get("Objective function gradient", 0.0)),
            ("  linear solver (MUMPS: symbolic + numeric factorisations + solves)",
             tm.get("StdAugSystemSolverMultiSolve", 0.0)),
            ("    symbolic factorisation", tm.get("LinearSystemSymbolicFactorization", 0.0)),
            ("    numeric factorisations (the rest of the linear solver)", linear - tm.get("LinearSystemBackSolve", 0.0)
             - tm.get("LinearSystemSymbolicFactorization", 0.0)),
            ("    back-solves", tm.get("LinearSystemBackSolve", 0.0)),
            ("  rest of Ipopt (step computation, line search, bookkeeping)",
             ipopt_wall - tm.get("Function Evaluations", 0.0) - linear),
            ("Python and CasADi overhead around Ipopt", secs["solve"] - ipopt_wall)]
    for label, v in rows:
        print(f"{label:68s} {v:8.2f} s")
    print(f"iterations with an inertia correction (extra factorisations): {info['regularised_iterations']} of "
          f"{info['iterations_logged']}")
    print(f"per iteration: {ipopt_wall / max(1, sol.iterations) * 1e3:.0f} ms, of which the linear solver "
          f"{linear / max(1, sol.iterations) * 1e3:.0f} ms; kernel (sys) CPU time in the linear solver "
          f"{info['sys_s'].get('StdAugSystemSolverMultiSolve', 0.0):.2f} s (OpenMP threads waiting)")
    print(f"peak memory (max RSS of this process): {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
