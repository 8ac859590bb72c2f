"""Our collocation against OpenSim Moco on the same problem, in one run.

    python benchmarks/vs_moco.py [--cases set1_com,set1_trunk] [--intervals 50]
                                 [--max-iterations 3000] [--hessian limited-memory] [--out results/vs_moco]

For each case: solve ours (CasADi + Ipopt, exact derivatives), then pose the same problem in Moco
(``colloc_balance.opensim.moco_model``, run in an OpenSim worker process because OpenSim and CasADi cannot
share one) and solve it with ``MocoCasADiSolver`` on the same mesh nodes. Both trajectories are
re-scored by our formulation section 6 cost on 1 ms samples. Per-case results are written to
``<out>/<case>.json`` as soon as the case finishes; the table is printed at the end.
"""
from __future__ import annotations

import argparse
import json
import platform
import re
import time
from pathlib import Path

import numpy as np

from colloc_balance.opensim import moco
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.opensim.bridge import run_task
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.verify.simulate import explicit_dynamics
from colloc_balance.solver.ipopt import DEFAULT_IPOPT, Solver

ROOT = Path(__file__).resolve().parent.parent

DIFFERENCES = [
    "Platform: Moco's model is written in the platform frame (foot welded to ground, inertial force "
    "-m_i a_p(t) on every body as a PrescribedForce of 10 kHz acceleration samples); ours moves the "
    "foot with the platform. Same mechanics (tests/test_moco_model.py compares the state derivatives). "
    "A prescribed platform coordinate becomes a kinematic constraint in Moco, which did not converge "
    "in 500 iterations even for a one-link pendulum.",
    "Terminal window: Moco goals are whole-phase integrals or final values, so the 15 terminal 1 ms "
    "samples are lumped at t = 1.5 s (weight x 15, value at the end) instead of summed over "
    "1.485-1.5 s.",
    "Terminal trunk angle: sin^2(theta) from two HAT markers (Moco has no scalar HAT-angle output) "
    "instead of theta^2; the integral trunk term is exact (MocoOrientationTrackingGoal to upright: "
    "rotation angle^2 = theta^2 in the plane).",
    "Support: Moco bounds one side of the CoP (the weld's reaction moment about the toe point <= 0) "
    "and Fy >= 0; the heel side cannot be written with Moco's single-output bounds, so it is left "
    "free (the CoP range of each solution is reported).",
    "Objective scaling: Moco passes no Ipopt options, so its goal weights are multiplied by the factor "
    "ours gives Ipopt's obj_scaling_factor (1e-4); objectives are reported unscaled.",
    "Delay phase: nothing is free during the 100 ms delay (excitations held at quiet standing), so Moco "
    "solves 0.1-1.5 s from the state our Radau simulation of the delay reaches; Moco's trajectory is "
    "re-scored with that simulated delay prepended. (Holding the controls with 46 time-varying "
    "MocoControlBoundConstraints made each Moco iteration about 4x slower.)",
    "Derivatives: Moco uses finite differences of the OpenSim model and, by default, a limited-memory "
    "Hessian; ours uses exact first and second derivatives (CasADi AD of the per-point dynamics, "
    "assembled by the chain rule: colloc_balance/derivatives.py).",
    "Formulation: Moco's default explicit multibody dynamics (no acceleration variables) and its default "
    "bounds on the normalised tendon-force derivative (+-1000 /s); ours is implicit (joint accelerations "
    "as variables, +-500 rad/s^2) with +-200 /s. Moco bundles Ipopt 3.14.16, ours 3.14.19; both MUMPS.",
    "Same in both: model (bodies, joints, knee polynomials, polynomial paths as "
    "MultivariatePolynomialFunction, DeGrooteFregly2016Muscle constants, passive moments), quiet-standing "
    "initial state and delay-phase excitations, initial guess (start state held, quiet-standing "
    "excitations), Hermite-Simpson on the same mesh nodes with linear midpoint controls, implicit tendon "
    "dynamics, activation/excitation bounds, Ipopt tolerances.",
]


def solve_ours(ocp) -> tuple[object, float]:
    t0 = time.perf_counter()
    sol = Solver(ocp, print_level=0).solve()
    return sol, time.perf_counter() - t0


def summarize(ocp, f, times, states, objective, iterations, wall_s, status) -> dict:
    terms, sig = moco.rescore(ocp, times, states, f)
    return {"status": str(status), "iterations": int(iterations), "wall_time_s": float(wall_s),
            "objective_own": float(objective), "objective_rescored": float(sum(terms.values())),
            "terms_rescored": {k: float(v) for k, v in terms.items()},
            "peaks": moco.trajectory_peaks(ocp, sig),
            "final": {"com_cm": float(sig["x_cm"][-1]), "com_vel_cm_s": float(sig["xdot_cm_s"][-1]),
                      "trunk_deg": float(np.degrees(sig["theta_rad"][-1]))},
            "cop_m": [float(np.min(sig["cop_x_m"])), float(np.max(sig["cop_x_m"]))]}


IPOPT_LINE = re.compile(r"^\s*(\d+)r?\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s+([-+0-9.eE]+)\s")


def last_ipopt_iteration(lines: list[str]) -> dict | None:
    """The last Ipopt iteration line of a log: iteration, objective (as Ipopt saw it), inf_pr, inf_du."""
    ends = [i for i, line in enumerate(lines) if line.startswith("Number of Iterations")]
    for line in reversed(lines[:ends[-1]] if ends else lines):
        m = IPOPT_LINE.match(line)
        if m:
            return {"iteration": int(m.group(1)), "objective_scaled": float(m.group(2)),
                    "inf_pr": float(m.group(3)), "inf_du": float(m.group(4))}
    return None


def run_case(name: str, args) -> dict:
    problem = load_problem(ROOT / "problems" / f"{name}.yaml", {"excitation.parameterisation": "mesh"}).with_intervals(args.intervals)
    t0 = time.perf_counter()
    ocp = build_ocp(problem)
    build_s = time.perf_counter() - t0
    f = explicit_dynamics(ocp)[0]
    sol, solve_s = solve_ours(ocp)
    ours = summarize(ocp, f, ocp.times, sol.states, sol.objective, sol.iterations, build_s + solve_s, sol.status)
    ours["inf_pr"] = float(sol.history["inf_pr"][-1]) if sol.history.get("inf_pr") else float("nan")
    print(f"[{name}] ours: {sol.status}, {sol.iterations} iterations, {build_s + solve_s:.1f} s, "
          f"objective {sol.objective:.6g}", flush=True)
    t0 = time.perf_counter()
    t_delay, y_delay = moco.delay_phase(ocp)
    inputs = moco.worker_inputs(ocp, max_iterations=args.max_iterations, hessian=args.hessian,
                                threads=args.threads, start_state=y_delay[:, -1])
    inputs["tolerance"] = problem.solver.tolerance
    inputs["objective_scale"] = args.moco_objective_scale
    if args.moco_budget_factor > 0:
        inputs["budget_s"] = args.moco_budget_factor * (build_s + solve_s)
        print(f"[{name}] Moco's wall-time budget: {args.moco_budget_factor:g} x ours = {inputs['budget_s']:.0f} s",
              flush=True)
    out = run_task("moco_solve", inputs, timeout_s=args.timeout_s, stream=True)
    moco_s = time.perf_counter() - t0
    times = np.concatenate([t_delay[:-1], out["times"]])
    states = np.hstack([y_delay[:, :-1], out["states"]])
    theirs = summarize(ocp, f, times, states, float(out["objective"]), int(out["iterations"]), moco_s,
                       out["status"])
    theirs["solver_duration_s"] = float(out["solver_duration_s"])
    theirs["last_iteration"] = last_ipopt_iteration([str(x) for x in out.get("log_tail", [])])
    theirs["budget_s"] = inputs.get("budget_s")
    theirs["goals"] = {str(k): float(v) for k, v in zip(out["term_names"], out["term_values"])}
    ours_bounds = {"heel_m": ocp.model.contact.heel_x_m, "toe_m": ocp.model.contact.toe_x_m}
    return {"case": name, "intervals": args.intervals, "ours": ours, "moco": theirs, "support": ours_bounds,
            "time_ratio": moco_s / (build_s + solve_s)}


def table(rows: list[dict]) -> str:
    lines = ["| case | solver | status | iterations | wall s | last inf_pr | own objective | re-scored | CoM cm | "
             "trunk deg | hip deg | knee deg | CoP min..max cm |", "|" + "---|" * 13]
    for r in rows:
        for who in ("ours", "moco"):
            s = r[who]
            p = s["peaks"]
            last = s.get("last_iteration") or {}
            inf = f"{last['inf_pr']:.1e}" if "inf_pr" in last else f"{s.get('inf_pr', float('nan')):.1e}"
            lines.append(f"| {r['case']} | {who} | {s['status']} | {s['iterations']} | {s['wall_time_s']:.1f} | "
                         f"{inf} | {s['objective_own']:.6g} | {s['objective_rescored']:.6g} | {p['com_cm']:.2f} | "
                         f"{p['trunk_deg']:.2f} | {p['hip_flexion_deg']:.1f} | {p['knee_flexion_deg']:.1f} | "
                         f"{100 * s['cop_m'][0]:.1f}..{100 * s['cop_m'][1]:.1f} |")
        lines.append(f"| {r['case']} | ratio | Moco wall / ours = {r['time_ratio']:.1f}x |" + " |" * 10)
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", default="set1_com,set1_trunk")
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--max-iterations", type=int, default=3000, help="Moco's Ipopt iteration cap")
    ap.add_argument("--hessian", default="limited-memory", choices=["limited-memory", "exact"],
                    help="Moco's Hessian (exact = finite differences of the gradient)")
    ap.add_argument("--threads", type=int, default=2, help="Moco's parallel function evaluations")
    ap.add_argument("--moco-objective-scale", type=float, default=DEFAULT_IPOPT["obj_scaling_factor"],
                    help="Moco's goal weights are multiplied by this (Moco takes no Ipopt options; ours "
                         "scales the objective by the same factor through Ipopt)")
    ap.add_argument("--moco-budget-factor", type=float, default=50.0,
                    help="stop Moco after this many times our wall time (the issue's goal is 50x; 0 = no limit)")
    ap.add_argument("--timeout-s", type=float, default=6 * 3600)
    ap.add_argument("--out", default=str(ROOT / "results" / "vs_moco"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("Differences between the two problems:")
    for d in DIFFERENCES:
        print(f"  - {d}")
    rows = []
    for name in args.cases.split(","):
        row = run_case(name.strip(), args)
        row["machine"] = machine()
        (out / f"{row['case']}.json").write_text(json.dumps(row, indent=2))
        rows.append(row)
        print(table([row]), flush=True)
    print(f"\n{machine()}\n")
    print(table(rows))
    print("\nre-scored = our formulation section 6 cost of each trajectory on 1 ms samples; own objective = what each "
          "solver minimised (Moco's lumps the terminal window, see the differences).")


def machine() -> str:
    import subprocess
    import sys

    import casadi

    osim = subprocess.run([sys.executable, "-c", "import opensim; print(opensim.__version__)"],
                          capture_output=True, text=True).stdout.strip() or "not installed"
    return (f"{platform.machine()}, {platform.python_version()}, CasADi {casadi.__version__}, OpenSim {osim}, "
            f"{time.strftime('%Y-%m-%d')}")


if __name__ == "__main__":
    main()
