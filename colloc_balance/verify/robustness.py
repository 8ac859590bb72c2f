"""Robustness: an optimum replayed on platform profiles it was not optimised for.

A feedback optimum is replayed through its own law (``policy``); an open-loop optimum, for contrast,
both as it is (its excitations in time, ``simulate.forward_simulate``) and stabilised (the same LQR
tracking of its own trajectory as the forward verdict, ``stabilised``). The profiles are the
optimised one with its peak acceleration, and separately its peak velocity, scaled by 1 -/+
``variation`` (ramp-and-hold perturbations; the displacement is kept). Each replay reports whether it
completed and stayed standing (the formulation section 8 end criteria on its last point), its end
figures, its peaks (formulation section 9, over the collocation points) and its margin of stability. Any
other profiles a user names (``profiles``: a ramp-and-hold with other peaks, a measured trace) are replayed the
same way.

The margin of stability (Hof, Gazendam and Sinke, J Biomech 2005) is the distance from the extrapolated
CoM, x + v / omega0 with omega0 = sqrt(g / l) (x, v: the CoM's position and velocity relative to the
platform along its axis of motion; l: the CoM's height above the sole at the start), to the nearer edge of
the base of support (``dynamics.contact.support_interval_m``). Outside it (a negative margin) an inverted
pendulum whose centre of pressure stays on the feet cannot come back to rest over them. Each replay's
``outcome`` is ``stands`` (it meets the end criteria), ``falls`` (it does not, and its integration stopped
early or its extrapolated CoM left the base of support) or ``does_not_settle`` (neither: it stays over the
feet but is not at rest at the end). The model can also use its hips, so a replay that left the base of
support and then met the end criteria is reported as standing, with the time it left.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from colloc_balance.dynamics.contact import sole_height_m, support_interval_m
from colloc_balance.problem import perturbation as pert
from colloc_balance.transcription.outcomes import peaks_of

REPLAYS = {"policy": "the feedback law itself", "open_loop": "the optimised excitations in time",
           "stabilised": "the optimised excitations with LQR tracking of the optimum's trajectory"}


def variant_profiles(perturbation, variation: float = 0.2) -> list[tuple[str, object]]:
    """(label, perturbation) for peak acceleration and peak velocity each scaled by 1 -/+ ``variation``; a
    profile that cannot reach its displacement is left out (it is reported by the caller as skipped)."""
    if not isinstance(perturbation, pert.RampHold):
        raise ValueError("robustness profiles are built from a ramp_hold perturbation (a measured trace has no "
                         "peak acceleration or velocity to vary)")
    out = []
    pct = round(100 * variation)
    for key, field_name in (("acceleration", "peak_acceleration_m_s2"), ("velocity", "peak_velocity_m_s")):
        for sign in (-1, 1):
            label = f"{key} {'+' if sign > 0 else '-'}{pct} %"
            try:
                p = replace(perturbation, **{field_name: getattr(perturbation, field_name) * (1 + sign * variation)})
                p.at(0.0)
            except pert.PerturbationError as exc:
                out.append((label, exc))
                continue
            out.append((label, p))
    return out


def margin_of_stability(sol, times: np.ndarray, states: np.ndarray, signals: dict) -> dict:
    """The extrapolated CoM's margin to the base of support along a replay (module docstring).

    Returns ``margin_cm`` (per point, nan after a failure), the smallest margin (cm) and its time (s), the
    first time the extrapolated CoM is outside the base of support (s, None if never), the support interval
    (cm, relative to the platform origin), the pendulum length l (m) and omega0 (1/s)."""
    ocp = sol.ocp
    model, dyn, n_q = ocp.model, ocp.dyn, ocp.model.n_q
    rear, front = support_interval_m(model, dyn.sole_planes)
    z = np.zeros(n_q)
    com = np.array(dyn.com(sol.states[:n_q, 0], z, z, float(ocp.platform[0, 0]), 0.0, 0.0)[0]).ravel()
    length = float(com[1] - sole_height_m(model, dyn.sole_planes))
    omega0 = float(np.sqrt(abs(model.gravity_m_s2[1]) / length))
    x = ocp.com0_x_m + np.asarray(signals["x_cm"], float) / 100.0
    xcom = x + np.asarray(signals["xdot_cm_s"], float) / 100.0 / omega0
    margin = np.minimum(front - xcom, xcom - rear)
    finite = np.isfinite(margin)
    times = np.asarray(times, float)
    out = {"support_cm": [100 * rear, 100 * front], "pendulum_length_m": length, "omega0_1_s": omega0,
           "margin_cm": 100 * margin, "min_margin_cm": None, "min_margin_time_s": None, "left_support_s": None}
    if np.any(finite):
        i = int(np.nanargmin(np.where(finite, margin, np.nan)))
        out["min_margin_cm"], out["min_margin_time_s"] = float(100 * margin[i]), float(times[i])
        outside = np.flatnonzero(finite & (margin < 0))
        out["left_support_s"] = float(times[outside[0]]) if outside.size else None
    return out


def outcome_of(standing: bool, completed: bool, left_support_s: float | None) -> str:
    """``stands``, ``falls`` or ``does_not_settle`` (module docstring)."""
    if standing:
        return "stands"
    return "falls" if (not completed or left_support_s is not None) else "does_not_settle"


def _outcome(sol, kind: str, label: str, perturbation, run) -> dict:
    from colloc_balance.verify.checks import _limits, end_figures, verdict

    ocp, n_q = sol.ocp, sol.ocp.model.n_q
    sig, states = run.signals, run.states
    completed = bool(run.tracking.success if hasattr(run, "tracking") else run.success)
    finite = np.isfinite(states[0])
    if not np.any(finite):
        return {"replay": kind, "profile": label, "completed": False, "standing": False, "outcome": "falls"}
    last = int(np.flatnonzero(finite)[-1])
    figs = end_figures(sig["x_cm"][last], sig["xdot_cm_s"][last], sig["theta_rad"][last],
                       states[n_q:2 * n_q, last])
    v = verdict(figs, _limits(sol.problem.acceptance, 1.0))
    keep = finite
    pk = peaks_of(ocp.model.coordinates, states[:n_q, keep], sig["x_cm"][keep], sig["theta_rad"][keep])
    completed = completed and last == len(finite) - 1
    standing = bool(completed and v["accepted"])
    mos = margin_of_stability(sol, run.times, states, sig)
    return {"replay": kind, "profile": label, "completed": completed, "standing": standing,
            "outcome": outcome_of(standing, completed, mos["left_support_s"]), "failed": v["failed"],
            "stopped_s": None if completed else float(run.times[last]),
            "margin_of_stability": {k: mos[k] for k in ("min_margin_cm", "min_margin_time_s", "left_support_s",
                                                         "support_cm", "pendulum_length_m", "omega0_1_s")},
            "end": {k: figs[k] for k in ("com_cm", "com_vel_cm_s", "trunk_deg", "max_joint_speed_deg_s")},
            "peaks": pk, **profile_figures(perturbation)}


def profile_figures(perturbation) -> dict:
    """A ramp-and-hold's peak acceleration (g), peak velocity (cm/s) and displacement (cm); {} for another kind."""
    if not isinstance(perturbation, pert.RampHold):
        return {}
    return {"profile_peak_acceleration_g": float(perturbation.peak_acceleration_m_s2 / pert.G0),
            "profile_peak_velocity_cm_s": float(100 * perturbation.peak_velocity_m_s),
            "profile_displacement_cm": float(100 * perturbation.displacement_m)}


def profile_label(perturbation) -> str:
    """A short name of a profile for reports: "0.25 g, 30 cm/s" (and "8 cm" when the displacement is not the
    study's 10 cm), the trace's file name, or "still"."""
    if isinstance(perturbation, pert.RampHold):
        f = profile_figures(perturbation)
        out = f"{f['profile_peak_acceleration_g']:.3g} g, {f['profile_peak_velocity_cm_s']:.3g} cm/s"
        d = f["profile_displacement_cm"]
        return out + ("" if abs(d - 10.0) < 1e-9 else f", {d:.3g} cm")
    if isinstance(perturbation, pert.Trace):
        return f"trace {Path(perturbation.source).name}" if perturbation.source else "trace"
    return "still"


def robustness(sol, variation: float | None = 0.2, include_nominal: bool = True,
               profiles: list | None = None) -> list[dict]:
    """Every replay of ``sol`` (policy for a feedback optimum; open loop and stabilised otherwise) on every
    profile: the optimised one first when ``include_nominal``, its ``variant_profiles`` unless ``variation`` is
    None, then ``profiles`` (platform perturbations of the user's own, each labelled by ``profile_label``)."""
    from colloc_balance.verify.policy import policy_replay
    from colloc_balance.verify.simulate import forward_simulate
    from colloc_balance.verify.stabilised import stabilised_replay

    profiles = ([("optimised", sol.problem.perturbation)] if include_nominal else []) + \
        (variant_profiles(sol.problem.perturbation, variation) if variation is not None else []) + \
        [(profile_label(p), p) for p in profiles or []]
    kinds = ["policy"] if sol.ocp.feedback is not None else ["open_loop", "stabilised"]
    rows = []
    for label, p in profiles:
        for kind in kinds:
            if isinstance(p, Exception):
                rows.append({"replay": kind, "profile": label, "skipped": str(p)})
                continue
            if kind == "policy":
                run = policy_replay(sol, p)
            elif kind == "stabilised":
                run = stabilised_replay(sol, p)
            else:
                run = forward_simulate(sol, perturbation=p)
            rows.append(_outcome(sol, kind, label, p, run))
    return rows
