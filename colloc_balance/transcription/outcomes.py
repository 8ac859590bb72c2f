"""The figures every solved case reports (formulation section 9), read off a transcribed trajectory:
peaks of the CoM (cm), the trunk and every joint (deg), and for 3D models the per-leg peaks and the
feet's centres of pressure."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The peaks every case reports, in the order every table gives them (``peaks_of``'s keys): CoM (cm), the trunk and
#: the joints (deg), the ankle both ways.
PEAK_KEYS = ("com_cm", "trunk_deg", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg",
             "ankle_plantarflexion_deg")


def peaks(sol) -> dict:
    """Largest excursions from the initial posture over the window (all >= 0), read off the cubic Hermite
    interpolant of the collocation points (``peak_of``): the joint angles with their speeds, the CoM with its
    velocity, the HAT angle with its rate."""
    rates = {"q": sol.qd, "x_cm": sol.signals["xdot_cm_s"],
             "theta_rad": sol.signals["omega_rad_s"]}
    return peaks_of(sol.ocp.model.coordinates, sol.q, sol.signals["x_cm"], sol.signals["theta_rad"],
                    times=sol.times, rates=rates)


def sides_of(coordinates, name: str) -> list[int]:
    """Rows of a sagittal joint angle: ``name`` itself (sagittal model) or ``name_r`` and ``name_l`` (3D)."""
    idx = {c: i for i, c in enumerate(coordinates)}
    if name in idx:
        return [idx[name]]
    return [idx[f"{name}_{s}"] for s in ("r", "l") if f"{name}_{s}" in idx]


@dataclass(frozen=True)
class Peak:
    """The largest value of a cubic Hermite interpolant: where it is (interval ``k``, between samples k and
    k + 1) and the weights that make it from (y_k, dy_k, y_k+1, dy_k+1), so a derivative of the samples gives
    the peak's derivative (at an interior maximum the interpolant's slope is zero, so the peak's own time does
    not move it to first order). ``rival``: the largest value of the interpolant on intervals not adjacent to
    ``k`` (-inf when there are none)."""

    value: float
    k: int
    weights: tuple[float, float, float, float]
    rival: float

    def derivative(self, dy: np.ndarray, ddy: np.ndarray) -> float:
        """The peak's derivative from the samples' derivatives ``dy`` and their rates' ``ddy``."""
        k, c = self.k, self.weights
        return float(c[0] * dy[k] + c[1] * ddy[k] + c[2] * dy[k + 1] + c[3] * ddy[k + 1])


def _hermite_weights(s: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The cubic Hermite basis at s in [0, 1] on intervals of length h (s): columns for y0, dy0, y1, dy1."""
    return np.stack([2 * s**3 - 3 * s**2 + 1, h * (s**3 - 2 * s**2 + s), -2 * s**3 + 3 * s**2, h * (s**3 - s**2)],
                    axis=-1)


def peak_of(t: np.ndarray, y: np.ndarray, dy: np.ndarray) -> Peak:
    """The largest value of the cubic Hermite interpolant through samples ``y`` with rates ``dy`` at times
    ``t`` (s, increasing): on every interval the ends and the zeros of the interpolant's slope (a quadratic)."""
    t, y, dy = (np.asarray(a, float) for a in (t, y, dy))
    if len(t) < 2:
        return Peak(float(y[0]), 0, (1.0, 0.0, 0.0, 0.0), -np.inf) if len(t) else Peak(-np.inf, 0, (0,) * 4, -np.inf)
    h = np.diff(t)
    y0, y1, m0, m1 = y[:-1], y[1:], h * dy[:-1], h * dy[1:]
    a, b, c = 6 * y0 + 3 * m0 - 6 * y1 + 3 * m1, -6 * y0 - 4 * m0 + 6 * y1 - 2 * m1, m0
    disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = np.where(b != 0, -c / b, 0.0)
        r1 = np.where(np.abs(a) > 1e-14 * (np.abs(b) + np.abs(c) + 1e-300), (-b + disc) / (2 * a), lin)
        r2 = np.where(np.abs(a) > 1e-14 * (np.abs(b) + np.abs(c) + 1e-300), (-b - disc) / (2 * a), lin)
    cand = np.stack([np.zeros_like(h), np.ones_like(h), np.clip(np.nan_to_num(r1), 0, 1),
                     np.clip(np.nan_to_num(r2), 0, 1)], axis=1)
    basis = _hermite_weights(cand, h[:, None])
    vals = np.einsum("icj,ij->ic", basis, np.stack([y0, dy[:-1], y1, dy[1:]], axis=1))
    best = np.argmax(vals, axis=1)
    per_interval = vals[np.arange(len(h)), best]
    k = int(np.argmax(per_interval))
    far = np.abs(np.arange(len(h)) - k) > 1
    rival = float(per_interval[far].max()) if far.any() else -np.inf
    return Peak(float(per_interval[k]), k, tuple(float(v) for v in basis[k, best[k]]), rival)


def _largest_excursion(t, y, dy, sign: int = 0) -> float:
    """max |y| (``sign`` 0), max(0, max y) (+1) or max(0, -min y) (-1): of the interpolant when ``t`` and
    ``dy`` are given, else of the samples."""
    y = np.atleast_2d(y)
    if t is None:
        best = [np.max(np.abs(r)) if sign == 0 else np.max(sign * r) for r in y]
    else:
        dy = np.atleast_2d(dy)
        signs = (1, -1) if sign == 0 else (sign,)
        best = [peak_of(t, s * r, s * d).value for r, d in zip(y, dy) for s in signs]
    return float(max(0.0, max(best)))


def peaks_of(coordinates: list[str], q: np.ndarray, x_cm: np.ndarray, theta_rad: np.ndarray,
             times: np.ndarray | None = None, rates: dict | None = None) -> dict:
    """formulation section 9 peaks of joint angles ``q`` (rad, n_q x n), CoM ``x_cm`` (cm) and HAT angle (rad);
    3D models: the larger of the two legs. With ``times`` (s) and ``rates`` ({"q": rad/s, "x_cm": cm/s,
    "theta_rad": rad/s}, the same samples' time derivatives) the peaks are those of the cubic Hermite interpolant
    between the samples, not the largest sample: between collocation points 14 ms apart a sharp knee peak rises
    up to 0.1 deg above both of them."""
    deg = np.degrees(1.0)
    dq = deg * (q - q[:, [0]])
    th = deg * (np.asarray(theta_rad) - theta_rad[0])
    r = rates or {}
    rq = deg * np.asarray(r["q"]) if rates else None
    rx = r.get("x_cm")
    rth = deg * np.asarray(r["theta_rad"]) if rates else None
    hip, knee, ankle = (sides_of(coordinates, n) for n in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"))
    pick = (lambda rows: rq[rows]) if rates else (lambda rows: None)
    return {
        "com_cm": _largest_excursion(times, x_cm, rx),
        "trunk_deg": _largest_excursion(times, th, rth),
        "hip_flexion_deg": _largest_excursion(times, dq[hip], pick(hip)),
        "knee_flexion_deg": _largest_excursion(times, dq[knee], pick(knee)),
        "ankle_dorsiflexion_deg": _largest_excursion(times, dq[ankle], pick(ankle), +1),
        "ankle_plantarflexion_deg": _largest_excursion(times, dq[ankle], pick(ankle), -1),
    }


def peaks_3d(sol) -> dict:
    """3D models: per-leg peaks of every leg coordinate's excursion (deg, of the interpolant as ``peaks``), the
    HAT's forward lean and roll, the CoM's lateral excursion (cm) (these three the largest sample) and the largest
    feet-constraint residual."""
    model = sol.ocp.model
    dq = np.degrees(sol.q - sol.q[:, [0]])
    rq = np.degrees(sol.qd)
    out = {f"{c}_deg": _largest_excursion(sol.times, dq[i], rq[i])
           for i, (c, j) in enumerate(zip(model.coordinates, model.joints)) if j.type == "revolute"}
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
