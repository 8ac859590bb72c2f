"""summary.json: the record of a solved case (formulation section 9): weights, solver, objective and terms, peaks,
verdicts, mesh history, starts, and the JSON it is written as."""
from __future__ import annotations

import json
import math
import platform
from pathlib import Path

import numpy as np

from colloc_balance.output.feedback_figures import control_summary
from colloc_balance.version import __version__
from colloc_balance.transcription.outcomes import feet_3d, peaks, peaks_3d
from colloc_balance.verify.checks import Checks, collocation_verdict, feet_report, forward_verdict, open_loop_report
from colloc_balance.verify.simulate import spline_knot_values


#: The layout of summary.json (docs/reference/outputs.md); its number changes when a field is renamed or removed.
SUMMARY_FORMAT = "colloc_balance.summary/1"


def _symmetry_summary(sol) -> dict | str:
    """How a 3D case was solved: ``none`` (the whole model) or, for the symmetric half, its size against the whole
    NLP's (variables) beside ``"sagittal"``."""
    if getattr(sol, "reduced", None) is None:
        return "none"
    half = sol.reduced.ocp
    return {"solved_on": "sagittal", "half_coordinates": half.model.n_q, "half_muscles": half.model.n_muscles,
            "half_variables": int(half.w0.size), "whole_variables": int(sol.ocp.w0.size)}


def summary(sol, checks: Checks, config_hash: str = "", attempts: list | None = None) -> dict:
    """formulation section 9 summary of a solved and re-checked case."""
    problem = sol.problem
    s = sol.signals
    t = sol.times
    window = t[-1] - t[0]
    mean_sq = float(np.sum(sol.activations ** 2, axis=0) @ sol.ocp.quad_window_s / window)
    mean_measure = float(np.asarray(s["effort_sum"]) @ sol.ocp.quad_window_s / window)
    cop = sol.extra["cop_x_m"]
    import casadi

    return {
        "format": SUMMARY_FORMAT,
        "case": problem.case,
        "weights": dict(problem.weights),
        "terminal_weights": dict(problem.terminal_weights),
        "effort_scale": problem.effort_scale,
        "model_overrides": dict(problem.model_overrides),
        "overrides": dict(problem.overrides),
        "solver": _solver_summary(sol),
        "peaks": peaks(sol),
        **({"peaks_3d": peaks_3d(sol), "direction_deg": problem.direction_deg,
            "legs": problem.excitation.legs, "symmetry": _symmetry_summary(sol)} if sol.ocp.model.is_3d else {}),
        "effort": {"mean_sum_sq_activation": mean_sq, "measure": problem.effort_measure,
                   "mean_effort_measure": mean_measure},
        "acceptance": {"collocation": collocation_verdict(sol),
                       "forward": forward_verdict(sol, checks.stabilised),
                       "open_loop": open_loop_report(sol, checks.open_loop, checks.stabilised),
                       "per_interval": _per_interval_summary(sol, checks),
                       "criteria": dict(problem.acceptance),
                       **({"end_constraints": end_constraints_summary(problem)}
                          if problem.end_constraint_fraction is not None else {})},
        "feet": feet_report(sol),
        "cop": _cop_summary(sol, cop),
        "support": {"vertical_force_band_N": problem.support.vertical_force_band_N,
                    "friction_coefficient": problem.support.friction_coefficient},
        "check_wall_time_s": dict(checks.wall_time_s),
        "mesh": mesh_summary(sol),
        "excitation": excitation_summary(sol),
        "control": control_summary(sol),
        "tendon": problem.tendon,
        "model": Path(problem.model_file).name,
        **({"tree_root": problem.tree_root, "coordinates": sol.ocp.model.n_q} if problem.tree_root else {}),
        "problem_file": str(problem.file),
        "config_hash": config_hash,
        "attempts": attempts or [],
        "starts": starts_summary(attempts or []),
        "versions": {"colloc_balance": __version__, "casadi": casadi.__version__, "numpy": np.__version__,
                     "python": platform.python_version()},
    }


def excitation_summary(sol) -> dict:
    """summary.json's ``excitation``: the control model, and with the spline its knot times (s) and every muscle's
    excitation at the knots (the values the not-a-knot cubic interpolates; also in excitation_knots.csv)."""
    problem = sol.problem
    out = {"parameterisation": problem.excitation.parameterisation, "delay": problem.delay.excitation}
    if sol.ocp.knot_times is not None:
        values = spline_knot_values(sol)
        out["knot_times_s"] = [float(t) for t in sol.ocp.knot_times]
        out["knot_values"] = {m.name: [float(v) for v in row] for m, row in zip(sol.ocp.model.muscles, values)}
    return out


def end_constraints_summary(problem) -> dict:
    """The end criteria the NLP held as constraints (``end_constraints``): the fraction of the acceptance limits and
    the bounds it put on the last point (cm, cm/s, deg)."""
    return {"fraction": problem.end_constraint_fraction, **problem.end_constraint_limits()}


def starts_summary(attempts: list) -> dict:
    """How the starts of a case compare: how many succeeded, which was kept, and the spread (largest minus
    smallest) of the objective (relative to the kept one) and of every peak over the successful starts. A
    spread beyond the mesh-convergence tolerances means the starts found different local optima."""
    done = [a for a in attempts if a.get("success") and "objective" in a and "peaks" in a]
    chosen = next((a["start"] for a in attempts if a.get("chosen")), attempts[-1]["start"] if attempts else None)
    out = {"tried": len(attempts), "succeeded": len(done), "chosen": chosen}
    if len(done) >= 2:
        objs = [a["objective"] for a in done]
        best = min(objs)
        out["objective_spread_rel"] = float((max(objs) - best) / max(abs(best), 1e-12))
        out["peak_spread"] = {k: float(max(a["peaks"][k] for a in done) - min(a["peaks"][k] for a in done))
                              for k in done[0]["peaks"]}
    return out


def _solver_summary(sol) -> dict:
    """Status, iterations and wall time (s; with mesh convergence: the sums over every mesh solved, the
    final mesh's own as ``final_mesh_*``), objective and cost terms of the final mesh, and whether the per-point
    derivatives ran compiled (``solver.compile``: the same answer, another speed)."""
    out = {"status": sol.status, "success": sol.success, "iterations": sol.iterations,
           "wall_time_s": sol.wall_time_s, "objective": sol.objective, "terms": dict(sol.terms),
           "compiled": bool(sol.problem.solver.compile)}
    if sol.mesh_convergence is not None:
        from colloc_balance.solver.refinement import mesh_totals

        iterations, wall = mesh_totals(sol)
        out.update(iterations=iterations, wall_time_s=wall, final_mesh_iterations=sol.iterations,
                   final_mesh_wall_time_s=sol.wall_time_s)
    return out


def mesh_summary(sol) -> dict:
    """summary.json's ``mesh``: the final mesh (intervals, points, shortest and longest interval) and, with
    mesh convergence, every mesh solved (``history``) and the verdict with the estimated limits."""
    h = np.diff(sol.ocp.nodes)
    out = {"intervals": int(len(h)), "scheme": sol.problem.mesh.scheme, "points": int(len(sol.times)),
           "min_interval_s": float(h.min()), "max_interval_s": float(h.max())}
    if sol.mesh_convergence is None and sol.problem.mesh.nodes_s is not None:
        out["given_nodes"] = True  # explicit nodes (e.g. a walk on its first point's converged mesh)
    if sol.mesh_convergence is not None:
        mc = sol.mesh_convergence
        out["history"] = mc["history"]
        out["convergence"] = {k: v for k, v in mc.items() if k != "history"}
    return out


def _cop_summary(sol, cop) -> dict:
    model = sol.ocp.model
    if not model.is_3d:
        return {"min_m": float(np.min(cop)), "max_m": float(np.max(cop)),
                "heel_m": model.contact.heel_x_m, "toe_m": model.contact.toe_x_m}
    return {"min_m": float(np.min(cop)), "max_m": float(np.max(cop)), "along": "platform axis, both feet",
            "per_foot": feet_3d(sol)}


def _per_interval_summary(sol, checks: Checks) -> dict:
    """The largest per-interval joint error (deg) and how many intervals could not be integrated (the dynamics not
    finite or singular on the way), and for a feedback optimum the same under the law itself (``law_*``: where, and
    the median over the intervals)."""
    errs = np.asarray(checks.interval_errors_deg, float)
    out = {"max_joint_error_deg": float(np.nanmax(errs)) if np.any(np.isfinite(errs)) else float("nan"),
           "failed_intervals": int(np.sum(~np.isfinite(errs)))}
    law = checks.law_interval_errors_deg
    if law is not None and np.any(np.isfinite(law)):
        k = int(np.nanargmax(law))
        out.update(law_max_joint_error_deg=float(law[k]), law_max_joint_error_interval_start_s=float(sol.ocp.nodes[k]),
                   law_median_joint_error_deg=float(np.nanmedian(law)))
    return out


def finite(o):
    """Strict JSON: non-finite numbers (a diverged forward simulation) become null."""
    if isinstance(o, dict):
        return {k: finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [finite(v) for v in o]
    if isinstance(o, (float, np.floating)) and not math.isfinite(float(o)):
        return None
    return o


def summary_json(summ: dict) -> str:
    """The text of a summary.json: non-finite numbers as null (valid JSON for other tools)."""
    return json.dumps(finite(summ), indent=2, default=_json_default) + "\n"


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    raise TypeError(type(o))
