"""What compiling the per-point derivative functions (``solver.compile: true``) saves: per case and mesh,
a solve interpreted and a solve compiled (alternating, so a drifting machine load hits both alike), each
from the default guess on one mesh: build and solve times (wall and this process's CPU), iterations,
objective and whether both answers are the same to the last bit; the compile time on an empty cache.

    python benchmarks/compiled_points.py [--cases set2_cond4,set1_trunk] [--intervals 100] [--repeat 1]
        [--converged] [--fresh-cache]

``--converged`` runs the mesh-convergence loop instead (the compiled library is built once and reused by
every mesh). ``--fresh-cache`` points the cache at an empty folder first, so the compile time is measured.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from colloc_balance.problem.problem_file import load_problem
from colloc_balance.solver.ipopt import Solver
from colloc_balance.solver.solve import solve
from colloc_balance.transcription.ocp import build_ocp

ROOT = Path(__file__).resolve().parent.parent


def one_solve(path: Path, intervals: int, compile_points: bool, converged: bool) -> dict:
    over = {"solver.compile": compile_points}
    if not converged:
        over["mesh.convergence"] = False
    problem = load_problem(path, over)
    if not converged:
        problem = problem.with_intervals(intervals)
    w0, c0 = time.perf_counter(), time.process_time()
    if converged:
        sol = solve(problem, print_level=0, log=lambda *a: None)
        w1 = c1 = None
        history = sol.mesh_convergence["history"]
        its = sum(h["iterations"] for h in history)
        meshes = " > ".join(str(h["intervals"]) for h in history)
    else:
        ocp = build_ocp(problem)
        w1, c1 = time.perf_counter(), time.process_time()
        sol = Solver(ocp, print_level=0).solve()
        its, meshes = sol.iterations, str(intervals)
    w2, c2 = time.perf_counter(), time.process_time()
    return {"build_s": (w1 - w0) if w1 else float("nan"), "solve_s": w2 - (w1 or w0), "cpu_s": c2 - (c1 or c0),
            "iterations": its, "objective": sol.objective, "meshes": meshes, "status": sol.status}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="set2_cond4,set1_trunk")
    ap.add_argument("--intervals", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--converged", action="store_true")
    ap.add_argument("--fresh-cache", action="store_true")
    args = ap.parse_args()
    if args.fresh_cache:
        os.environ["COLLOC_BALANCE_CACHE"] = tempfile.mkdtemp(prefix="colloc_balance_cache_")
    print(f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, cache "
          f"{os.environ.get('COLLOC_BALANCE_CACHE', '~/.cache/colloc_balance')}")
    print("| case | meshes | compiled | build s | solve s | CPU s | iterations | objective | status |")
    print("|---|---|---|---|---|---|---|---|---|")
    for case in args.cases.split(","):
        path = ROOT / "problems" / f"{case}.yaml"
        results = {False: [], True: []}
        order = [True, False] if args.fresh_cache else [False, True]  # the first compiled run builds the library
        for _ in range(args.repeat):
            for on in order:
                t = time.perf_counter()
                r = one_solve(path, args.intervals, on, args.converged)
                results[on].append(r)
                print(f"| {case} | {r['meshes']} | {'yes' if on else 'no'} | {r['build_s']:.1f} | {r['solve_s']:.1f} | "
                      f"{r['cpu_s']:.1f} | {r['iterations']} | {r['objective']:.10g} | {r['status']} |  "
                      f"({time.perf_counter() - t:.0f} s in all)", flush=True)
        same = all(a["objective"] == b["objective"] and a["iterations"] == b["iterations"]
                   for a, b in zip(results[False], results[True]))
        best = {on: min(r["solve_s"] for r in results[on]) for on in results}
        print(f"{case}: the same iterations and objective to the last bit: {same}; fastest solve interpreted "
              f"{best[False]:.1f} s, compiled {best[True]:.1f} s ({best[False] / best[True]:.2f}x)", flush=True)


if __name__ == "__main__":
    main()
