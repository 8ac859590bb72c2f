"""What a stage-structured interior-point solver (FATROP, shipped with CasADi) would cost per iteration
on the balance problem's stage sizes, before building the stage-form transcription it needs.

    python benchmarks/fatrop_stage_cost.py [--intervals 50] [--model sagittal|3d|both] [--iterations 30]

FATROP needs every stage linked to the next by an explicit gap x_{k+1} = F(x_k, u_k). Hermite-Simpson
fits only when a stage carries the midpoint and a copy of the next node (states, controls and excitations
of both) as its controls, so per stage

    nx = n_x + n_u + n_m          (the node's states, controls and excitations)
    nu = 2 nx                     (the midpoint's and the copy of the next node's)
    ng = defect + interpolation + the point equalities at the node and the midpoint

(Radau IIA with three points has about the same sizes.) FATROP factorises each stage with dense
linear algebra (BLASFEO), whatever the sparsity inside it, so its cost per iteration depends on these
sizes alone. This script builds a stand-in NLP with exactly these sizes (taken from the shipped models'
transcriptions), dense random coupling, linear gaps and path equalities, a nonconvex objective and bounded
controls, and runs FATROP (and, for reference, Ipopt with MUMPS on the same dense stand-in) for at most a
given number of iterations; the per-iteration times are then set beside the measured per-iteration times
of the real NLP with Ipopt (benchmarks README). The evaluation times are subtracted, so the figure is the
solver's own work, its linear algebra.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
#: a case of each shipped model, whose transcription gives the sizes
MODELS = {"sagittal": ROOT / "problems" / "set1_com.yaml", "3d": ROOT / "problems" / "3d" / "set1_com.yaml"}


def point_sizes(problem_file: Path) -> tuple[int, int, int, int]:
    """(n_x, n_u, n_m, equality rows per point) of a problem's transcription. The implicit dynamics
    close every control with one equality (the torque residuals with the accelerations, the contraction
    with the tendon-force rates, the feet constraints with their forces), so the equalities number n_u."""
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp

    layout = build_ocp(load_problem(str(problem_file)).with_intervals(3)).layout
    return layout.n_x, layout.n_u, layout.n_m, layout.n_u


def stage_sizes(n_x: int, n_u: int, n_m: int, n_eq: int) -> tuple[int, int, int]:
    """(nx, nu, ng) per stage of Hermite-Simpson in stage form (module docstring)."""
    nx = n_x + n_u + n_m
    return nx, 2 * nx, 2 * n_x + 2 * n_eq


def stand_in_nlp(nx: int, nu: int, ng: int, n_stages: int, seed: int = 0):
    """A stage-ordered NLP [x0 u0 x1 u1 ... xN] with linear gaps x_{k+1} - A x_k - B u_k = 0, ng dense linear
    equality rows per stage in (x_k, u_k), a quadratic objective plus a nonconvex separable term, and the
    controls boxed in [-1, 1]; returns (nlp dict, lbx, ubx, lbg, ubg, equality flags). Linear constraints
    keep CasADi's set-up short; the solvers' linear algebra does not depend on it (FATROP's stage blocks
    are dense either way)."""
    rng = np.random.default_rng(seed)
    A = ca.DM(np.eye(nx) + 0.01 * rng.standard_normal((nx, nx)))
    B = ca.DM(0.05 * rng.standard_normal((nx, nu)))
    C = ca.DM(rng.standard_normal((ng, nx)) / np.sqrt(nx))
    D = ca.DM(rng.standard_normal((ng, nu)) / np.sqrt(nu))
    w, g, lbx, ubx, eq = [], [], [], [], []
    f = 0
    x = ca.MX.sym("x0", nx)
    w.append(x)
    lbx += [0.1] * nx
    ubx += [0.1] * nx
    for k in range(n_stages):
        u = ca.MX.sym(f"u{k}", nu)
        w.append(u)
        lbx += [-1.0] * nu
        ubx += [1.0] * nu
        x_next = ca.MX.sym(f"x{k + 1}", nx)
        g.append(x_next - ca.mtimes(A, x) - ca.mtimes(B, u))  # FATROP: x_{k+1} - F(x_k, u_k)
        eq += [True] * nx
        g.append(ca.mtimes(C, x) + ca.mtimes(D, u))
        eq += [True] * ng
        f += ca.sumsqr(x) + 0.1 * ca.sumsqr(u) + 0.01 * ca.sum1(ca.cos(u))
        w.append(x_next)
        lbx += [-10.0] * nx
        ubx += [10.0] * nx
        x = x_next
    f += 10 * ca.sumsqr(x)
    nlp = {"x": ca.vertcat(*w), "f": f, "g": ca.vertcat(*g)}
    n_g = int(nlp["g"].numel())
    return nlp, np.array(lbx), np.array(ubx), np.zeros(n_g), np.zeros(n_g), eq


def time_solver(name: str, nlp, lbx, ubx, lbg, ubg, eq, iterations: int) -> dict:
    """Run at most ``iterations`` iterations of FATROP or Ipopt: wall time per iteration (s), and the
    solver's own share of it (wall time minus CasADi's function evaluations: the linear algebra)."""
    if name == "fatrop":
        opts = {"structure_detection": "auto", "equality": eq,
                "fatrop": {"max_iter": iterations, "print_level": 0}, "print_time": False}
    else:
        opts = {"print_time": False,
                "ipopt": {"max_iter": iterations, "print_level": 0, "sb": "yes", "linear_solver": "mumps"}}
    solver = ca.nlpsol("s", name, nlp, opts)
    x0 = np.clip(np.zeros(len(lbx)), lbx, ubx)
    t = time.perf_counter()
    solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t
    stats = solver.stats()
    its = int(stats.get("iter_count", iterations)) or iterations
    evals = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    return {"solver": name, "iterations": its, "wall_s": wall, "per_iteration_s": wall / its,
            "own_per_iteration_s": (wall - evals) / its, "status": stats.get("return_status", "")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--intervals", type=int, default=50)
    ap.add_argument("--model", choices=("sagittal", "3d", "both"), default="both")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--solvers", default="fatrop,ipopt")
    args = ap.parse_args()
    models = list(MODELS) if args.model == "both" else [args.model]
    print("| model | intervals | nx | nu | ng | solver | iterations | s/iteration | without evaluations |")
    print("|---|---|---|---|---|---|---|---|---|")
    for m in models:
        nx, nu, ng = stage_sizes(*point_sizes(MODELS[m]))
        problem = stand_in_nlp(nx, nu, ng, args.intervals)
        for name in args.solvers.split(","):
            r = time_solver(name, *problem, args.iterations)
            print(f"| {m} | {args.intervals} | {nx} | {nu} | {ng} | {name} | {r['iterations']} | "
                  f"{r['per_iteration_s']:.3f} | {r['own_per_iteration_s']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
