"""A case's tables for other tools: trajectories.csv (every signal at every collocation point), excitation_knots.csv,
and the OpenSim motion files (.sto states, .mot joint angles on gait2392's coordinates)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from colloc_balance.verify.checks import Checks
from colloc_balance.verify.simulate import spline_knot_values


def write_knots_csv(path: Path, sol) -> None:
    """The spline's knots: one row per knot, its time (s) and every muscle's excitation there."""
    names = ["time_s"] + [f"excitation_{m.name}" for m in sol.ocp.model.muscles]
    write_csv(path, names, np.vstack([sol.ocp.knot_times, spline_knot_values(sol)]))


def _unit(joint) -> str:
    """CSV unit of a coordinate: deg for a revolute joint, m for a slider (3D pelvis translations)."""
    return "deg" if joint.type == "revolute" else "m"


def _in_unit(joint, values):
    return np.degrees(values) if joint.type == "revolute" else values


def trajectory_columns(sol, checks: Checks | None) -> tuple[list[str], np.ndarray]:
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


def opensim_coordinates(sol, states: np.ndarray, platform_x_m: np.ndarray | None = None
                        ) -> tuple[list[str], np.ndarray]:
    """gait2392 coordinate values (rad, m) that pose the full model like the solution. Sagittal
    models: both legs from ours (OpenSim signs), pelvis tilt/tx/ty from the HAT frame, the rest 0.
    3D models: every coordinate (OpenSim signs), the pelvis translations in ground (platform added).
    ``platform_x_m``: the platform's position at each column (default: the solution's)."""
    model, dyn = sol.ocp.model, sol.ocp.dyn
    n_q = model.n_q
    xp_m = sol.ocp.platform[0] if platform_x_m is None else np.asarray(platform_x_m)
    if model.is_3d:
        from colloc_balance.dynamics.reroot import removed_coordinate_values

        axis = np.asarray(model.platform_axis)
        removed = removed_coordinate_values(model, states[:n_q])  # a tree rooted at a foot: the floating base's too
        values = [(j, states[i]) for i, j in enumerate(model.joints)] + \
            [(j, removed[j.coordinate]) for j in model.base_joints + model.welded_joints]
        rows3 = {}
        for j, q in values:
            k = {"pelvis_tx": 0, "pelvis_ty": 1, "pelvis_tz": 2}.get(j.opensim_coordinate)
            rows3[j.opensim_coordinate] = j.opensim_sign * q + (axis[k] * xp_m if k is not None else 0.0)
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
        org = np.array(dyn.origins(q, xp_m[k]))[:, hat_index]
        th = float(dyn.hat(q, np.zeros(n_q))[0])
        tilt.append(model.hat_forward_sign * th)
        tx.append(org[0]), ty.append(org[1])
    rows.update({"pelvis_tilt": np.array(tilt), "pelvis_tx": np.array(tx), "pelvis_ty": np.array(ty)})
    names = ["pelvis_tilt", "pelvis_tx", "pelvis_ty"] + [k for k in rows if not k.startswith("pelvis")]
    return names, np.vstack([rows[n] for n in names])


def opensim_speeds(sol, step: float = 1e-6) -> np.ndarray:
    """The time derivatives (rad/s, m/s) of ``opensim_coordinates(sol, sol.states)``, row for row: the coordinates'
    central difference along the motion's own direction (q, xp) + h (qd, vp), ``step`` h in s, for every mapping,
    the sagittal pelvis read from the HAT frame included. Second order, so round-off (~1e-10) is its error at
    1e-6 s; a 3D tree rooted at a foot solves its pelvis pose by Newton to 1e-12, so there up to ~5e-7."""
    n_q = sol.ocp.model.n_q
    xp_m, vp_m_s = sol.ocp.platform[0], sol.ocp.platform[1]
    ahead, behind = np.array(sol.states, float), np.array(sol.states, float)
    ahead[:n_q] += step * sol.states[n_q:2 * n_q]
    behind[:n_q] -= step * sol.states[n_q:2 * n_q]
    _, plus = opensim_coordinates(sol, ahead, xp_m + step * vp_m_s)
    _, minus = opensim_coordinates(sol, behind, xp_m - step * vp_m_s)
    return (plus - minus) / (2 * step)


_JOINT_OF = {"pelvis": "ground_pelvis", "hip_": "hip", "knee_angle": "knee", "ankle_angle": "ankle",
             "subtalar_angle": "subtalar", "mtp_angle": "mtp"}


def joint_of(coord: str) -> str:
    for prefix, joint in _JOINT_OF.items():
        if coord.startswith(prefix):
            return joint if joint == "ground_pelvis" else f"{joint}_{coord[-1]}"
    return coord
