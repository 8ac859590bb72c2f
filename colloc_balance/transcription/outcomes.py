"""The figures every solved case reports (formulation section 9), read off a transcribed trajectory:
peaks of the CoM (cm), the trunk and every joint (deg), and for 3D models the per-leg peaks and the
feet's centres of pressure."""
from __future__ import annotations

import numpy as np

#: The peaks every case reports, in the order every table gives them (``peaks_of``'s keys): CoM (cm), the trunk and
#: the joints (deg), the ankle both ways.
PEAK_KEYS = ("com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg",
             "ankle_plantarflexion_deg")


def peaks(sol) -> dict:
    """Largest excursions from the initial posture over the window (all >= 0)."""
    return peaks_of(sol.ocp.model.coordinates, sol.q, sol.signals["x_cm"], sol.signals["theta_rad"])


def sides_of(coordinates, name: str) -> list[int]:
    """Rows of a sagittal joint angle: ``name`` itself (sagittal model) or ``name_r`` and ``name_l`` (3D)."""
    idx = {c: i for i, c in enumerate(coordinates)}
    if name in idx:
        return [idx[name]]
    return [idx[f"{name}_{s}"] for s in ("r", "l") if f"{name}_{s}" in idx]


def peaks_of(coordinates: list[str], q: np.ndarray, x_cm: np.ndarray, theta_rad: np.ndarray) -> dict:
    """formulation section 9 peaks of joint angles ``q`` (rad, n_q x n), CoM ``x_cm`` (cm) and HAT angle (rad);
    3D models: the larger of the two legs."""
    dq = np.degrees(q - q[:, [0]])
    th = np.degrees(theta_rad - theta_rad[0])
    ankle = dq[sides_of(coordinates, "ankle_dorsiflexion")]
    return {
        "com_cm": float(np.max(np.abs(x_cm))),
        "trunk_deg": float(np.max(np.abs(th))),
        "hip_flexion_deg": float(np.max(np.abs(dq[sides_of(coordinates, "hip_flexion")]))),
        "knee_flexion_deg": float(np.max(np.abs(dq[sides_of(coordinates, "knee_flexion")]))),
        "ankle_dorsiflexion_deg": float(max(0.0, np.max(ankle))),
        "ankle_plantarflexion_deg": float(max(0.0, -np.min(ankle))),
    }


def peaks_3d(sol) -> dict:
    """3D models: per-leg peaks of every leg coordinate's excursion (deg), the HAT's forward lean and
    roll, the CoM's lateral excursion (cm) and the largest feet-constraint residual."""
    model = sol.ocp.model
    dq = np.degrees(sol.q - sol.q[:, [0]])
    out = {f"{c}_deg": float(np.max(np.abs(dq[i]))) for i, (c, j) in enumerate(zip(model.coordinates, model.joints))
           if j.type == "revolute"}
    for k in ("hat_pitch_rad", "hat_roll_rad"):
        v = np.asarray(sol.extra[k])
        out[k.replace("_rad", "_deg")] = float(np.degrees(np.max(np.abs(v - v[0]))))
    lat = np.asarray(sol.extra["com_lateral_m"])
    out["com_lateral_cm"] = float(100 * np.max(np.abs(lat - lat[0])))
    out["constraint_residual_max"] = float(np.max(sol.extra["constraint_residual"]))
    return out


#: A foot carrying less than this share of body weight is "unloaded": its CoP is not defined there.
UNLOADED_SHARE = 0.01


def feet_3d(sol) -> dict:
    """Per foot: CoP range along (u) and across (v) the sole (m) against its rectangle, over the points
    where the foot carries at least 1 % of body weight (the CoP of an unloaded foot is undefined), the
    number of unloaded points, Fy range (N)."""
    out = {}
    weight = sol.ocp.model.body_weight_N
    for f, plane in zip(sol.ocp.model.feet, sol.ocp.dyn.sole_planes):
        u, v, fy = (np.asarray(sol.extra[f"{f.body}_{k}"]) for k in ("cop_u_m", "cop_v_m", "fy_N"))
        loaded = fy >= UNLOADED_SHARE * weight
        u, v = (u[loaded], v[loaded]) if loaded.any() else (np.full(1, np.nan), np.full(1, np.nan))
        out[f.body] = {"cop_u_min_m": float(u.min()), "cop_u_max_m": float(u.max()), "heel_m": plane.heel_m,
                       "toe_m": plane.toe_m, "cop_v_min_m": float(v.min()), "cop_v_max_m": float(v.max()),
                       "sole_v_min_m": plane.v_min_m, "sole_v_max_m": plane.v_max_m,
                       "fy_min_N": float(fy.min()), "fy_max_N": float(fy.max()),
                       "unloaded_points": int((~loaded).sum())}
    return out
