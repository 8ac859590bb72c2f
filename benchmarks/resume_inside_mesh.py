"""What resuming a mesh's solve from a kept iterate costs: iterations and the optimum reached, against the solve run
through.

    python benchmarks/resume_inside_mesh.py [problems/set1_trunk.yaml] [--intervals 12] [--at 0.25,0.5,0.75]
        [--set KEY=VALUE ...] [--print-level N]

The case is solved once from the default guess on a uniform mesh, with the checkpoint's iterate keeper handing over
every iteration's iterate (what ``iterate.npz`` would hold had the process been killed there). Then, for each
fraction in ``--at``, the solve is resumed from the iterate at that fraction of its iterations exactly as a resumed
mesh loop does (``refinement.resume_solve``: warm, at the kept barrier parameter). Prints, for each, the iterations
before and after, their sum against the uninterrupted solve's, and how far its optimum lies from the uninterrupted
one (objective, relative; every reported peak, deg / cm).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from colloc_balance.problem.dotted import parse_assignment
from colloc_balance.problem.problem_file import load_problem
from colloc_balance.solver.ipopt import Solver
from colloc_balance.solver.live import IterateKeeper, keeping_iterates
from colloc_balance.solver.refinement import resume_solve
from colloc_balance.transcription.ocp import build_ocp
from colloc_balance.transcription.outcomes import peaks

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problem", nargs="?", default=str(ROOT / "problems" / "set1_trunk.yaml"))
    ap.add_argument("--intervals", type=int, default=12, help="uniform mesh (default 12)")
    ap.add_argument("--at", default="0.25,0.5,0.75", help="where to resume, as fractions of the solve's iterations")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="problem-file override")
    ap.add_argument("--print-level", type=int, default=0, help="Ipopt's print level of the resumed solves")
    args = ap.parse_args()
    overrides = {"mesh.convergence.enabled": False}
    overrides.update(dict(parse_assignment(kv) for kv in args.set))  # values read as YAML, as the CLI does
    problem = load_problem(Path(args.problem), overrides).with_intervals(args.intervals)
    ocp = build_ocp(problem)
    kept: list[dict] = []
    t = time.perf_counter()
    with keeping_iterates(IterateKeeper(kept.append, every_s=0.0)):
        full = Solver(ocp, print_level=0).solve(problem)
    wall = time.perf_counter() - t
    full_peaks = peaks(full)
    print(f"{problem.case} on {args.intervals} intervals, {ocp.w0.size} variables; run through: {full.status}, "
          f"{full.iterations} iterations, {wall:.1f} s, objective {full.objective:.8g}")
    print(f"{'resumed at':>10} {'barrier mu':>10} {'after':>6} {'in all':>7} {'extra':>6} {'s after':>8} "
          f"{'objective rel':>13} {'peaks <= (deg)':>14} {'CoM (cm)':>9}  status")
    for frac in (float(f) for f in args.at.split(",")):
        k = min(len(kept) - 1, max(1, round(frac * full.iterations)))
        it = {**kept[k], "saved_at": "-"}
        t = time.perf_counter()
        res = resume_solve(ocp, problem, it, args.print_level, lambda *a: None)
        s = time.perf_counter() - t
        p = peaks(res)
        worst = max(abs(p[n] - full_peaks[n]) for n in p if n != "com_cm")
        total = it["iteration"] + res.iterations
        print(f"{it['iteration']:>10d} {it['mu']:>10.2g} {res.iterations:>6d} {total:>7d} {total - full.iterations:>+6d} "
              f"{s:>8.1f} {res.objective / full.objective - 1:>+13.1e} {worst:>14.1e} "
              f"{abs(p['com_cm'] - full_peaks['com_cm']):>9.1e}  {res.status}", flush=True)


if __name__ == "__main__":
    main()
