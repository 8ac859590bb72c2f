"""What the feedback gains' dense columns cost an Ipopt iteration, against the open loop on the same mesh.

    python benchmarks/gain_columns_cost.py [problems/feedback/set1_trunk.yaml] [--intervals 60]
        [--iterations 15] [--variants open,all,task,synergies4,none]

Every gain reaches every law node, so in the KKT matrix each gain column couples every node's rows: eliminating a
node's variables fills the whole gain block, and a factorisation costs about (nodes x node variables x gains^2).
Each variant runs a fixed number of Ipopt iterations (``--iterations``; the solve is stopped there, so the
objective is not an optimum) from the problem's own start, in its own process on one thread, and the table
prints the NLP size, the nonzeros of the constraint Jacobian and of the Lagrangian's Hessian, the time per
iteration (the start's own cost, e.g. the standing law's replay, left out) and how much of it the NLP functions
took (the rest is mostly MUMPS). Variants:

- ``open``: the study's open loop (the problem's ``control`` block dropped), from its default guess;
- ``all``: gains on every sensed signal (``control.gain_signals`` dropped);
- ``task``: ``control.gain_signals`` = the five task-level signals (the standing law still reads all);
- ``synergies4``: ``task`` through four synergies;
- ``none``: ``control.gains: none`` with ``feedforward: free`` (no gain columns; the standing law and a
  feedforward).

The variants other than ``open`` need a problem with a standing law (``control.standing_law``).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from timed import print_against_open_loop, run_variant

ROOT = Path(__file__).resolve().parent.parent
TASK = ["com_displacement", "com_velocity", "com_acceleration", "trunk_angle", "trunk_velocity"]
VARIANTS = {
    "open": None,
    "all": {"control.gain_signals": None},
    "task": {"control.gain_signals": TASK},
    "synergies4": {"control.gain_signals": TASK, "control.gains": "synergies", "control.synergies": 4},
    "none": {"control.gains": "none", "control.feedforward": "free", "control.gain_signals": None},
}


def one(problem_file: str, variant: str, intervals: int, iterations: int) -> dict:
    """Build and run one variant for ``iterations`` Ipopt iterations; sizes and times."""
    from dataclasses import replace

    from colloc_balance.problem.control import Control
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.ipopt import Solver
    from colloc_balance.transcription.ocp import build_ocp

    over = {"mesh.convergence.enabled": False, "mesh.intervals": intervals, "solver.max_iterations": iterations}
    problem = load_problem(problem_file, {**over, **(VARIANTS[variant] or {})})
    if VARIANTS[variant] is None:
        problem = replace(problem, control=Control(), delay=replace(problem.delay, standing_min_activation=0.01))
    ocp = build_ocp(problem)
    solver = Solver(ocp, print_level=0)
    sol = solver.solve()
    evals = sum(solver.eval_times_s().values())
    start_s = float((getattr(sol, "start", None) or {}).get("wall_time_s", 0.0))
    return {"variant": variant, "variables": int(ocp.layout.size), "gains": int(ocp.layout.n_gains),
            "iterations": sol.iterations, "solve_s": sol.wall_time_s - start_s, "start_s": start_s, "eval_s": evals,
            "status": sol.status, "objective": sol.objective, **nonzeros(solver)}


def nonzeros(solver) -> dict:
    """Structural nonzeros of the constraint Jacobian and of the Lagrangian's Hessian (one triangle)."""
    inner = solver._solver
    jac = inner.get_function("nlp_jac_g").sparsity_out(1)
    hess = inner.get_function("nlp_hess_l").sparsity_out(0)
    return {"jacobian_nnz": int(jac.nnz()), "hessian_nnz": int(hess.nnz())}  # CasADi keeps the upper triangle


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "feedback" / "set1_trunk.yaml"))
    ap.add_argument("--intervals", type=int, default=60)
    ap.add_argument("--iterations", type=int, default=15)
    ap.add_argument("--variants", default="open,all,task,synergies4,none")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.problem, a.one, a.intervals, a.iterations), default=float))
        return
    env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    print(f"{Path(a.problem).name}, {a.intervals} intervals, {a.iterations} Ipopt iterations each, one process and "
          f"one thread per variant")
    print(f"{'variant':<11} {'vars':>6} {'gains':>5} {'jac nnz':>8} {'hess nnz':>9} {'it':>4} {'Ipopt s':>8} "
          f"{'s/it':>6} {'NLP fn s':>8}  status")
    rows = []
    for v in a.variants.split(","):
        r = run_variant(__file__, [a.problem, "--intervals", str(a.intervals), "--iterations", str(a.iterations)],
                        v, env)
        if r is None:
            continue
        rows.append(r)
        print(f"{v:<11} {r['variables']:>6} {r['gains']:>5} {r.get('jacobian_nnz', 0):>8} {r.get('hessian_nnz', 0):>9} "
              f"{r['iterations']:>4} {r['solve_s']:>8.1f} {r['solve_s'] / max(r['iterations'], 1):>6.2f} "
              f"{r['eval_s']:>8.1f}  {r['status']}", flush=True)
    print_against_open_loop(rows, whole_solve=False)


if __name__ == "__main__":
    main()
