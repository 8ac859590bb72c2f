"""The three forward checks of an optimum and the formulation section 8 verdicts.

1. stabilised replay (``stabilised``): the forward verdict; for a delayed-feedback optimum the replay of
   the policy itself (``policy``) instead;
2. open-loop replay (``simulate.forward_simulate``): reported, never the verdict (the body is
   open-loop unstable, so any replay error grows like e^(growth rate x time));
3. per-interval check (``simulate.interval_check``): each mesh interval integrated alone.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from colloc_balance.verify.simulate import ForwardResult, forward_simulate, interval_check
from colloc_balance.verify.stabilised import StabilisedResult, stabilised_replay

#: The stabilised replay may end faster than the collocation bound by this much (deg/s): the NLP
#: holds the optimum exactly at its bound, the replay only near it (formulation section 8).
FORWARD_SPEED_SLACK_DEG_S = 1.0
#: Collocation end speeds are checked against the bound with Ipopt's bound relaxation (1e-8
#: relative) and more to spare.
COLLOCATION_SPEED_SLACK_DEG_S = 1e-4
#: The open-loop replay "leaves the optimum" when a joint angle is this far from it (deg).
LEAVE_GAP_DEG = 1.0
#: The open-loop replay stops once a joint angle is this far from the optimum (deg): it has diverged, and
#: integrating the fall is what the replay cost most (the stiff collapse); the reported leave time does not move
#: (benchmarks/notes/constants.md).
OPEN_LOOP_STOP_GAP_DEG = 10.0


@dataclass
class Checks:
    stabilised: StabilisedResult
    open_loop: ForwardResult
    interval_errors_deg: np.ndarray
    wall_time_s: dict
    #: a feedback optimum's intervals integrated alone under the law itself (``policy.law_interval_check``)
    law_interval_errors_deg: np.ndarray | None = None


def require_whole_model(sol, caller: str) -> None:
    """ValueError, naming the reading to use, for a solution of the model's symmetric half (``ocp.half``)."""
    if getattr(sol.ocp, "half", None) is not None:
        raise ValueError(f"{caller}: this solution is of the model's symmetric half; read it on the whole model "
                         "first (colloc_balance.solver.whole_model.on_whole_model), as solve() returns it")


def run_checks(sol) -> Checks:
    """All three forward checks of ``sol`` (BLAS on one thread: small matrices): a solution of the whole model (a
    symmetric half's is checked on the whole model, read there by ``solver.whole_model.on_whole_model``)."""
    require_whole_model(sol, "run_checks")
    times = {}
    with threadpool_limits(1):
        t = time.perf_counter()
        if sol.ocp.feedback is not None:  # the policy itself is the forward verdict: no controller added
            from colloc_balance.verify.policy import policy_replay

            stab = policy_replay(sol)
        else:
            stab = stabilised_replay(sol)
        times["stabilised_replay"] = time.perf_counter() - t
        t = time.perf_counter()
        open_loop = forward_simulate(sol, stop_gap_deg=OPEN_LOOP_STOP_GAP_DEG)
        times["open_loop_replay"] = time.perf_counter() - t
        t = time.perf_counter()
        intervals = interval_check(sol)
        times["per_interval_check"] = time.perf_counter() - t
        law_intervals = None
        if sol.ocp.feedback is not None:
            from colloc_balance.verify.policy import law_interval_check

            t = time.perf_counter()
            law_intervals = law_interval_check(sol)
            times["per_interval_check_under_the_law"] = time.perf_counter() - t
    return Checks(stab, open_loop, intervals, times, law_intervals)


def _limits(criteria: dict, speed_slack_deg_s: float) -> dict:
    return {"com_cm": criteria["com_cm"], "com_vel_cm_s": criteria["com_vel_cm_s"], "trunk_deg": criteria["trunk_deg"],
            "max_joint_speed_deg_s": criteria["joint_speed_deg_s"] + speed_slack_deg_s}


def verdict(figures: dict, limits: dict) -> dict:
    """``figures`` (name -> value) judged by |value| <= limit for every name in ``limits``.

    Adds ``accepted``, ``failed`` (names over their limit, worst first) and ``decided_by``: the
    failing figure that is furthest over its limit, or, when accepted, the one closest to it."""
    ratio = {}
    for k, lim in limits.items():
        v = figures.get(k)
        ratio[k] = abs(v) / lim if v is not None and math.isfinite(v) else math.inf
    worst = sorted(ratio, key=lambda k: -ratio[k])
    failed = [k for k in worst if ratio[k] > 1.0]
    return {**figures, "accepted": not failed, "failed": failed,
            "decided_by": {"figure": worst[0], "value": figures.get(worst[0]), "limit": limits[worst[0]]}}


def end_figures(x_cm: float, xdot_cm_s: float, theta_rad: float, joint_speeds_rad_s: np.ndarray) -> dict:
    """The end-of-window figures of formulation section 8 (cm, cm/s, deg, deg/s)."""
    speeds = np.degrees(np.abs(np.asarray(joint_speeds_rad_s, float)))
    return {"com_cm": float(x_cm), "com_vel_cm_s": float(xdot_cm_s), "trunk_deg": float(np.degrees(theta_rad)),
            "max_joint_speed_deg_s": float(np.max(speeds)) if np.all(np.isfinite(speeds)) else math.nan}


def collocation_verdict(sol) -> dict:
    """formulation section 8 on the collocation trajectory's last point."""
    s = sol.signals
    figs = end_figures(s["x_cm"][-1], s["xdot_cm_s"][-1], s["theta_rad"][-1], sol.qd[:, -1])
    return verdict(figs, _limits(sol.problem.acceptance, COLLOCATION_SPEED_SLACK_DEG_S))


def first_time_past(times_s: np.ndarray, gap_deg: np.ndarray, level_deg: float) -> float | None:
    """The first time (s) a replay's joint gap exceeds ``level_deg``; a NaN (a diverged replay) counts as past;
    None when it never does."""
    idx = np.flatnonzero(~(np.asarray(gap_deg) <= level_deg))
    return float(times_s[idx[0]]) if len(idx) else None


def gap_growth(times_s: np.ndarray, gap_deg: np.ndarray, low_deg: float = 0.1, high_deg: float = LEAVE_GAP_DEG) -> dict:
    """When a replay leaves the collocation trajectory: the first times its largest joint gap passes ``low_deg``
    and ``high_deg`` (s; None when it never does) and the gap's mean growth rate between them,
    ln(high / low) / (t_high - t_low) (1/s; None unless both are passed): a closed loop unstable along its
    trajectory shows as a rate well above the mesh's own error growth."""
    t_low, t_high = first_time_past(times_s, gap_deg, low_deg), first_time_past(times_s, gap_deg, high_deg)
    rate = None if t_low is None or t_high is None or t_high <= t_low else \
        float(np.log(high_deg / low_deg) / (t_high - t_low))
    return {f"past_{low_deg:g}_deg_s": t_low, f"past_{high_deg:g}_deg_s": t_high, "growth_rate_1_s": rate}


def forward_verdict(sol, stab: StabilisedResult) -> dict:
    """formulation section 8 on the stabilised replay: end state, largest joint gap, largest correction."""
    sig = stab.signals
    figs = end_figures(sig["x_cm"][-1], sig["xdot_cm_s"][-1], sig["theta_rad"][-1], stab.states[sol.rows.qd, -1])
    figs["max_joint_gap_deg"] = stab.max_joint_gap_deg
    figs["max_feedback_correction"] = stab.max_correction
    crit = sol.problem.acceptance
    limits = {**_limits(crit, FORWARD_SPEED_SLACK_DEG_S), "max_joint_gap_deg": crit["max_joint_gap_deg"],
              "max_feedback_correction": crit["max_feedback_correction"]}
    out = verdict(figs, limits)
    if not stab.tracking.success:
        out.update(accepted=False, failed=["integration"] + out["failed"])
    out.update({
        "replay": "policy" if sol.ocp.feedback is not None else "stabilised",
        "completed": bool(stab.tracking.success), "message": stab.tracking.message,
        "max_feedback_correction_time_s": stab.max_correction_time_s,
        "max_feedback_correction_muscle": stab.max_correction_muscle,
        "median_feedback_correction": float(np.median(np.max(np.abs(stab.tracking.correction_accepted), axis=0))),
        "feedback_correction_by_muscle": {m: {"max": stab.max_correction_by_muscle[m],
                                              "rms": stab.rms_correction_by_muscle[m]}
                                          for m in stab.max_correction_by_muscle},
        "max_gain": float(np.max(np.abs(stab.gains.k))),
        **({"gap_growth": gap_growth(stab.times, stab.policy.gap_deg)} if stab.policy is not None else {}),
        "integrator": {"method": "Radau", "accepted_steps": int(len(stab.tracking.t_accepted) - 1),
                       "rhs_calls": stab.tracking.n_rhs},
    })
    return out


def open_loop_report(sol, open_loop: ForwardResult, stab: StabilisedResult) -> dict:
    """formulation section 8 part 2: when the pure replay leaves the optimum, and how fast it can."""
    return {"leaves_optimum_at_s": first_time_past(open_loop.times, open_loop.gap_deg, LEAVE_GAP_DEG),
            "growth_rate_1_s": stab.growth_rate_1_s,
            "mean_growth_rate_1_s": stab.mean_growth_rate_1_s,
            "max_joint_gap_deg": open_loop.max_joint_gap_deg,
            "completed": bool(open_loop.success), "message": open_loop.message}


def feet_report(sol) -> dict:
    """Feet in place (formulation section 8): vertical reaction against body weight, friction ratio."""
    model = sol.ocp.model
    fx, fy = np.asarray(sol.extra["reaction_x_N"]), np.asarray(sol.extra["reaction_y_N"])
    weight = model.body_weight_N
    ratio = np.abs(fx) / np.where(fy > 0, fy, np.nan)
    return {"fy_min_N": float(np.min(fy)), "fy_max_N": float(np.max(fy)), "body_weight_N": float(weight),
            "max_vertical_deviation_N": float(np.max(np.abs(fy - weight))),
            "max_friction_ratio": float(np.nanmax(ratio)) if np.any(np.isfinite(ratio)) else math.inf}
