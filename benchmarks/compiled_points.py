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
from colloc_balance.solver.solve import solve
from timed import timed_solve

ROOT = Path(__file__).resolve().parent.parent


def one_solve(path: Path, intervals: int, compile_points: bool, converged: bool) -> dict:
    over = {"solver.compile": compile_points}
    if converged:
        problem = load_problem(path, over)
        w0, c0 = time.perf_counter(), time.process_time()
        sol = solve(problem, print_level=0, log=lambda *a: None)
        history = sol.mesh_convergence["history"]
        secs = {"build": float("nan"), "solve": time.perf_counter() - w0, "solve_cpu": time.process_time() - c0}
        its, meshes = sum(h["iterations"] for h in history), " > ".join(str(h["intervals"]) for h in history)
    else:
        problem = load_problem(path, {**over, "mesh.convergence.enabled": False}).with_intervals(intervals)
        _, _, sol, secs = timed_solve(problem)
        its, meshes = sol.iterations, str(intervals)
    return {"build_s": secs["build"], "solve_s": secs["solve"], "cpu_s": secs["solve_cpu"], "iterations": its,
            "objective": sol.objective, "meshes": meshes, "status": sol.status}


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
