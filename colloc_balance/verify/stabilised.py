"""formulation section 8, part 1: the stabilised replay of an optimum, the forward verdict.

The explicit dynamics are replayed from the optimum's initial state with the optimised
excitations plus a small time-varying linear feedback to the collocation trajectory,

    e(t) = clip(e*(t) + K(t) (y*(t) - y(t)), activation bounds),    K = 0 during the neural delay,

where y*(t) is the transcription's own interpolant of the collocation states, e*(t) the
excitations as the transcription represents them, and K(t) the finite-horizon LQR gain of the
dynamics linearised at the collocation points after the delay (a discrete Riccati recursion on
the mesh, exact zero-order-hold discretisation of the stiff muscle states; ``lqr``), linear in
time between them. Linearising at the points, not on the interpolant between them, matters: the
interpolated tendon force can dip below zero between points, where the explicit contraction
dynamics have spurious eigenvalues of 1e8 /s.

Weights (Bryson's rule with the acceptance limits themselves): a joint-angle error of
``acceptance.max_joint_gap_deg`` costs as much as a correction of ``acceptance.max_feedback_correction``
on one excitation, a joint-speed error of ten times that angle per second (the 100 ms time scale
of the response) the same; activations and tendon forces are not weighted (they follow the
excitations). Such a controller spends no more correction than the acceptance allows for the
errors the acceptance allows, so its gains stay small (0.05 / 1 deg ~ 3 per rad for one muscle
alone; 8-53 per rad measured on the 23 cases, where few muscles share the work): it cannot make a
wrong optimum look right, only keep an unstable body near a right one. The terminal
weight is the stage weight held for ``TERMINAL_HOLD_S`` (the cost-to-go of an error that persists
for one more delay), so the gains do not vanish before the window ends.

The correction |K (y* - y)| needed measures how far the collocation trajectory is from a true
solution of the continuous dynamics: ~0 for an exact one, growing with the transcription error.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from threadpoolctl import threadpool_limits

from colloc_balance.verify.simulate import (DIVERGED_RAD, excitation_function, explicit_numeric_ab, forward_signals,
                                            platform_at)
from colloc_balance.verify.lqr import growth_rates
from colloc_balance.verify.tracking import Gains, TrackingResult, discretise_along, lqr_gains, replay, time_weighted_rms

#: Radau tolerances of the replay: its figures do not move with them while its time does, so the loosest measured
#: is used (benchmarks/notes/constants.md).
RTOL, ATOL = 1e-5, 1e-7
#: Excitations with less room than this to either bound are left out of the LQR design
#: (``two_sided_excitations``): the corrections measured on the 23 cases are ~1e-3 (median) to
#: ~0.02 (largest), so all but the largest pass such a muscle unclipped.
TWO_SIDED_MARGIN = 0.01
#: Terminal weight = stage weight x this (s).
TERMINAL_HOLD_S = 0.1
#: A joint-speed error of (angle limit) / this (s) weighs as much as the angle limit.
SPEED_TIME_SCALE_S = 0.1


@dataclass
class StabilisedResult:
    tracking: TrackingResult
    gains: Gains
    times: np.ndarray            # s, collocation points
    states: np.ndarray           # n_x x n_pts: the replay at the collocation points
    correction: np.ndarray       # n_m x n_pts: K (y* - y) at the collocation points
    signals: dict                # x_cm, xdot_cm_s, theta_rad of the replay at the collocation points
    max_joint_gap_deg: float     # over accepted points and collocation points
    max_correction: float        # over accepted points and excitations
    max_correction_time_s: float
    max_correction_muscle: str
    max_correction_by_muscle: dict
    rms_correction_by_muscle: dict
    growth_rate_1_s: float       # largest real eigenvalue of A(t) after the delay
    mean_growth_rate_1_s: float  # ln(sigma_max of the open-loop transition matrix) / span
    wall_time_s: float
    #: a feedback law's own replay (``policy.PolicyReplay``) when this result stands for it; None otherwise
    policy: object = None


def state_derivatives(sol) -> np.ndarray:
    """dy/dt at the collocation points (n_x x n_pts) as the transcription holds it: qd and a from
    the states, qdd and dft_n from the controls, da/dt from the activation dynamics."""
    ocp = sol.ocp
    qd = sol.qd
    u = sol.controls
    qdd = u[ocp.control_rows.qdd]
    a = sol.activations
    adot = np.array(ocp.dyn.activation_rate.map(sol.states.shape[1])(sol.excitations, a))
    parts = [qd, qdd, adot] + ([u[ocp.control_rows.dft]] if ocp.elastic else [])
    return np.vstack(parts)


def reference_interpolant(sol):
    """y*(t): the transcription's own interpolant of the collocation states."""
    ocp = sol.ocp
    return ocp.scheme.state_interpolant(ocp.nodes, sol.states, state_derivatives(sol))


def linearise_at_points(sol, ab, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A (k x n x n) and B (k x n x m) of the explicit dynamics at the given collocation points."""
    pairs = [ab(sol.states[:, j], sol.excitations[:, j], sol.ocp.platform[:, j]) for j in columns]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def two_sided_excitations(e: np.ndarray, bounds: tuple[float, float], margin: float = TWO_SIDED_MARGIN) -> np.ndarray:
    """Mask (n_m x k) of the excitations that a correction of up to ``margin`` can move both ways
    without meeting a bound. The others (muscles the optimum keeps off, at the lower bound) leave
    the LQR design: it would count on pushing them below the bound, which the clip forbids, and a
    controller that counts on authority it lacks loses the unstable body (measured on set1_com at
    50 intervals: a 3.8 deg gap and a 0.12 correction with them, 0.04 deg and 0.009 without the clip).
    The margin must stay small: at 0.05 no muscle of set3_high_cond3 (high effort weight, all
    excitations below 0.06 from 0.6 to 1.2 s) qualified, the body went uncontrolled for 0.6 s and the
    replay fell (a 56 deg gap); at 0.01 or 0.003 that case needs a 0.023 correction for a 0.08 deg gap."""
    lo, hi = bounds
    return (e >= lo + margin) & (e <= hi - margin)


def weights(n_q: int, n_y: int, n_m: int, criteria: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, R, Q_final) of the tracking LQR (see the module docstring)."""
    angle = math.radians(criteria["max_joint_gap_deg"])
    q = np.zeros((n_y, n_y))
    q[np.arange(n_q), np.arange(n_q)] = 1.0 / angle ** 2
    q[np.arange(n_q, 2 * n_q), np.arange(n_q, 2 * n_q)] = (SPEED_TIME_SCALE_S / angle) ** 2
    r = np.eye(n_m) / criteria["max_feedback_correction"] ** 2
    return q, r, q * TERMINAL_HOLD_S


def stabilised_replay(sol, perturbation=None) -> StabilisedResult:
    """Replay ``sol`` under LQR feedback; see the module docstring. ``perturbation``: replay under another
    platform motion than the one optimised for (the gains and the reference stay the optimum's). BLAS runs
    on one thread: the matrices are small (~100 x 100), where a second thread costs more than it brings
    (3x on expm)."""
    with threadpool_limits(1):
        return _stabilised_replay(sol, perturbation)


def _stabilised_replay(sol, perturbation=None) -> StabilisedResult:
    start = time.perf_counter()
    ocp = sol.ocp
    problem = ocp.problem
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    f_num, ab_num = explicit_numeric_ab(ocp)
    plat = (perturbation or problem.perturbation).at

    def f(t, y, e):
        return f_num(y, e, plat(t))

    last: dict = {}

    def jac_ab(t, y, e):  # the integrator asks for A and then B at the same point
        key = (t, y.tobytes(), e.tobytes())
        if last.get("key") != key:
            a, b = ab_num(y, e, plat(t))
            last.update(key=key, a=a, b=b)
        return last["a"], last["b"]

    t_delay = problem.t_start_s + problem.delay.duration_s
    columns = np.where(ocp.times >= t_delay - 1e-12)[0]
    grid = ocp.times[columns]
    a, b = linearise_at_points(sol, ab_num, columns)
    b = b * two_sided_excitations(sol.excitations[:, columns], problem.bounds.activation).T[:, None, :]
    lin = discretise_along(grid, a, b)
    q, r, qf = weights(n_q, len(sol.states), n_m, problem.acceptance)
    gains = lqr_gains(lin, grid, q, r, qf)
    largest, mean_rate = growth_rates(lin.a, lin.ad, grid[-1] - grid[0])
    y_ref_fn = reference_interpolant(sol)

    def y_ref(t):
        return np.asarray(y_ref_fn(t))

    res = replay(f, lambda t, y, e: jac_ab(t, y, e)[0], lambda t, y, e: jac_ab(t, y, e)[1], y_ref,
                 excitation_function(sol), gains, sol.states[:, 0], ocp.nodes, problem.bounds.activation, ocp.times,
                 RTOL, ATOL, diverged=lambda y: bool(np.max(np.abs(y[:n_q])) > DIVERGED_RAD))
    gap_pts = np.abs(res.y_report[:n_q] - sol.states[:n_q])
    gap_acc = np.abs(res.y_accepted[:n_q] - y_ref(res.t_accepted)[:n_q])
    gap = float(np.degrees(max(np.nanmax(gap_pts), np.max(gap_acc))))
    abs_c = np.abs(res.correction_accepted)
    j, k = np.unravel_index(int(np.argmax(abs_c)), abs_c.shape)
    names = [m.name for m in ocp.model.muscles]
    rms = time_weighted_rms(res.t_accepted, res.correction_accepted)
    return StabilisedResult(
        res, gains, ocp.times.copy(), res.y_report, res.correction_report,
        forward_signals(ocp, res.y_report, None if perturbation is None else platform_at(perturbation, ocp.times)),
        gap, float(abs_c[j, k]),
        float(res.t_accepted[k]), names[j], dict(zip(names, np.max(abs_c, axis=1).tolist())),
        dict(zip(names, rms.tolist())), largest, mean_rate, time.perf_counter() - start)
