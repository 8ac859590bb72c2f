"""Lever: coarse-to-fine mesh continuation. Solve on a coarse mesh, interpolate the optimum onto the
default mesh (states by the scheme's own interpolant, controls and excitations linearly), start
Ipopt there with a small initial barrier parameter, and compare time, iterations and objective with
the cold solve on the default mesh.

    python benchmarks/mesh_continuation.py [--cases set1_com,set1_trunk] [--coarse 20] [--mu 1e-4,1e-6]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.verify.simulate import excitation_function
from colloc_balance.solver.ipopt import Solver, ipopt_options
from colloc_balance.verify.stabilised import reference_interpolant

ROOT = Path(__file__).resolve().parent.parent


def interpolated_guess(coarse, fine_ocp) -> np.ndarray:
    """The coarse optimum on the fine OCP's decision vector (scaled)."""
    lay = fine_ocp.layout
    t = fine_ocp.times
    x = np.asarray(reference_interpolant(coarse)(t))
    u = np.vstack([np.interp(t, coarse.times, row) for row in coarse.controls])
    e_of_t = excitation_function(coarse)
    if fine_ocp.knot_times is not None:
        raise SystemExit("spline parameterisation: not covered by this lever")
    t_delay = fine_ocp.problem.t_start_s + fine_ocp.problem.delay.duration_s
    free_nodes = fine_ocp.nodes[fine_ocp.nodes > t_delay + 1e-12]
    e = np.column_stack([e_of_t(tk) for tk in free_nodes])
    _, _, _, e_const = coarse.ocp.layout.split(coarse.w)
    return lay.pack(x / fine_ocp.x_scale[:, None], u / fine_ocp.u_scale[:, None], e, np.asarray(e_const))


class GuessSolver(Solver):
    """A solver started from a primal guess with a small barrier parameter (no multipliers)."""

    def __init__(self, ocp, mu: float):
        import casadi as ca

        opts = ipopt_options(ocp, print_level=0)
        opts.update({"ipopt.mu_init": mu, "ipopt.bound_push": 1e-8, "ipopt.bound_frac": 1e-8,
                     "ipopt.slack_bound_push": 1e-8, "ipopt.slack_bound_frac": 1e-8})
        self.ocp, self.warm = ocp, False
        self._solver = ca.nlpsol("balance", "ipopt", ocp.nlp, opts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="set1_com,set1_trunk,set2_cond4,set3_low_cond7")
    ap.add_argument("--coarse", type=int, default=20)
    ap.add_argument("--mu", default="1e-4,1e-6")
    args = ap.parse_args()
    for case in args.cases.split(","):
        problem = load_problem(ROOT / "problems" / f"{case}.yaml")
        fine = build_ocp(problem)
        cold = Solver(fine, print_level=0).solve()
        t = time.perf_counter()
        coarse_ocp = build_ocp(problem.with_intervals(args.coarse))
        coarse = Solver(coarse_ocp, print_level=0).solve()
        t_coarse = time.perf_counter() - t
        print(f"{case}: cold {cold.wall_time_s:.1f} s, {cold.iterations} it, objective {cold.objective:.8g}; "
              f"coarse ({args.coarse} intervals, incl. set-up) {t_coarse:.1f} s, {coarse.iterations} it", flush=True)
        guess = interpolated_guess(coarse, fine)
        for mu in (float(m) for m in args.mu.split(",")):
            s = GuessSolver(fine, mu)
            args_ = dict(x0=guess, p=fine.parameters(), lbx=fine.lbw, ubx=fine.ubw, lbg=fine.lbg, ubg=fine.ubg)
            t = time.perf_counter()
            res = s._solver(**args_)
            wall = time.perf_counter() - t
            st = s._solver.stats()
            obj = float(res["f"])
            print(f"   from the coarse optimum, mu_init {mu:g}: {st['return_status']}, {st['iter_count']} it, "
                  f"{wall:.1f} s (+ coarse {t_coarse:.1f} s = {wall + t_coarse:.1f} s), objective {obj:.8g} "
                  f"({(obj - cold.objective) / cold.objective * 100:+.3f} %)", flush=True)


if __name__ == "__main__":
    main()
