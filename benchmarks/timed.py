"""Shared by the benchmark scripts: one case built, its solver created and solved, each step timed."""
from __future__ import annotations

import time

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.solver.ipopt import Solver


def timed_solve(problem):
    """(ocp, solver, solution, seconds {build, create, solve, solve_cpu}) of a cold solve of ``problem``
    (``solve_cpu``: this process's CPU time during the solve, less sensitive to other load than the wall time)."""
    t0 = time.perf_counter()
    ocp = build_ocp(problem)
    t1 = time.perf_counter()
    solver = Solver(ocp, print_level=0)
    t2, c2 = time.perf_counter(), time.process_time()
    sol = solver.solve()
    t3, c3 = time.perf_counter(), time.process_time()
    return ocp, solver, sol, {"build": t1 - t0, "create": t2 - t1, "solve": t3 - t2, "solve_cpu": c3 - c2}
