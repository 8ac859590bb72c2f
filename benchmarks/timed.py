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


def run_variant(script: str, args: list[str], variant: str, env: dict | None = None) -> dict | None:
    """Run ``script args --one variant`` in its own process and return the JSON dict it prints last; on a failure
    print the variant and the last line of its error and return None."""
    import json
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, script, *args, "--one", variant], capture_output=True, text=True,
                         env={**os.environ, **(env or {})})
    if out.returncode:
        print(f"{variant:<11} failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_against_open_loop(rows: list[dict], whole_solve: bool = True) -> None:
    """Each variant's Ipopt time (``solve_s``; with ``whole_solve``) and time per iteration against the ``open``
    variant's, when there is one."""
    base = next((r for r in rows if r["variant"] == "open"), None)
    if base is None:
        return
    per = base["solve_s"] / max(base["iterations"], 1)
    for r in rows:
        if r is not base:
            whole = f"{r['solve_s'] / base['solve_s']:.1f}x the open-loop Ipopt time, " if whole_solve else ""
            print(f"{r['variant']}: {whole}{r['solve_s'] / max(r['iterations'], 1) / per:.1f}x the open loop's time "
                  f"per iteration")
