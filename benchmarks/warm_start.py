"""The warm start across weights: iterations and time of a case started from another case's optimum.

    python benchmarks/warm_start.py --from SWEEP_DIR [--pairs set2_cond7:set3_low_cond7,...]
        [--option mu_init=1e-9 --option mu_init=1e-6 ...] [--steps 0,1,2]

``SWEEP_DIR`` is the output folder of a finished sweep (each case folder holds ``solution.npz``,
the primal-dual optimum). For each pair SOURCE:TARGET the target problem is solved from the
source's optimum:
- ``--option KEY=VALUE[,KEY=VALUE]``: Ipopt options of the warm start (one setting per flag;
  the shipped warm start is measured first, as "shipped");
- ``--primal``: also the primal point alone as the start, with the cold-start options (no
  multipliers, Ipopt's own initial barrier parameter and bound push);
- ``--steps K``: K intermediate continuation points between the two weightings (weights that
  differ walk geometrically, each point warm-started from the previous one), then the target.
Prints iterations, Ipopt wall time (all steps summed) and the target's objective against the one
in SWEEP_DIR.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.solver.ipopt import Solver
from colloc_balance.studies.starts import GuessSolution
from profile_case import _option_value

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PAIRS = "set2_cond7:set3_low_cond7,set2_cond4:set3_low_cond4,set2_cond4:set3_high_cond4"


def _weights_between(source: dict, target: dict, fraction: float) -> dict:
    """Weights a ``fraction`` of the way from ``source`` to ``target``: geometric where both are
    positive, linear otherwise."""
    out = {}
    for k, b in target.items():
        a = source[k]
        out[k] = a * (b / a) ** fraction if a > 0 and b > 0 else a + (b - a) * fraction
    return out


def _parse_setting(text: str) -> dict:
    return {k: _option_value(v) for k, v in (kv.split("=", 1) for kv in text.split(",") if kv)}


def run_pair(sweep_dir: Path, source: str, target: str, setting: dict, steps: int, primal: bool = False) -> dict:
    """Warm-solve ``target`` from ``source``'s optimum in ``steps`` + 1 continuation steps
    (``primal``: from its primal point with the cold-start options)."""
    data = np.load(sweep_dir / source / "solution.npz")
    guess = GuessSolution(data["w"], data["lam_g"], data["lam_x"])
    src = load_problem(ROOT / "problems" / f"{source}.yaml")
    tgt = load_problem(ROOT / "problems" / f"{target}.yaml")
    tgt = replace(tgt, solver=replace(tgt.solver, ipopt={**tgt.solver.ipopt, **setting}))
    ocp = build_ocp(tgt)
    solver = Solver(ocp, warm=not primal, print_level=0)
    iterations, wall = [], 0.0
    sol = None
    for i in range(1, steps + 2):
        p = tgt.with_weights(**_weights_between(src.weights, tgt.weights, i / (steps + 1)))
        t = time.perf_counter()
        sol = solver.solve(p, guess)
        wall += time.perf_counter() - t
        iterations.append(sol.iterations)
        if not sol.success:
            break
        guess = sol
    reference = json.loads((sweep_dir / target / "summary.json").read_text())["solver"]["objective"]
    label = ("primal only " if primal else "") + (str(setting) if setting else "shipped")
    return {"pair": f"{source}->{target}", "setting": label, "steps": steps,
            "iterations": iterations, "wall_s": wall, "status": sol.status, "objective": sol.objective,
            "objective_change": sol.objective / reference - 1.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="sweep_dir", required=True, help="output folder of a finished sweep")
    ap.add_argument("--pairs", default=DEFAULT_PAIRS)
    ap.add_argument("--option", action="append", default=[], help="KEY=VALUE[,KEY=VALUE]: one warm-start setting")
    ap.add_argument("--steps", default="0", help="comma-separated numbers of intermediate continuation points")
    ap.add_argument("--primal", action="store_true", help="also start from the primal point with cold options")
    args = ap.parse_args()
    settings = [({}, False)] + [(_parse_setting(s), False) for s in args.option] + ([({}, True)] if args.primal else [])
    for pair in args.pairs.split(","):
        source, target = pair.split(":")
        for steps in [int(s) for s in args.steps.split(",")]:
            for setting, primal in settings:
                r = run_pair(Path(args.sweep_dir), source, target, setting, steps, primal)
                print(f"{r['pair']:<32} steps {steps}  {str(r['setting']):<28} iterations {sum(r['iterations']):4d} "
                      f"{r['iterations']}  {r['wall_s']:6.1f} s  {r['status']}  objective {r['objective']:.2f} "
                      f"({r['objective_change']:+.2e})", flush=True)


if __name__ == "__main__":
    main()
