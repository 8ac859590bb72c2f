"""The 3D model against the sagittal reduction: set-up and solve time, iterations, NLP size, peak
memory, verdicts and the peaks side by side (goal: a 3D case in <= 2 min on 2 cores).

    python benchmarks/model_3d.py [CASE ...] [--intervals N] [--tendon elastic|rigid] [--scheme S]
                                  [--symmetry auto|none|sagittal ...] [--no-sagittal] [--max-iterations K]

CASE names a case of problems/3d/ and problems/ (default: set1_com set1_trunk). Every solve runs
in its own process (so each peak memory is that solve's), from the default guess. ``--symmetry`` solves each 3D case
once per value given (``none``: the whole model; ``sagittal``: its symmetric half, checked on the whole model);
Ipopt's own timers give the linear algebra's share (``ComputeSearchDirection``: factorisations and back-solves), and its
MUMPS interface the size of
the factors (MUMPS's INFO(9), reals, and INFO(10), integers, the largest over the solve: the fill).
``--max-iterations K`` stops each solve after K iterations and skips the checks: the cost of an iteration and the
fill, in minutes, where a whole solve takes an hour.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PEAKS = [("com_cm", "CoM cm"), ("trunk_deg", "trunk deg"), ("hip_flexion_deg", "hip deg"),
         ("knee_flexion_deg", "knee deg"), ("ankle_dorsiflexion_deg", "ankle + deg"),
         ("ankle_plantarflexion_deg", "ankle - deg")]


def _search_directions_s(timing_file: Path) -> float | None:
    """Ipopt's wall time computing search directions (s): the KKT factorisations and back-solves (its MUMPS interface
    leaves the LinearSystemFactorization timer at 0), from its timing statistics; None without them."""
    import re

    if not timing_file.is_file():
        return None
    m = re.search(r"ComputeSearchDirection\.*:\s*[\d.]+ \(sys:\s*[\d.]+ wall:\s*([\d.]+)\)",
                  timing_file.read_text())
    return float(m.group(1)) if m else None


def _mumps_factor_size(log_file: Path) -> tuple[int | None, int | None]:
    """(reals, integers) MUMPS held its factors in (INFO(9), INFO(10)), the largest over the solve, from Ipopt's
    output file at print level 6 or more; (None, None) without them. MUMPS gives a size past 2^31 as minus millions."""
    import re

    if not log_file.is_file():
        return None, None
    text = log_file.read_text()

    def largest(which: str) -> int | None:
        found = [int(v) for v in re.findall(rf"\(INFO\({which}\)\) = (-?\d+)", text)]
        return max((-v * 10**6 if v < 0 else v) for v in found) if found else None

    return largest("9"), largest("10")


def one(problem_file: str, intervals: int | None, tendon: str | None, scheme: str | None,
        symmetry: str | None = None, max_iterations: int | None = None) -> dict:
    """Solve and re-check one problem in this process; its figures as a dict."""
    import tempfile

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from timed import timed_solve

    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.whole_model import on_whole_model
    from colloc_balance.transcription.outcomes import peaks, peaks_3d
    from colloc_balance.verify.checks import collocation_verdict, forward_verdict, run_checks

    timing = Path(tempfile.mkdtemp()) / "ipopt.txt"
    overrides = {"solver.ipopt": {"print_timing_statistics": "yes", "output_file": str(timing),
                                  "file_print_level": 6}}  # 6: MUMPS's factor sizes
    if max_iterations:
        overrides["solver.max_iterations"] = max_iterations
    if symmetry and "3d" in Path(problem_file).parts:
        overrides["symmetry"] = symmetry
    problem = load_problem(problem_file, overrides)
    if intervals:
        problem = problem.with_intervals(intervals)
    if tendon:
        problem = replace(problem, tendon=tendon)
    if scheme:
        problem = replace(problem, mesh=replace(problem.mesh, scheme=scheme))
    ocp, solver, half_sol, secs = timed_solve(problem)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # of the set-up and solve
    t = time.perf_counter()
    sol = on_whole_model(half_sol)  # a half's optimum is checked and reported on the whole model
    checks = None if max_iterations else run_checks(sol)
    t_checks = time.perf_counter() - t
    factor_reals, factor_integers = _mumps_factor_size(timing)
    jac_nnz = solver._solver.get_function("nlp_jac_g").sparsity_out(1).nnz()
    hess_nnz = solver._solver.get_function("nlp_hess_l").sparsity_out(0).nnz()
    out = {"case": problem.case, "model": Path(problem.model_file).name + (" (half)" if ocp.half else ""),
           "search_directions_s": _search_directions_s(timing), "status": sol.status,
           "iterations": sol.iterations, "objective": sol.objective, "build_s": secs["build"],
           "create_s": secs["create"], "solve_s": secs["solve"], "checks_s": t_checks,
           "variables": ocp.layout.size, "constraints": len(ocp.lbg), "jacobian_nnz": jac_nnz,
           "hessian_nnz": hess_nnz,
           "factor_reals": factor_reals, "factor_integers": factor_integers,
           "collocation": bool(collocation_verdict(sol)["accepted"]),
           "forward": None if checks is None else bool(forward_verdict(sol, checks.stabilised)["accepted"]),
           "gap_deg": None if checks is None else checks.stabilised.max_joint_gap_deg,
           "correction": None if checks is None else checks.stabilised.max_correction,
           "evaluations_s": solver.eval_times_s(), "peaks": peaks(sol),
           "peak_mb": peak_mb, "peak_with_checks_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if ocp.model.is_3d:
        out["peaks_3d"] = peaks_3d(sol)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("cases", nargs="*", default=["set1_com", "set1_trunk"])
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--tendon", choices=("elastic", "rigid"), default=None)
    ap.add_argument("--scheme", choices=("hermite-simpson", "trapezoidal"), default=None)
    ap.add_argument("--symmetry", nargs="+", choices=("auto", "none", "sagittal"), default=["auto"])
    ap.add_argument("--no-sagittal", action="store_true", help="the 3D model only (no sagittal-model solve)")
    ap.add_argument("--max-iterations", type=int, default=None,
                    help="stop each solve after this many iterations and skip the checks (iteration cost, fill)")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # internal: one problem file, JSON out
    ap.add_argument("--one-symmetry", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.intervals, args.tendon, args.scheme, args.one_symmetry, args.max_iterations)))
        return
    import casadi as ca

    env = dict(os.environ)  # as the command line does: a fixed thread count (reproducible iterations)
    env.setdefault("OMP_NUM_THREADS", str(os.cpu_count() or 1))
    env.setdefault("OMP_DYNAMIC", "FALSE")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, OMP_NUM_THREADS={env['OMP_NUM_THREADS']}, Python "
          f"{platform.python_version()}, CasADi {ca.__version__}; cold starts, one process per solve; mesh "
          f"{args.intervals or 'of the problem file'}, "
          f"tendon {args.tendon or 'of the problem file'}, scheme {args.scheme or 'of the problem file'}")
    extra = sum([[f"--{k}", str(v)] for k, v in (("intervals", args.intervals), ("tendon", args.tendon),
                                                   ("scheme", args.scheme), ("max-iterations", args.max_iterations))
                 if v], [])
    rows = []
    for case in args.cases:
        runs = [("problems/3d", s) for s in args.symmetry] + ([] if args.no_sagittal else [("problems", None)])
        for folder, symmetry in runs:
            f = ROOT / folder / f"{case}.yaml"
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, __file__, "--one", str(f)] + extra
                                  + (["--one-symmetry", symmetry] if symmetry else []), capture_output=True, text=True,
                                  env=env)
            if proc.returncode != 0:
                print(f"{case} ({folder}): FAILED\n{proc.stderr[-1500:]}", flush=True)
                continue
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            r["wall_s"] = time.perf_counter() - t
            rows.append(r)
            print(f"{case:<12} {r['model']:<24} {r['variables']:>7} vars {r['constraints']:>7} constr "
                  f"{r['jacobian_nnz']:>8} Jac nnz {r['hessian_nnz']:>8} Hess nnz | set-up {r['build_s'] + r['create_s']:6.1f} s, Ipopt "
                  f"{r['solve_s']:7.1f} s ({r['iterations']} it, {r['solve_s'] / max(1, r['iterations']):.2f} s/it), "
                  f"checks {r['checks_s']:6.1f} s, peak {r['peak_mb']:6.0f} MB ({r['peak_with_checks_mb']:.0f} with the "
                  f"checks) | {r['status']}, colloc {'ok' if r['collocation'] else 'REJ'}, forward "
                  + ("not checked" if r["forward"] is None else
                     f"{'ok' if r['forward'] else 'REJ'} (gap {r['gap_deg']:.3f} deg, correction {r['correction']:.4f})"),
                  flush=True)
            fact = r.get("search_directions_s")
            print("             evaluations: " + ", ".join(f"{k} {v:.1f} s" for k, v in r["evaluations_s"].items())
                  + ("" if fact is None else f"; search directions (factorisations, back-solves) {fact:.1f} s ({fact / max(1, r['iterations']):.2f} s/it)")
                  + ("" if r.get("factor_reals") is None else
                     f"; MUMPS factors {r['factor_reals'] / 1e6:.1f} M reals, {r['factor_integers'] / 1e6:.2f} M integers"))
    print("\npeaks, 3D vs sagittal:")
    print(f"{'case':<12} {'model':<24} " + " ".join(f"{h:>12}" for _, h in PEAKS))
    for r in rows:
        print(f"{r['case']:<12} {r['model']:<24} " + " ".join(f"{r['peaks'][k]:12.2f}" for k, _ in PEAKS))
    for case in args.cases:
        pair = [r for r in rows if r["case"] == case]
        for a in pair[:-1] if len(pair) > 1 and not args.no_sagittal else []:
            b = pair[-1]
            print(f"{case:<12} {a['model'] + ' - sagittal':<24} " + " ".join(f"{a['peaks'][k] - b['peaks'][k]:+12.2f}"
                                                                          for k, _ in PEAKS))
    print("goal: a 3D case in <= 2 min on 2 cores (Ipopt + set-up)")


if __name__ == "__main__":
    main()
