"""Our side of the OpenSim Moco comparison: the worker's inputs for a built OCP, and the re-scoring
of any state trajectory (ours or Moco's) by the formulation section 6 cost on 1 ms samples.

The OpenSim side (model, goals, solve) is ``moco_model``, run in the worker process.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from colloc_balance.problem import cost as cost_mod
from colloc_balance.reader import safe_load
from colloc_balance.transcription.bounds import DEFAULT_JOINT_BOUNDS_DEG, SPEED_BOUND_RAD_S, TENDON_FORCE_BOUNDS
from colloc_balance.transcription.outcomes import peaks_of
from colloc_balance.verify.simulate import ATOL, RTOL, explicit_dynamics, ode_closures

#: Platform-acceleration samples per second handed to OpenSim (linear interpolation between them).
ACCEL_SAMPLE_HZ = 10000


def platform_acceleration_samples(problem) -> tuple[np.ndarray, np.ndarray]:
    """(t s, a m/s^2) of the perturbation over the window, sampled at ACCEL_SAMPLE_HZ."""
    t = np.linspace(problem.t_start_s, problem.t_end_s,
                    int(round((problem.t_end_s - problem.t_start_s) * ACCEL_SAMPLE_HZ)) + 1)
    return t, problem.perturbation.evaluate(t)[2]


def initial_state(ocp) -> np.ndarray:
    """The quiet-standing state [q, qd, a, ft_n] the OCP starts from."""
    return np.asarray(ocp.w0[: ocp.layout.n_x]).ravel() * ocp.x_scale


def model_document(ocp) -> dict:
    """The parsed model file of the OCP (what the worker builds the OpenSim model from)."""
    if ocp.model.is_3d:
        raise ValueError(f"{ocp.problem.file}: key 'model': the Moco comparison covers the sagittal model; "
                         f"{Path(ocp.problem.model_file).name} is a 3D model")
    if ocp.problem.model_overrides:
        raise ValueError(f"{ocp.problem.file}: key 'model_overrides': the Moco comparison builds its model from "
                         "the model file as it is; remove model_overrides to compare")
    return safe_load(Path(ocp.problem.model_file).read_text())


def delay_phase(ocp) -> tuple[np.ndarray, np.ndarray]:
    """(t s, states) every 1 ms over the delay phase: quiet-standing excitations held, so the motion
    is fixed by the dynamics (no decision variable); integrated with Radau like the forward check."""
    problem = ocp.problem
    t0, t_delay = problem.t_start_s, problem.t_start_s + problem.delay.duration_s
    e0 = ocp.standing.excitation
    rhs, jacobian, _ = ode_closures(ocp, lambda t: e0)
    grid = np.linspace(t0, t_delay, int(round((t_delay - t0) / cost_mod.SAMPLE_PERIOD_S)) + 1)
    res = solve_ivp(rhs, (t0, t_delay), initial_state(ocp), method="Radau", jac=jacobian, rtol=RTOL, atol=ATOL,
                    t_eval=grid)
    if not res.success:
        raise RuntimeError(f"delay phase simulation failed: {res.message}")
    return grid, res.y


def worker_inputs(ocp, max_iterations: int = 3000, hessian: str = "limited-memory", threads: int = 2,
                  cop_side: str = "toe", same_mesh: bool = True, start_state=None) -> dict:
    """Everything ``moco_model.solve_study`` needs to pose our problem in Moco. The Moco window
    starts after the delay, from ``start_state`` (default: ``delay_phase(ocp)``'s end), on our mesh
    nodes after the delay; during the delay nothing is free (excitations held at quiet standing)."""
    problem, model = ocp.problem, ocp.model
    if problem.delay.excitation != "quiet_standing":
        raise ValueError(f"{problem.file}: the Moco comparison needs delay.excitation: quiet_standing "
                         f"(found {problem.delay.excitation!r})")
    if problem.excitation.parameterisation != "mesh":
        raise ValueError(f"{problem.file}: the Moco comparison needs excitation.parameterisation: mesh")
    y_start = delay_phase(ocp)[1][:, -1] if start_state is None else np.asarray(start_state, float)
    accel_t, accel_v = platform_acceleration_samples(problem)
    joints = []
    for c in model.coordinates:
        lo, hi = problem.bounds.joints_rad.get(c, tuple(math.radians(v) for v in DEFAULT_JOINT_BOUNDS_DEG[c]))
        joints.append([lo, hi])
    tw0, tw1 = problem.terminal_window_s
    t1 = problem.t_end_s
    t0 = problem.t_start_s + problem.delay.duration_s
    nodes = ocp.nodes[ocp.nodes >= t0 - 1e-12]
    return {
        "doc": model_document(ocp), "com0_x_m": ocp.com0_x_m, "accel_t": accel_t, "accel_v": accel_v,
        "t_window_s": [t0, t1], "y0": y_start, "e0": ocp.standing.excitation,
        "activation_bounds": list(problem.bounds.activation), "joint_bounds_rad": joints,
        "speed_bound_rad_s": SPEED_BOUND_RAD_S, "tendon_force_bounds": list(TENDON_FORCE_BOUNDS),
        "end_speed_bound_rad_s": math.radians(problem.acceptance["joint_speed_deg_s"]),
        "weights": {**problem.weights, **problem.terminal_weights, "s_mu": problem.effort_scale},
        "terminal_samples": (tw1 - tw0) / cost_mod.SAMPLE_PERIOD_S,
        "intervals": len(nodes) - 1,
        "mesh": ((nodes - t0) / (t1 - t0)).tolist() if same_mesh else None,
        "max_iterations": max_iterations, "hessian": hessian, "threads": threads, "cop_side": cop_side,
    }


def resample_states(times: np.ndarray, states: np.ndarray, dt_s: float = cost_mod.SAMPLE_PERIOD_S,
                    t_end_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States on a uniform grid by a cubic spline through the given points (duplicates dropped)."""
    times = np.asarray(times, float)
    keep = np.concatenate([[True], np.diff(times) > 1e-12])
    t_end = times[-1] if t_end_s is None else t_end_s
    grid = np.linspace(times[0], t_end, int(round((t_end - times[0]) / dt_s)) + 1)
    return grid, CubicSpline(times[keep], states[:, keep], axis=1)(grid)


def trajectory_signals(ocp, t: np.ndarray, y: np.ndarray, f=None) -> dict:
    """The cost's signals (cost.SIGNALS) and the CoP (m) of states ``y`` at times ``t``; qdd from the
    explicit skeletal dynamics (it does not depend on the excitation)."""
    f = f or explicit_dynamics(ocp)[0]
    dyn, n_m = ocp.dyn, ocp.model.n_muscles
    xp, vp, ap = ocp.problem.perturbation.evaluate(t)
    e_any = np.zeros(n_m)
    plat = np.vstack([xp, vp, ap])
    yd = np.array(f.map(len(t))(y, np.tile(e_any[:, None], (1, len(t))), plat))
    r = ocp.rows
    q, qd, qdd = y[r.q], y[r.qd], yd[r.qd]
    c, cv, cacc = (np.array(v) for v in dyn.com.map(len(t))(q, qd, qdd, xp, vp, ap))
    th, om = (np.array(v).ravel() for v in dyn.hat.map(len(t))(q, qd))
    cop = np.array(dyn.reaction.map(len(t))(q, qd, qdd, xp, vp, ap)[2]).ravel()
    return {"x_cm": 100 * (c[0] - xp - ocp.com0_x_m), "xdot_cm_s": 100 * (cv[0] - vp),
            "xddot_cm_s2": 100 * (cacc[0] - ap), "theta_rad": th, "omega_rad_s": om,
            "effort_sum": cost_mod.effort_sum(y[r.a], ocp.problem.effort_measure, ocp.effort_w),
            "cop_x_m": cop}


def rescore(ocp, times: np.ndarray, states: np.ndarray, f=None) -> tuple[dict, dict]:
    """(cost terms, signals) of a state trajectory re-sampled every 1 ms (trapezoidal sums), so ours
    and Moco's are scored by one rule."""
    t, y = resample_states(times, states, t_end_s=ocp.problem.t_end_s)
    sig = trajectory_signals(ocp, t, y, f)
    dt = cost_mod.SAMPLE_PERIOD_S
    quad_window_s = np.full(len(t), dt)
    quad_window_s[[0, -1]] = dt / 2
    tw0, tw1 = ocp.problem.terminal_window_s
    inside = (t >= tw0 - 1e-12) & (t <= tw1 + 1e-12)
    quad_terminal_s = np.where(inside, dt, 0.0)
    quad_terminal_s[np.argmax(inside)] = dt / 2
    quad_terminal_s[-1] = dt / 2
    terms = cost_mod.cost_terms(sig, quad_window_s, quad_terminal_s, ocp.parameters())
    return terms, {**sig, "t": t, "q": y[:ocp.model.n_q]}


def trajectory_peaks(ocp, sig: dict) -> dict:
    """formulation section 9 peaks of a re-sampled trajectory (``rescore``'s signals)."""
    return peaks_of(ocp.model.coordinates, sig["q"], sig["x_cm"], sig["theta_rad"])
