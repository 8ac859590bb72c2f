"""A solved case's folder (formulation section 9): summary.json, trajectories CSV, OpenSim .sto/.mot, a figure,
the animation of the motion (motion.gif) and a page to look at it all (index.html).

Folders are written atomically: everything goes to a temporary sibling that is renamed
into place at the end, so a killed run never leaves a half-written case.
"""
from __future__ import annotations

import csv
import json
import math
import os
import platform
import shutil
import tempfile
from pathlib import Path

import numpy as np

from colloc_balance.output.animation import write_animation
from colloc_balance.output.feedback_figures import control_summary
from colloc_balance.output.html import write_case_page
from colloc_balance.version import __version__
from colloc_balance.transcription.outcomes import feet_3d, peaks, peaks_3d
from colloc_balance.verify.checks import (Checks, collocation_verdict, feet_report, forward_verdict, open_loop_report,
                                          require_whole_model)
from colloc_balance.verify.simulate import spline_knot_values


#: The environment variable that turns the per-case figures (trajectories.png, motion.gif and a feedback case's
#: gains.png and feedback_contributions.png) off: ``none``; ``all`` (or unset) draws them. The command line's
#: ``--no-figures`` sets it, so a sweep's worker processes inherit it. Drawing is ~40 % of a small case's time.
FIGURES_ENV = "COLLOC_BALANCE_FIGURES"


def figures_wanted() -> bool:
    """Whether case folders get their figures (``COLLOC_BALANCE_FIGURES``: ``all``, the default, or ``none``)."""
    value = os.environ.get(FIGURES_ENV, "all").strip().lower()
    if value not in ("all", "none"):
        raise ValueError(f"environment variable {FIGURES_ENV}={value!r}: expected all or none "
                         "(none: no per-case figures or animation, as --no-figures)")
    return value == "all"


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


def write_knots_csv(path: Path, sol) -> None:
    """The spline's knots: one row per knot, its time (s) and every muscle's excitation there."""
    names = ["time_s"] + [f"excitation_{m.name}" for m in sol.ocp.model.muscles]
    write_csv(path, names, np.vstack([sol.ocp.knot_times, spline_knot_values(sol)]))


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


def _unit(joint) -> str:
    """CSV unit of a coordinate: deg for a revolute joint, m for a slider (3D pelvis translations)."""
    return "deg" if joint.type == "revolute" else "m"


def _in_unit(joint, values):
    return np.degrees(values) if joint.type == "revolute" else values


def _columns(sol, checks: Checks | None) -> tuple[list[str], np.ndarray]:
    model = sol.ocp.model
    names, cols = ["time_s"], [sol.times]
    for i, (c, j) in enumerate(zip(model.coordinates, model.joints)):
        names.append(f"{c}_{_unit(j)}"), cols.append(_in_unit(j, sol.q[i]))
    for i, (c, j) in enumerate(zip(model.coordinates, model.joints)):
        names.append(f"{c}_speed_{_unit(j)}_s"), cols.append(_in_unit(j, sol.qd[i]))
    s = sol.signals
    for k, v in [("com_x_cm", s["x_cm"]), ("com_vel_cm_s", s["xdot_cm_s"]), ("com_acc_cm_s2", s["xddot_cm_s2"]),
                 ("trunk_deg", np.degrees(s["theta_rad"])), ("trunk_vel_deg_s", np.degrees(s["omega_rad_s"])),
                 ("cop_x_m", sol.extra["cop_x_m"]), ("reaction_x_N", sol.extra["reaction_x_N"]),
                 ("reaction_y_N", sol.extra["reaction_y_N"])]:
        names.append(k), cols.append(v)
    for k in sol.ocp.extra_names[5:]:  # 3D models: lateral CoM, HAT lean and roll, per-foot CoP and Fy
        names.append(k), cols.append(sol.extra[k])
    xp, vp, ap = sol.ocp.platform
    names += ["platform_x_m", "platform_v_m_s", "platform_a_m_s2"]
    cols += [xp, vp, ap]
    for j, m in enumerate(model.muscles):
        names.append(f"excitation_{m.name}"), cols.append(sol.excitations[j])
    for j, m in enumerate(model.muscles):
        names.append(f"activation_{m.name}"), cols.append(sol.activations[j])
    if sol.ocp.elastic:
        for j, m in enumerate(model.muscles):
            names.append(f"tendon_force_n_{m.name}"), cols.append(sol.tendon_forces[j])
    if checks is not None:
        for label, run in (("forward", checks.stabilised), ("open_loop", checks.open_loop)):
            for i, (c, j) in enumerate(zip(model.coordinates, model.joints)):
                names.append(f"{label}_{c}_{_unit(j)}"), cols.append(_in_unit(j, run.states[i]))
            names += [f"{label}_com_x_cm", f"{label}_trunk_deg"]
            cols += [run.signals["x_cm"], np.degrees(run.signals["theta_rad"])]
        corr = checks.stabilised.correction
        names.append("feedback_max_abs"), cols.append(np.max(np.abs(corr), axis=0))
        for j, m in enumerate(model.muscles):
            names.append(f"feedback_{m.name}"), cols.append(corr[j])
    return names, np.vstack(cols)


def write_csv(path: Path, names: list[str], data: np.ndarray) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data.T:
            w.writerow([f"{v:.10g}" for v in row])


def write_sto(path: Path, names: list[str], data: np.ndarray, in_degrees: bool, title: str) -> None:
    """OpenSim storage file (.sto / .mot), version 1 header, tab separated."""
    with path.open("w") as fh:
        fh.write(f"{title}\nversion=1\nnRows={data.shape[1]}\nnColumns={len(names)}\n"
                 f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
        fh.write("\t".join(names) + "\n")
        for row in data.T:
            fh.write("\t".join(f"{v:.10g}" for v in row) + "\n")


def opensim_coordinates(sol, states: np.ndarray) -> tuple[list[str], np.ndarray]:
    """gait2392 coordinate values (rad, m) that pose the full model like the solution. Sagittal
    models: both legs from ours (OpenSim signs), pelvis tilt/tx/ty from the HAT frame, the rest 0.
    3D models: every coordinate (OpenSim signs), the pelvis translations in ground (platform added)."""
    model, dyn = sol.ocp.model, sol.ocp.dyn
    n_q = model.n_q
    if model.is_3d:
        from colloc_balance.dynamics.reroot import removed_coordinate_values

        axis = np.asarray(model.platform_axis)
        removed = removed_coordinate_values(model, states[:n_q])  # a tree rooted at a foot: the floating base's too
        values = [(j, states[i]) for i, j in enumerate(model.joints)] + \
            [(j, removed[j.coordinate]) for j in model.base_joints + model.welded_joints]
        rows3 = {}
        for j, q in values:
            k = {"pelvis_tx": 0, "pelvis_ty": 1, "pelvis_tz": 2}.get(j.opensim_coordinate)
            rows3[j.opensim_coordinate] = j.opensim_sign * q + (axis[k] * sol.ocp.platform[0] if k is not None else 0.0)
        return list(rows3), np.vstack(list(rows3.values()))
    hat_index = [b.name for b in model.bodies].index(model.hat_body)
    rows = {}
    for i, j in enumerate(model.joints):
        if j.opensim_coordinate:
            base = j.opensim_coordinate[:-2] if j.opensim_coordinate.endswith("_r") else j.opensim_coordinate
            for side in ("r", "l"):
                rows[f"{base}_{side}"] = j.opensim_sign * states[i]
    tilt, tx, ty = [], [], []
    for k in range(states.shape[1]):
        q = states[:n_q, k]
        org = np.array(dyn.origins(q, sol.ocp.platform[0, k]))[:, hat_index]
        th = float(dyn.hat(q, np.zeros(n_q))[0])
        tilt.append(model.hat_forward_sign * th)
        tx.append(org[0]), ty.append(org[1])
    rows.update({"pelvis_tilt": np.array(tilt), "pelvis_tx": np.array(tx), "pelvis_ty": np.array(ty)})
    names = ["pelvis_tilt", "pelvis_tx", "pelvis_ty"] + [k for k in rows if not k.startswith("pelvis")]
    return names, np.vstack([rows[n] for n in names])


def plot(sol, checks: Checks | None, path: Path) -> None:
    """Trajectories (collocation, stabilised replay, open-loop replay), the largest excitations and
    the feedback correction the stabilised replay needed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = sol.ocp.model
    t = sol.times
    idx = {c: i for i, c in enumerate(model.coordinates)}
    replay = "policy replay" if sol.ocp.feedback is not None else "stabilised replay"
    runs = [] if checks is None else [(replay, checks.stabilised, "r--"),
                                      ("open-loop replay", checks.open_loop, "c:")]
    fig, axes = plt.subplots(4, 2, figsize=(11, 11.5), sharex=True)
    panels = [("CoM rel. platform, x (cm)", sol.signals["x_cm"], lambda r: r.signals["x_cm"]),
              ("trunk angle (deg)", np.degrees(sol.signals["theta_rad"]), lambda r: np.degrees(r.signals["theta_rad"]))]
    for c, label in [("hip_flexion", "hip flexion (deg)"), ("knee_flexion", "knee flexion (deg)"),
                     ("ankle_dorsiflexion", "ankle dorsiflexion (deg)")]:
        i = idx[c] if c in idx else idx[f"{c}_r"]  # 3D models: the right leg
        panels.append((label + ("" if c in idx else ", right"), np.degrees(sol.q[i]),
                       lambda r, i=i: np.degrees(r.states[i])))
    for ax, (label, y, of_run) in zip(axes.flat, panels):
        ax.plot(t, y, "k-", label="collocation")
        for name, run, style in runs:
            ax.plot(t, of_run(run), style, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    lo = [np.nanmin(y) for _, y, _ in panels]
    hi = [np.nanmax(y) for _, y, _ in panels]
    for ax, a, b in zip(axes.flat, lo, hi):  # keep the scale of the optimum: the open-loop replay diverges
        pad = 0.25 * (b - a) + 1e-6
        ax.set_ylim(a - pad, b + pad)
    axes.flat[0].legend(fontsize=8)
    ax = axes.flat[5]
    order = np.argsort(-np.max(sol.excitations, axis=1))[:8]
    for j in order:
        ax.plot(t, sol.excitations[j], label=model.muscles[j].name)
    ax.set_ylabel("excitation (-)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    ax = axes.flat[6]
    if checks is not None:
        stab = checks.stabilised
        corr = np.abs(stab.tracking.correction_accepted)
        ax.semilogy(stab.tracking.t_accepted, np.maximum(np.max(corr, axis=0), 1e-6), "r-", lw=0.8,
                    label="largest |K dy| over excitations")
        ax.axhline(sol.problem.acceptance["max_feedback_correction"], color="k", ls="--", lw=0.8, label="limit")
        ax.legend(fontsize=7)
    ax.set_ylabel("feedback correction (-)")
    ax.grid(alpha=0.3, which="both")
    ax = axes.flat[7]
    ax.plot(t, sol.extra["reaction_y_N"], "k-", label="vertical")
    ax.plot(t, sol.extra["reaction_x_N"], "b-", label="horizontal")
    if model.is_3d:
        for f in model.feet:
            ax.plot(t, sol.extra[f"{f.body}_fy_N"], lw=0.8, label=f"vertical, {f.body}")
    ax.set_ylabel("platform reaction (N)")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{sol.problem.case}: k_x={sol.problem.weights['k_x']:g}, k_theta={sol.problem.weights['k_theta']:g}, "
                 f"k_mu={sol.problem.weights['k_mu']:g}  ({sol.status})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _per_interval_summary(sol, checks: Checks) -> dict:
    """The largest per-interval joint error (deg), and for a feedback optimum the same under the law itself
    (``law_*``: where, and the median over the intervals)."""
    out = {"max_joint_error_deg": float(np.nanmax(checks.interval_errors_deg))}
    law = checks.law_interval_errors_deg
    if law is not None and np.any(np.isfinite(law)):
        k = int(np.nanargmax(law))
        out.update(law_max_joint_error_deg=float(law[k]), law_max_joint_error_interval_start_s=float(sol.ocp.nodes[k]),
                   law_median_joint_error_deg=float(np.nanmedian(law)))
    return out


def write_case(out_dir: str | Path, sol, checks: Checks, config_hash: str = "",
               attempts: list | None = None, extra_files: dict | None = None,
               figures: bool | None = None) -> dict:
    """Write ``<out_dir>/<case>/`` atomically; returns the summary dict. ``figures`` (default
    :func:`figures_wanted`): draw the figures and the animation; without them every data file is still written."""
    require_whole_model(sol, "write_case")
    figures = figures_wanted() if figures is None else figures
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    final = out_dir / sol.problem.case
    tmp = Path(tempfile.mkdtemp(prefix=f".{sol.problem.case}.", dir=out_dir))
    try:
        summ = summary(sol, checks, config_hash, attempts)
        summ["animation"] = (_animate(sol, tmp / "motion.gif") if figures else
                             {"file": "motion.gif", "written": False, "skipped": "figures off (--no-figures)"})
        (tmp / "summary.json").write_text(summary_json(summ))
        names, data = _columns(sol, checks)
        write_csv(tmp / "trajectories.csv", names, data)
        if sol.ocp.knot_times is not None:
            write_knots_csv(tmp / "excitation_knots.csv", sol)
        onames, odata = opensim_coordinates(sol, sol.states)
        write_sto(tmp / "joint_angles.mot",
                  ["time"] + onames,
                  np.vstack([sol.times, np.vstack([np.degrees(r) if not n.endswith(("_tx", "_ty", "_tz")) else r
                                                   for n, r in zip(onames, odata)])]),
                  True, "joint_angles")
        snames = [f"/jointset/{_joint_of(n)}/{n}/value" for n in onames]
        if sol.ocp.model.is_3d:  # every muscle is OpenSim's own
            acts = [f"/forceset/{m.name}/activation" for m in sol.ocp.model.muscles]
            act_rows = list(sol.activations)
        else:
            acts = [f"/forceset/{m.name}_{side}/activation" for m in sol.ocp.model.muscles for side in ("r", "l")]
            act_rows = [a for a in sol.activations for _ in range(2)]
        write_sto(tmp / "states.sto", ["time"] + snames + acts,
                  np.vstack([sol.times, odata, np.vstack(act_rows)]), False, "states")
        if figures:
            plot(sol, checks, tmp / "trajectories.png")
        if sol.ocp.feedback is not None:
            from colloc_balance.output.feedback_figures import write_feedback_files

            write_feedback_files(tmp, sol, figures)
        for name, arrays in (extra_files or {}).items():
            np.savez(tmp / name, **arrays)
        write_case_page(tmp, _finite(summ))
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return _finite(summ)


def _animate(sol, path: Path) -> dict:
    """Write the motion's GIF; a failure to draw it is recorded, never the loss of a solved case."""
    try:
        write_animation(sol, path)
        return {"file": path.name, "written": True}
    except Exception as exc:  # noqa: BLE001 - any drawing failure
        return {"file": path.name, "written": False, "error": f"{type(exc).__name__}: {exc}"}


_JOINT_OF = {"pelvis": "ground_pelvis", "hip_": "hip", "knee_angle": "knee", "ankle_angle": "ankle",
             "subtalar_angle": "subtalar", "mtp_angle": "mtp"}


def _joint_of(coord: str) -> str:
    for prefix, joint in _JOINT_OF.items():
        if coord.startswith(prefix):
            return joint if joint == "ground_pelvis" else f"{joint}_{coord[-1]}"
    return coord


def _finite(o):
    """Strict JSON: non-finite numbers (a diverged forward simulation) become null."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, (float, np.floating)) and not math.isfinite(float(o)):
        return None
    return o


def summary_json(summ: dict) -> str:
    """The text of a summary.json: non-finite numbers as null (valid JSON for other tools)."""
    return json.dumps(_finite(summ), indent=2, default=_json_default) + "\n"


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return str(o)
    raise TypeError(type(o))
