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
from colloc_balance.verify.checks import Checks, collocation_verdict, feet_report, forward_verdict, open_loop_report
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
            "legs": problem.excitation.legs} if sol.ocp.model.is_3d else {}),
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


def _f(v, spec: str) -> str:
    """Format a number, or 'n/a' where a diverged simulation left none (null in summary.json)."""
    return "n/a" if v is None else format(v, spec)


def _gap_growth_text(g: dict | None) -> str:
    """'; past 0.1 deg at 0.61 s, 1 deg at 0.83 s (the gap grows at ~10 /s)' for a policy replay that leaves."""
    if not g or g.get("past_0.1_deg_s") is None:
        return ""
    text = f"; past 0.1 deg at {g['past_0.1_deg_s']:.3f} s"
    if g.get("past_1_deg_s") is not None:
        text += f", 1 deg at {g['past_1_deg_s']:.3f} s"
    if g.get("growth_rate_1_s") is not None:
        text += f" (the gap grows at ~{g['growth_rate_1_s']:.1f} /s)"
    return text


def _control_lines(summ: dict) -> list[str]:
    c = summ.get("control") or {}
    if c.get("mode") != "delayed_feedback":
        return []
    top = c["largest_gains"][0] if c["largest_gains"] else None
    return [f"control: delayed feedback, tau {1e3 * c['feedback_delay_s']:.0f} ms, {c['n_gain_variables']} gain "
            f"variables ({c['gains']}), {c['nonzero_gains']} gains > 1e-4"
            + (f", largest {top['muscle']} {top['direction']} {top['per_unit']:.3g} {top['unit']}" if top else "")
            + (f"; {len(c['inactive_directions'])} direction(s) never sensed on this trajectory, their gains "
               f"undetermined ({', '.join(c['inactive_directions'])})" if c.get("inactive_directions") else "")
            + "; share of the response by signal: " + ", ".join(f"{k} {100 * v:.0f} %"
                                                               for k, v in c["signal_share"].items())
            + (f"; feedforward effort term {c['feedforward_effort_term']:.4g} (weight {c['feedforward_weight']:g})"
               if c.get("feedforward") == "free" else "")
            + (f"; price of the gains {c['gain_price_term']:.4g} (weight {c['gain_weight']:g} per squared gain)"
               if c.get("gain_weight") else "")] + _standing_stability_lines(c.get("standing_stability")) \
        + _frozen_loop_lines(c.get("frozen_loop"))


def _frozen_loop_lines(fl: dict | None) -> list[str]:
    if not fl:
        return []
    return [f"    the loop frozen along the response (linearised, delayed, every {fl['every_s']:g} s): rightmost root "
            f"{fl['largest_root_1_s']:+.2f} /s at {fl['largest_root_time_s']:.2f} s, {fl['end_root_1_s']:+.2f} /s at the "
            f"end; right of 0 in {100 * fl['unstable_fraction']:.0f} % of the samples, adding up to a growth of "
            f"{fl['unstable_growth']:.2f} (x{math.exp(min(fl['unstable_growth'], 700.0)):.3g})"]


def _standing_stability_lines(st: dict | None) -> list[str]:
    if not st or st["growth_rate_1_s"] <= 0:
        return []
    tau, pd, pda = (1e3 * st[k] for k in ("feedback_delay_s", "pd_critical_delay_s", "pda_critical_delay_s"))
    verdict = ("beyond both: no law of these signals can be expected to hold quiet standing" if st["delay_beyond_pda_limit"]
               else "beyond the PD limit, within the PDA limit by {:.0f} ms, before any activation or tendon lag".format(pda - tau)
               if st["delay_beyond_pd_limit"] else "within both")
    floor = st.get("standing_min_activation")
    cocontraction = f" (co-contracting: every activation >= {floor:.2f})" if floor is not None else ""
    lines = [f"    quiet standing{cocontraction} unstable at {st['growth_rate_1_s']:.1f} /s: a delayed PD law holds such a mode only below "
             f"{pd:.0f} ms, PDA below {pda:.0f} ms (idealised); this law's delay {tau:.0f} ms is {verdict}"]
    modes = st.get("unstable_modes") or []
    if modes:
        seen = [f"{m['growth_rate_1_s']:.1f} /s ({m['largest_coordinate']}): {max(m['sensed_scales_per_deg'].values()):.3f}"
                for m in modes]
        lines.append("    how much the sensed signals see of each unstable mode (signal scales per deg, largest signal): "
                     + "; ".join(seen))
    cl = st.get("closed_loop")
    if cl:
        lines.append(f"    the optimised law at quiet standing (linearised, delayed): rightmost root {cl['abscissa_1_s']:+.2f} /s, "
                     + ("it holds standing" if cl["holds_standing"] else "it does not hold standing")
                     + ("" if cl["law_slope_at_standing"] == "signed gains" else " (the ramp law is flat there)"))
    return lines


def _decided(d: dict) -> str:
    """'ACCEPTED'/'REJECTED' with the figure that decided it (the worst failure, or the closest call)."""
    fig = d["decided_by"]
    word = "ACCEPTED" if d["accepted"] else "REJECTED"
    rel = "<=" if d["accepted"] else ">"
    return f"{word} by {fig['figure']} {_f(fig['value'], '.4g')} {rel} {fig['limit']:.4g}"


def _cop_line(summ: dict) -> str:
    cop = summ["cop"]
    if "per_foot" not in cop:
        return (f"CoP {cop['min_m'] * 100:.1f} .. {cop['max_m'] * 100:.1f} cm (heel {cop['heel_m'] * 100:.1f}, "
                f"toe {cop['toe_m'] * 100:.1f})")
    parts = [f"{b}: CoP {d['cop_u_min_m'] * 100:.1f} .. {d['cop_u_max_m'] * 100:.1f} cm along the sole "
             f"({d['heel_m'] * 100:.0f} .. {d['toe_m'] * 100:.1f}), {d['cop_v_min_m'] * 100:+.1f} .. "
             f"{d['cop_v_max_m'] * 100:+.1f} cm across ({d['sole_v_min_m'] * 100:+.1f} .. {d['sole_v_max_m'] * 100:+.1f}),"
             f" Fy {d['fy_min_N']:.0f} .. {d['fy_max_N']:.0f} N"
             + (f" (unloaded, < 1 % of body weight, at {d['unloaded_points']} points)" if d["unloaded_points"] else "")
             for b, d in cop["per_foot"].items()]
    return "\n  ".join(parts)


def _peaks_3d_line(summ: dict) -> str:
    p = summ.get("peaks_3d")
    if not p:
        return ""
    legs = ", ".join(f"{c} {p[f'{c}_r_deg']:.1f}/{p[f'{c}_l_deg']:.1f}" for c in
                     ("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion", "ankle_dorsiflexion",
                      "subtalar_angle") if f"{c}_r_deg" in p)
    return (f"\n3D (direction {summ['direction_deg']:g} deg, legs {summ['legs']}): right/left peaks (deg) {legs}; "
            f"HAT lean {p['hat_pitch_deg']:.2f}, roll {p['hat_roll_deg']:.2f} deg; CoM lateral "
            f"{p['com_lateral_cm']:.2f} cm; feet constraint residual <= {p['constraint_residual_max']:.1e}")


def _mesh_lines(summ: dict) -> list[str]:
    """The mesh-convergence verdict and the estimated remaining error of the objective and the peaks."""
    m = summ["mesh"]
    conv = m.get("convergence")
    if conv is None:
        if m.get("given_nodes"):
            return [f"mesh: {m['intervals']} given intervals (a walk's: the converged mesh of its first point), "
                    "not re-checked for this point"]
        return [f"mesh: {m['intervals']} intervals, no convergence check (mesh.convergence off): the figures are "
                "this mesh's"]
    sizes = " -> ".join(str(r["intervals"]) for r in m["history"])
    verdict = "CONVERGED" if conv["converged"] else f"NOT CONVERGED ({conv['reason']})"
    rem = conv["remaining_error"]

    def r(k, unit, scale=1.0, fmt=".3f"):
        return "?" if rem.get(k) is None else f"{scale * rem[k]:{fmt}}{unit}"
    obj = summ["solver"]["objective"]
    resumed = "" if conv.get("resumed_after_mesh") is None else \
        f"; resumed after mesh {conv['resumed_after_mesh'] + 1}, times summed over both runs"
    return [f"mesh convergence: {verdict} over {sizes} intervals (shortest {1e3 * m['min_interval_s']:.2f} ms"
            f"{resumed})",
            f"    estimated remaining error: objective {r('objective', ' %', 100 / max(abs(obj), 1e-12), '.2f')}, "
            f"CoM {r('com_cm', ' cm')}, trunk {r('trunk_deg', ' deg')}, hip {r('hip_flexion_deg', ' deg')}, "
            f"knee {r('knee_flexion_deg', ' deg')}, ankle {r('ankle_dorsiflexion_deg', '')}/"
            f"{r('ankle_plantarflexion_deg', ' deg')}"]


def format_summary(summ: dict) -> str:
    """One screen for the terminal."""
    s, p, a = summ["solver"], summ["peaks"], summ["acceptance"]
    c, f, o = a["collocation"], a["forward"], a["open_loop"]
    ft = summ["feet"]

    def end_state(d):
        return (f"x {_f(d['com_cm'], '+.3f')} cm, v {_f(d['com_vel_cm_s'], '+.3f')} cm/s, "
                f"trunk {_f(d['trunk_deg'], '+.3f')} deg, joint speeds <= {_f(d['max_joint_speed_deg_s'], '.3f')} deg/s")

    leave = o["leaves_optimum_at_s"]
    lines = [
        f"case {summ['case']}  weights k_x={summ['weights']['k_x']:g} k_theta={summ['weights']['k_theta']:g} "
        f"k_mu={summ['weights']['k_mu']:g}",
        f"solver: {s['status']} ({'success' if s['success'] else 'FAILED'}), {s['iterations']} iterations, "
        f"{s['wall_time_s']:.1f} s, objective {s['objective']:.4g}",
        "  terms: " + ", ".join(f"{k} {v:.4g}" for k, v in s["terms"].items()),
        f"peaks: CoM {p['com_cm']:.2f} cm, trunk {p['trunk_deg']:.2f} deg, hip {p['hip_flexion_deg']:.2f} deg, "
        f"knee {p['knee_flexion_deg']:.2f} deg, ankle +{p['ankle_dorsiflexion_deg']:.2f}/"
        f"-{p['ankle_plantarflexion_deg']:.2f} deg" + _peaks_3d_line(summ),
        f"effort ({summ['effort']['measure']}): mean {summ['effort']['mean_effort_measure']:.4f}, mean sum a^2 "
        f"{summ['effort']['mean_sum_sq_activation']:.4f};  " + _cop_line(summ),
        f"feet: vertical reaction {ft['fy_min_N']:.0f} .. {ft['fy_max_N']:.0f} N (body weight {ft['body_weight_N']:.0f} N),"
        f" largest |Fx|/Fy {_f(ft['max_friction_ratio'], '.3f')}",
        *_mesh_lines(summ),
        f"collocation ({summ['mesh']['intervals']} intervals): {_decided(c)}",
        f"    end: {end_state(c)}",
        f"forward ({'policy replay' if f.get('replay') == 'policy' else 'stabilised replay'}): {_decided(f)}",
        f"    end: {end_state(f)}",
        (f"    largest joint gap {_f(f['max_joint_gap_deg'], '.3f')} deg (the law alone, no controller added)"
         + _gap_growth_text(f.get("gap_growth"))
         if f.get("replay") == "policy" else
         f"    largest joint gap {_f(f['max_joint_gap_deg'], '.3f')} deg; feedback correction largest "
         f"{_f(f['max_feedback_correction'], '.4f')} ({f['max_feedback_correction_muscle']} at "
         f"{f['max_feedback_correction_time_s']:.3f} s), median {_f(f['median_feedback_correction'], '.2e')}")
        + ("" if f["completed"] else f"; {f['message']}"),
        *_control_lines(summ),
        "open-loop replay (reported): " + (f"leaves the optimum by > 1 deg at {leave:.3f} s" if leave is not None
                                             else "stays within 1 deg of the optimum")
        + f"; unstable mode up to {_f(o['growth_rate_1_s'], '.1f')} /s (mean growth {_f(o['mean_growth_rate_1_s'], '.1f')} /s)",
        f"per-interval check (reported): largest joint error {_f(a['per_interval']['max_joint_error_deg'], '.2e')} deg"
        + (f"; under the law itself {_f(a['per_interval']['law_max_joint_error_deg'], '.2e')} deg (interval from "
           f"{a['per_interval']['law_max_joint_error_interval_start_s']:.3f} s; median "
           f"{_f(a['per_interval']['law_median_joint_error_deg'], '.2e')})"
           if "law_max_joint_error_deg" in a["per_interval"] else ""),
    ]
    return "\n".join(lines)
