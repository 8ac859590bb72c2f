"""The study's own method on our model and cost: forward shooting + simulated annealing, against
our collocation on the same case.

    python benchmarks/vs_annealing.py [problems/set1_trunk.yaml] [--budget-s 600] [--intervals 50]

Shooting: excitations constant (quiet standing) for the 100 ms delay, then a not-a-knot cubic
spline through 15 equally spaced knots per muscle from 0.1 s to 1.5 s (the first knot equals the
delay value, as in our ``spline`` parameterisation, so 14 x 46 free values). Each candidate is
simulated with scipy's Radau (rtol 1e-6) and scored with the formulation section 6 cost on 1 ms samples,
plus a penalty 1e6 x (violation of the formulation section 8 criteria)^2; a diverged simulation scores
1e12. scipy's ``dual_annealing`` runs until the time budget. Ours: the same case with the same
spline parameterisation, solved by Ipopt. Prints best cost against time for both.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.optimize import dual_annealing

from colloc_balance.problem import cost as cost_mod
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.problem.sections import Excitation
from colloc_balance.verify.simulate import explicit_dynamics, ode_closures, spline_knot_values
from colloc_balance.solver.ipopt import Solver

ROOT = Path(__file__).resolve().parent.parent
PENALTY = 1e6
DIVERGED = 1e12


class Shooter:
    """Cost of a knot vector by forward simulation (the study's method)."""

    def __init__(self, ocp):
        self.ocp = ocp
        self.f, self.jac = explicit_dynamics(ocp)
        self.n_m = ocp.model.n_muscles
        self.e0 = ocp.standing.excitation
        self.t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
        self.knots_t = ocp.knot_times
        self.t = np.arange(0.0, ocp.problem.t_end_s + 1e-9, 1e-3)
        self.y0 = np.array(ocp.w0[: ocp.layout.n_x]) * ocp.x_scale  # the standing state
        self.params = ocp.parameters()
        self.evaluations = 0

    def excitation(self, knots: np.ndarray):
        vals = np.hstack([self.e0[:, None], knots.reshape(self.n_m, -1)])
        spline = CubicSpline(self.knots_t, vals, axis=1)
        lo, hi = self.ocp.problem.bounds.activation
        return lambda t: self.e0 if t <= self.t_delay else np.clip(spline(t), lo, hi)

    def cost(self, knots: np.ndarray) -> float:
        self.evaluations += 1
        e_of_t = self.excitation(knots)
        rhs, jacobian, _ = ode_closures(self.ocp, e_of_t, (self.f, self.jac))
        try:
            res = solve_ivp(rhs, (0, self.t[-1]), self.y0, method="Radau", jac=jacobian, rtol=1e-6, atol=1e-8,
                            t_eval=self.t)
        except (ValueError, np.linalg.LinAlgError, OverflowError):
            return DIVERGED
        if not res.success or res.y.shape[1] != len(self.t) or not np.all(np.isfinite(res.y)):
            return DIVERGED
        return self.score(res.y, e_of_t)

    def score(self, y: np.ndarray, e_of_t) -> float:
        ocp, dyn, n_q, n_m = self.ocp, self.ocp.dyn, self.ocp.model.n_q, self.n_m
        x_cm, xd, xdd, th, om, sa = [], [], [], [], [], []
        xp, vp, ap = ocp.problem.perturbation.evaluate(self.t)
        for j, tj in enumerate(self.t):
            yd = np.array(self.f(y[:, j], e_of_t(tj), np.array([xp[j], vp[j], ap[j]]))).ravel()
            q, qd, qdd = y[:n_q, j], y[n_q:2 * n_q, j], yd[n_q:2 * n_q]
            c, cv, cacc = dyn.com(q, qd, qdd, xp[j], vp[j], ap[j])
            x_cm.append(100 * (float(c[0]) - xp[j] - ocp.com0_x_m))
            xd.append(100 * (float(cv[0]) - vp[j]))
            xdd.append(100 * (float(cacc[0]) - ap[j]))
            t_, o_ = dyn.hat(q, qd)
            th.append(float(t_)), om.append(float(o_))
            sa.append(float(cost_mod.effort_sum(y[2 * n_q:2 * n_q + n_m, j], ocp.problem.effort_measure, ocp.effort_w)))
        sig = {"x_cm": np.array(x_cm), "xdot_cm_s": np.array(xd), "xddot_cm_s2": np.array(xdd),
               "theta_rad": np.array(th), "omega_rad_s": np.array(om), "effort_sum": np.array(sa)}
        dt = 1e-3
        quad_window_s = np.full(len(self.t), dt)
        quad_window_s[[0, -1]] = dt / 2
        tw0, tw1 = ocp.problem.terminal_window_s
        quad_terminal_s = np.where((self.t >= tw0 - 1e-12) & (self.t <= tw1 + 1e-12), dt, 0.0)
        quad_terminal_s[np.argmax(quad_terminal_s > 0)] = dt / 2
        quad_terminal_s[-1] = dt / 2
        total = sum(cost_mod.cost_terms(sig, quad_window_s, quad_terminal_s, self.params).values())
        crit = ocp.problem.acceptance
        viol = (max(0, abs(x_cm[-1]) - crit["com_cm"]) ** 2 + max(0, abs(xd[-1]) - crit["com_vel_cm_s"]) ** 2
                + max(0, abs(np.degrees(th[-1])) - crit["trunk_deg"]) ** 2)
        return float(total + PENALTY * viol)


def best_feasible_history(sol, setup_s: float, tol: float) -> list[tuple[float, float]]:
    """(time s, best objective so far) over Ipopt's iterates whose constraint violation is <= tol."""
    obj, inf = sol.history.get("obj", []), sol.history.get("inf_pr", [])
    n = max(len(obj) - 1, 1)
    out, best = [], np.inf
    for k, (o, v) in enumerate(zip(obj, inf)):
        if v <= tol and o < best:
            best = o
            out.append((setup_s + sol.wall_time_s * k / n, o))
    return out


def time_to_reach(sol, target: float, setup_s: float, tol: float) -> float | None:
    """Time (s) of the first feasible iterate with objective below ``target``, or None."""
    for t_k, o in best_feasible_history(sol, setup_s, tol):
        if o < target:
            return t_k
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "set1_trunk.yaml"))
    ap.add_argument("--budget-s", type=float, default=600.0, help="annealing time budget (s, default 600)")
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    problem = load_problem(args.problem)
    problem = replace(problem, excitation=Excitation("spline", 15), mesh=replace(problem.mesh, intervals=args.intervals))

    # ---- ours
    t0 = time.perf_counter()
    ocp = build_ocp(problem)
    solver = Solver(ocp, print_level=0)
    setup_s = time.perf_counter() - t0
    sol = solver.solve()
    ours_s = time.perf_counter() - t0
    shooter = Shooter(ocp)
    knots = spline_knot_values(sol)[np.argmax(ocp.excitation_map, axis=0), 1:]  # (the first is the delay's)
    ours_forward = shooter.cost(np.asarray(knots).ravel(order="C"))
    print(f"collocation: {sol.status}, {sol.iterations} iterations, {ours_s:.1f} s incl. build, "
          f"objective {sol.objective:.6g} (collocation trajectory); re-scored by forward shooting: "
          f"{ours_forward:.6g}")

    # ---- the study's method
    n = shooter.n_m * (len(ocp.knot_times) - 1)
    lo, hi = problem.bounds.activation
    x0 = np.tile(shooter.e0[:, None], (1, len(ocp.knot_times) - 1)).ravel()
    history: list[tuple[float, float, int]] = []
    best = [np.inf]
    start = time.perf_counter()

    class Budget(Exception):
        pass

    def fun(x):
        if time.perf_counter() - start > args.budget_s:
            raise Budget  # dual_annealing's callback only runs per minimum found: enforce the budget here
        c = shooter.cost(x)
        if c < best[0]:
            best[0] = c
            history.append((time.perf_counter() - start, c, shooter.evaluations))
            print(f"  annealing t = {history[-1][0]:7.1f} s  evals {shooter.evaluations:6d}  best {c:.6g}", flush=True)
        return c

    def stop(x, f, context):
        return time.perf_counter() - start > args.budget_s

    shooter.evaluations = 0
    try:
        dual_annealing(fun, bounds=[(lo, hi)] * n, x0=x0, seed=args.seed, callback=stop, maxfun=10 ** 9,
                       no_local_search=True)
    except Budget:
        pass
    elapsed = time.perf_counter() - start
    print(f"annealing: {shooter.evaluations} forward simulations in {elapsed:.0f} s, best cost {best[0]:.6g}")
    reach_s = time_to_reach(sol, best[0], setup_s, problem.solver.constraint_tolerance)
    print(f"collocation set-up (OCP build + solver creation): {setup_s:.1f} s")
    print("collocation, best feasible objective against time (time of an iteration = set-up + its share of "
          "Ipopt's wall time):")
    for t_k, obj_k in best_feasible_history(sol, setup_s, problem.solver.constraint_tolerance):
        print(f"  collocation t = {t_k:7.1f} s  best {obj_k:.6g}")
    if reach_s is None:
        print("collocation never had a feasible iterate below the annealer's best")
    else:
        print(f"collocation first had a feasible iterate below the annealer's best ({best[0]:.6g}) at "
              f"{reach_s:.1f} s: {elapsed / reach_s:.0f}x less time than the annealer's {elapsed:.0f} s")
    print(f"collocation reached {sol.objective:.6g} (collocation) in {ours_s:.1f} s: "
          f"{'below' if sol.objective < best[0] else 'NOT below'} the annealer's best; time ratio "
          f"{elapsed / ours_s:.0f}x (annealer budget / ours)")
    print(f"honest caveat: our optimum re-scored by open-loop forward shooting costs {ours_forward:.6g} "
          "(the model is open-loop unstable; see the README's known limitations)")


if __name__ == "__main__":
    main()
