"""Shared by the benchmark scripts: one case built, its solver created and solved, each step timed."""
from __future__ import annotations

import time

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.solver.ipopt import Solver


def timed_solve(problem):
    """(ocp, solver, solution, seconds {build, create, solve}) of a cold solve of ``problem``."""
    t0 = time.perf_counter()
    ocp = build_ocp(problem)
    t1 = time.perf_counter()
    solver = Solver(ocp, print_level=0)
    t2 = time.perf_counter()
    sol = solver.solve()
    t3 = time.perf_counter()
    return ocp, solver, sol, {"build": t1 - t0, "create": t2 - t1, "solve": t3 - t2}
