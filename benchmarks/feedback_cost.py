"""What a delayed-feedback case costs against the open-loop case on the same mesh (goal: <= 3x).

    python benchmarks/feedback_cost.py [problems/set1_com.yaml] [--intervals 50] [--variants open,per_muscle,...]

Each variant is solved from the default guess on the problem's own mesh (convergence off), in its own process
(one thread pair, so the figures do not share a cache), and the table prints the NLP size, iterations,
Ipopt time, time per iteration, the time in the NLP functions (the rest is MUMPS), the objective, the
peaks and both verdicts. Variants: ``open`` (the study's open loop), ``per_muscle`` (all five signals, a
gain per muscle, signal and direction), ``synergies4`` (four synergies), ``com3`` (per muscle, the CoM's
displacement, velocity and acceleration only), ``feedforward`` (``per_muscle`` with ``feedforward: free`` at
weight 1), ``feedforward0.1`` (at weight 0.1). The feedforward variants also print the feedforward's effort term.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from timed import print_against_open_loop, run_variant

ROOT = Path(__file__).resolve().parent.parent
VARIANTS = {
    "open": {},
    "per_muscle": {"control.mode": "delayed_feedback"},
    "synergies4": {"control.mode": "delayed_feedback", "control.gains": "synergies", "control.synergies": 4},
    "com3": {"control.mode": "delayed_feedback",
             "control.signals": ["com_displacement", "com_velocity", "com_acceleration"]},
    "feedforward": {"control.mode": "delayed_feedback", "control.feedforward": "free"},
    "feedforward0.1": {"control.mode": "delayed_feedback", "control.feedforward": "free",
                       "control.feedforward_weight": 0.1},
}


def one(problem_file: str, variant: str, intervals: int) -> dict:
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.ipopt import Solver
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.transcription.outcomes import peaks
    from colloc_balance.verify.checks import collocation_verdict, forward_verdict, run_checks

    over = {**VARIANTS[variant], "mesh.convergence.enabled": False, "mesh.intervals": intervals}
    problem = load_problem(problem_file, over)
    t = time.perf_counter()
    ocp = build_ocp(problem)
    build = time.perf_counter() - t
    solver = Solver(ocp, print_level=0)
    sol = solver.solve()
    evals = sum(solver.eval_times_s().values())
    t = time.perf_counter()
    checks = run_checks(sol)
    fwd = forward_verdict(sol, checks.stabilised)
    return {"variant": variant, "variables": int(ocp.layout.size), "gains": int(ocp.layout.n_gains),
            "iterations": sol.iterations, "solve_s": sol.wall_time_s, "eval_s": evals, "build_s": build,
            "checks_s": time.perf_counter() - t, "objective": sol.objective, "status": sol.status,
            "peaks": peaks(sol), "collocation": collocation_verdict(sol)["accepted"], "forward": fwd["accepted"],
            "forward_failed": fwd["failed"], "gap_deg": fwd["max_joint_gap_deg"],
            "feedforward_term": sol.terms.get("feedforward")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "set1_com.yaml"))
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--variants", default="open,per_muscle,synergies4,com3")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        print(json.dumps(one(a.problem, a.one, a.intervals), default=float))
        return
    rows = []
    print(f"{Path(a.problem).name}, {a.intervals} intervals, default guess, one process per variant")
    print(f"{'variant':<11} {'vars':>6} {'gains':>5} {'it':>4} {'Ipopt s':>8} {'s/it':>6} {'NLP fn s':>8} "
          f"{'objective':>10} {'CoM cm':>6} {'trunk':>6} {'hip':>6}  verdicts (gap deg)")
    for v in a.variants.split(","):
        r = run_variant(__file__, [a.problem, "--intervals", str(a.intervals)], v)
        if r is None:
            continue
        rows.append(r)
        p = r["peaks"]
        print(f"{v:<11} {r['variables']:>6} {r['gains']:>5} {r['iterations']:>4} {r['solve_s']:>8.1f} "
              f"{r['solve_s'] / max(r['iterations'], 1):>6.2f} {r['eval_s']:>8.1f} {r['objective']:>10.1f} "
              f"{p['com_cm']:>6.2f} {p['trunk_deg']:>6.2f} {p['hip_flexion_deg']:>6.2f}  "
              f"colloc {'ok' if r['collocation'] else 'REJECTED'}, forward {'ok' if r['forward'] else 'REJECTED'} "
              f"({r['gap_deg']:.2f}) {r['status']}"
              + (f", feedforward term {r['feedforward_term']:.1f}" if r.get("feedforward_term") is not None else ""),
              flush=True)
    print_against_open_loop(rows)


if __name__ == "__main__":
    main()
