"""The forward verdict of a delayed-feedback optimum: the policy itself replayed (formulation section 12).

No reference trajectory and no added controller: the explicit dynamics are integrated under the
optimised law, e(t) = law(y(t - tau)), reading the signals the replay itself sensed tau earlier. A
delay differential equation, integrated by the method of steps: the window is cut at t0 + j tau
(where the solution's derivatives may jump) and at the given breakpoints; on each piece, no longer
than tau, the delayed signals are already known, so the piece is an ordinary initial-value problem
(Radau IIA, stiff), and its sensed signals are then sampled on a fine grid and kept, per piece, as
a cubic spline (``SAMPLES_PER_PIECE``) for the pieces that follow. Before t0 the body stood still:
the history is the sensed value at the start.

The verdict is the open-loop one's: the same end criteria on the replay's last point and the same
largest joint-angle gap to the collocation trajectory (there is no correction to bound: 0).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from threadpoolctl import threadpool_limits
from scipy.interpolate import CubicSpline

from colloc_balance.verify.integrate import radau_piece

#: Samples of the sensed signals per piece of the method of steps (pieces are <= tau long: 100 ms ->
#: one sample every 0.5 ms, where a cubic spline is exact to ~1e-9 of the signals' scale).
SAMPLES_PER_PIECE = 201
RTOL, ATOL = 1e-6, 1e-8


@dataclass
class DelayedResult:
    success: bool
    message: str
    t_report: np.ndarray
    y_report: np.ndarray   # n x len(t_report), nan after a failure
    t_samples: np.ndarray  # the sensed-signal samples (s)
    y_samples: np.ndarray  # n x len(t_samples): the states there
    s_samples: np.ndarray  # n_s x len(t_samples)
    e_samples: np.ndarray  # n_e x len(t_samples): the controls applied there
    n_rhs: int


class _History:
    """Sensed signals s(t): the constant history before t0, then one cubic spline per finished piece."""

    def __init__(self, t0: float, s0: np.ndarray):
        self.t0, self.s0 = t0, np.asarray(s0, float)
        self.starts: list[float] = []
        self.splines: list[CubicSpline] = []

    def add(self, t: np.ndarray, s: np.ndarray) -> None:
        self.starts.append(float(t[0]))
        self.splines.append(CubicSpline(t, s, axis=1))

    def __call__(self, t: float) -> np.ndarray:
        if t <= self.t0 or not self.splines:
            return self.s0
        k = int(np.searchsorted(self.starts, t, side="right") - 1)
        return self.splines[max(k, 0)](t)


def integrate_delayed(f: Callable, jac: Callable, sense: Callable, control: Callable, y0: np.ndarray,
                      t_span: tuple[float, float], tau: float, t_report: np.ndarray,
                      breakpoints: np.ndarray | None = None, s_before: np.ndarray | None = None,
                      rtol: float = RTOL, atol: float = ATOL,
                      diverged: Callable[[np.ndarray], bool] | None = None) -> DelayedResult:
    """Integrate dy/dt = f(t, y, e), e = control(t, s(t - tau)), s(t) = sense(t, y, dy/dt).

    ``jac(t, y, e)``: df/dy (the control does not depend on the current state); ``s_before``: the
    sensed value before t0 (default: sensed at the start under the control of that value)."""
    t0, t1 = t_span
    y0 = np.asarray(y0, float)
    if s_before is None:
        s_guess = sense(t0, y0, np.zeros_like(y0))
        s_before = sense(t0, y0, f(t0, y0, control(t0, s_guess)))
    hist = _History(t0, s_before)
    calls = [0]

    def e_at(t):
        return control(t, hist(t - tau))

    def rhs(t, y):
        calls[0] += 1
        return f(t, y, e_at(t))

    def jacobian(t, y):
        return jac(t, y, e_at(t))

    cuts = set(np.arange(t0, t1, tau).tolist()) | {t1}
    if breakpoints is not None:
        cuts |= {float(b) for b in breakpoints if t0 < b < t1}
    cuts = np.array(sorted(c for c in cuts if c >= t0))
    cuts = cuts[np.r_[True, np.diff(cuts) > 1e-12]]
    y_rep = np.full((len(y0), len(t_report)), np.nan)
    ts, ys, ss, es = [], [], [], []
    y, ok, msg = y0, True, "ok"
    for a, b in zip(cuts[:-1], cuts[1:]):
        res, failure = radau_piece(rhs, jacobian, (a, b), y, rtol, atol, t_report, y_rep)
        if failure:
            ok, msg = False, failure
            break
        t_s = np.linspace(a, b, SAMPLES_PER_PIECE)
        y_s = res.sol(t_s)
        e_s = [e_at(t) for t in t_s]
        s_s = np.column_stack([sense(t, y_s[:, j], f(t, y_s[:, j], e_s[j])) for j, t in enumerate(t_s)])
        hist.add(t_s, s_s)
        ts.append(t_s), ys.append(y_s), ss.append(s_s), es.append(np.column_stack(e_s))
        y = res.y[:, -1]
        if diverged is not None and diverged(y):
            ok, msg = False, f"diverged at t = {b:.3f} s"
            break
    cat = (lambda parts, rows: np.hstack(parts) if parts else np.zeros((rows, 0)))
    return DelayedResult(ok, msg, np.asarray(t_report, float), y_rep, np.concatenate(ts) if ts else np.zeros(0),
                         cat(ys, len(y0)), cat(ss, len(s_before)), cat(es, 0), calls[0])


# ----------------------------------------------------------------------------- the balance model's policy

def sense_function(ocp):
    """CasADi (y, ydot, plat) -> the rows the law reads (``feedback.sense_source``: x cm, xdot cm/s, xddot
    cm/s^2 relative to the platform, theta rad, omega rad/s, as the transcription's point function computes
    them, then q and qdot)."""
    import casadi as ca

    dyn, model = ocp.dyn, ocp.model
    n_q = model.n_q
    y, yd, plat = ca.SX.sym("y", len(ocp.x_scale)), ca.SX.sym("yd", len(ocp.x_scale)), ca.SX.sym("plat", 3)
    q, qd, qdd = y[:n_q], y[n_q:2 * n_q], yd[n_q:2 * n_q]
    xp, vp, ap = plat[0], plat[1], plat[2]
    com_p, com_v, com_a = dyn.com(q, qd, qdd, xp, vp, ap)
    axis = ca.DM(list(model.platform_axis))
    rel = com_p - axis * xp
    sig = ca.vertcat(ca.dot(rel, axis) - ocp.com0_x_m, ca.dot(com_v, axis) - vp, ca.dot(com_a, axis) - ap)
    theta, omega = dyn.hat(q, qd)
    return ca.Function("sense", [y, yd, plat], [ca.vertcat(100 * sig, theta, omega, q, qd)])


def law_excitation(sol):
    """excitation(t, z) -> e (n_m), unclipped: the optimised law after the delay at scaled sensed signals z (n_s,),
    e_stand + G r(z) + K0 z + the feedforward term at t, through the excitation map. The replay
    (``policy_control``) and the frozen loop (``frozen_loop_parts``) both read the law through it."""
    ocp = sol.ocp
    law = ocp.feedback
    g = np.asarray(law.gain_matrix(np.asarray(ocp.layout.gains(sol.w), float)))
    emap = ocp.excitation_map if ocp.excitation_map is not None else np.eye(law.n_e)
    feedforward = feedforward_at(sol)

    def excitation(t: float, z: np.ndarray) -> np.ndarray:
        e = law.e_stand + g @ law.directions(z[:, None])[:, 0] + feedforward(t)
        if law.k_standing is not None:
            e = e + law.k_standing @ z
        return emap @ e
    return excitation


def policy_control(sol):
    """control(t, s_delayed) -> e (n_m): the optimised law after the delay (``law_excitation``: plus its
    feedforward term, linear between the nodes from 0 at the delay's end, when the problem has one), quiet
    standing before it, clipped to the activation bounds (the NLP holds it inside them at the mesh nodes)."""
    ocp = sol.ocp
    law = ocp.feedback
    emap = ocp.excitation_map if ocp.excitation_map is not None else np.eye(law.n_e)
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    lo, hi = ocp.problem.bounds.activation
    e_stand = emap @ law.e_stand
    excitation = law_excitation(sol)

    def control(t: float, s_delayed: np.ndarray) -> np.ndarray:
        if t <= t_delay + 1e-12:
            return e_stand
        return np.clip(excitation(t, law.delayed_scaled_point(s_delayed)), lo, hi)
    return control


def feedforward_at(sol):
    """f(t) (n_e): the solution's feedforward term, linear between the mesh nodes, 0 up to the delay's end; 0
    everywhere without one."""
    ocp = sol.ocp
    law = ocp.feedback
    ff = np.asarray(ocp.layout.feedforward(np.asarray(sol.w, float)), float)
    if ff.size == 0:
        zero = np.zeros(law.n_e)
        return lambda t: zero
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    t_nodes = np.r_[t_delay, law.node_times_s]
    values = np.hstack([np.zeros((law.n_e, 1)), ff])

    def at(t: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, len(t_nodes) - 2))
        s = float(np.clip((t - t_nodes[k]) / (t_nodes[k + 1] - t_nodes[k]), 0.0, 1.0))
        return (1 - s) * values[:, k] + s * values[:, k + 1]
    return at


@dataclass
class PolicyReplay:
    result: DelayedResult
    gap_deg: np.ndarray        # largest joint-angle gap to the collocation at each point (deg)


def policy_replay(sol, perturbation=None):
    """Replay ``sol``'s feedback law (module docstring) under the problem's platform motion (or ``perturbation``,
    one it was not optimised for); returns a ``stabilised.StabilisedResult`` whose correction is 0 (no
    controller is added), so the forward verdict reads it as it reads the stabilised replay."""
    from colloc_balance.verify.simulate import DIVERGED_RAD, explicit_numeric, forward_signals, numeric, platform_at
    from colloc_balance.verify.stabilised import StabilisedResult
    from colloc_balance.verify.tracking import Gains, TrackingResult

    start = time.perf_counter()
    ocp = sol.ocp
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    with threadpool_limits(1):
        f_fn, jac_fn = explicit_numeric(ocp)
        sense_fn = numeric(sense_function(ocp))
        pert = perturbation or ocp.problem.perturbation
        plat = pert.at
        res = integrate_delayed(
            lambda t, y, e: f_fn(y, e, plat(t)), lambda t, y, e: jac_fn(y, e, plat(t)),
            lambda t, y, yd: sense_fn(y, yd, plat(t))[0].copy(), policy_control(sol), sol.states[:, 0],
            (ocp.times[0], ocp.times[-1]), ocp.feedback.tau_s, ocp.times,
            breakpoints=np.array([ocp.problem.t_start_s + ocp.problem.delay.duration_s]),
            diverged=lambda y: bool(np.max(np.abs(y[:n_q])) > DIVERGED_RAD))
    gap_t = np.degrees(np.max(np.abs(res.y_report[:n_q] - sol.states[:n_q]), axis=0))
    gap = float(np.nanmax(gap_t)) if np.any(np.isfinite(gap_t)) else float("nan")
    names = [m.name for m in ocp.model.muscles]
    k = len(res.t_samples)
    tracking = TrackingResult(res.success, res.message, res.t_samples, res.y_samples, np.zeros((n_m, k)), res.y_report,
                              np.zeros((n_m, len(ocp.times))), res.n_rhs)
    zeros = dict.fromkeys(names, 0.0)
    stab = StabilisedResult(tracking, Gains(np.array([ocp.times[0], ocp.times[-1]]), np.zeros((2, n_m, len(ocp.x_scale)))),
                            ocp.times.copy(), res.y_report, np.zeros((n_m, len(ocp.times))),
                            forward_signals(ocp, res.y_report, platform_at(pert, ocp.times)), gap, 0.0, float(ocp.times[0]), names[0], zeros,
                            dict(zeros), float("nan"), float("nan"), time.perf_counter() - start,
                            PolicyReplay(res, gap_t))
    return stab


#: Samples per mesh interval of the collocation's sensed signals for ``law_interval_check`` (a cubic spline
#: through them; the interpolant itself is a cubic per interval).
LAW_CHECK_SAMPLES = 21


def law_interval_check(sol) -> np.ndarray:
    """Largest joint-angle error (deg) of each mesh interval integrated alone from the collocation state at its
    first node under the law itself: e(t) = the replay's law of the signals the collocation trajectory senses at
    t - tau (its own interpolant, the explicit dynamics for the accelerations). The delay is longer than an
    interval, so nothing inside one feeds back: what it measures is how far the NLP's law (held at its points,
    the excitations polynomial between them) is from the law at every instant, plus the transcription error,
    without the loop's amplification the policy replay adds."""
    from colloc_balance.verify.simulate import excitation_function, explicit_numeric, interval_check, numeric
    from colloc_balance.verify.stabilised import reference_interpolant

    ocp = sol.ocp
    with threadpool_limits(1):
        f_fn, _ = explicit_numeric(ocp)
        sense_fn = numeric(sense_function(ocp))
        plat = ocp.problem.perturbation.at
        y_ref, e_coll = reference_interpolant(sol), excitation_function(sol)
        nodes = ocp.nodes
        t_s = np.unique(np.concatenate([np.linspace(a, b, LAW_CHECK_SAMPLES) for a, b in zip(nodes[:-1], nodes[1:])]))
        y_s = np.asarray(y_ref(t_s))
        sensed = np.column_stack([sense_fn(y_s[:, j], f_fn(y_s[:, j], e_coll(t), plat(t)), plat(t))[0].copy()
                                  for j, t in enumerate(t_s)])
        history = CubicSpline(t_s, sensed, axis=1)
        control, tau = policy_control(sol), ocp.feedback.tau_s
        return interval_check(sol, lambda t: control(t, history(max(t - tau, t_s[0]))))


@threadpool_limits.wrap(limits=1)  # eigenvalue problems of a few hundred rows: one BLAS thread is faster
def standing_stability(ocp, feedback_delay_s: float) -> dict:
    """How unstable quiet standing is under its own excitations, against what a delayed law can hold.

    The explicit dynamics linearised at the quiet-standing state (excitations at their standing values,
    platform still): the largest real part lambda (1/s) of the eigenvalues of df/dy, its mode (the
    coordinates' share, largest 1), and the classical limits for one such mode, x'' = lambda^2 x, under
    delayed feedback of the mode itself: a PD law can hold it only for delays below sqrt(2)/lambda, a
    PD law plus acceleration feedback (PDA) for delays below 2/lambda, about 40 % more (Stepan,
    Retarded Dynamical Systems, 1989; Insperger, Milton & Stepan, J R Soc Interface 10:20120763, 2013).
    These limits are idealised (force applied directly, no activation or tendon lag, which only lower
    them): a delay above the PDA limit means no law of the sensed signals can be expected to hold quiet
    standing, so its replay falls however the gains are chosen."""
    from colloc_balance.verify.simulate import explicit_numeric

    st = ocp.standing
    n_q = ocp.model.n_q
    _, df_dy = explicit_numeric(ocp)
    a = df_dy(np.asarray(st.state(ocp.elastic), float), np.asarray(st.activation, float),
              np.array([ocp.platform[0, 0], 0.0, 0.0]))
    w, v = np.linalg.eig(a)
    i = int(np.argmax(w.real))
    lam = float(w[i].real)
    mode = np.abs(v[:n_q, i])
    mode = mode / mode.max() if mode.max() > 0 else mode
    names = ocp.model.coordinates
    pd = math.sqrt(2.0) / lam if lam > 0 else None
    pda = 2.0 / lam if lam > 0 else None
    seen = unstable_modes_seen(ocp) if ocp.feedback is not None else []
    return {"growth_rate_1_s": lam, "oscillatory": bool(abs(w[i].imag) > 1e-9),
            "unstable_modes": seen,
            # the co-contraction floor quiet standing was solved at (None: the lower activation bound)
            "standing_min_activation": ocp.problem.delay.standing_min_activation,
            "mode": {str(n): float(m) for n, m in zip(names, mode)},
            "pd_critical_delay_s": pd, "pda_critical_delay_s": pda, "feedback_delay_s": float(feedback_delay_s),
            "delay_beyond_pd_limit": bool(pd is not None and feedback_delay_s > pd),
            "delay_beyond_pda_limit": bool(pda is not None and feedback_delay_s > pda)}


def unstable_modes_seen(ocp) -> list[dict]:
    """Every unstable mode of quiet standing (eigenvalues of A = df/dy with Re > 0, fastest first) and how
    much of it the law's sensed signals see: the amplitude of each scaled signal z = y / Y (1 = one signal
    scale, e.g. 1 cm or 5 deg) per degree of the mode's largest coordinate. A mode the signals barely see
    needs large gains to be held, and those gains act on every other mode as well."""
    law, n_q = ocp.feedback, ocp.model.n_q
    a, _, c, _ = standing_loop(ocp)
    w, v = np.linalg.eig(a)
    out = []
    for i in np.argsort(-w.real):
        if w[i].real <= 0:
            break
        if w[i].imag < 0:  # one entry per complex pair
            continue
        q = v[:n_q, i]
        j = int(np.argmax(np.abs(q)))
        per_deg = v[:, i] / q[j] * np.radians(1.0)  # the mode scaled to 1 deg of its largest coordinate
        out.append({"growth_rate_1_s": float(w[i].real), "frequency_hz": float(abs(w[i].imag) / (2 * np.pi)),
                    "largest_coordinate": str(ocp.model.coordinates[j]),
                    "mode": {str(n): float(abs(x / q[j])) for n, x in zip(ocp.model.coordinates, q)},
                    "sensed_scales_per_deg": {str(sg): float(abs(x)) for sg, x in zip(law.signal_names, c @ per_deg)}})
    return out


#: Chebyshev nodes on the delay interval for the closed-loop spectrum (Breda, Maset & Vermiglio, SIAM J Sci
#: Comput 27:482, 2005): the rightmost root of the sagittal model's loop agrees to 1e-6 /s between 12 and 24.
CLOSED_LOOP_NODES = 12


def delayed_generator(a: np.ndarray, a_delayed: np.ndarray, tau_s: float, nodes: int = CLOSED_LOOP_NODES) -> np.ndarray:
    """The pseudo-spectral discretisation of y' = a y(t) + a_delayed y(t - tau) on the delay interval (N + 1
    Chebyshev nodes): its eigenvalues approximate the rightmost roots of the delayed system (1/s)."""
    n, k = a.shape[0], nodes
    x = np.cos(np.pi * np.arange(k + 1) / k)
    c = np.r_[2.0, np.ones(k - 1), 2.0] * (-1.0) ** np.arange(k + 1)
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(k + 1))
    d = (d - np.diag(d.sum(axis=1))) * (2.0 / tau_s)  # theta = tau (x - 1) / 2 in [-tau, 0]
    m = np.kron(d, np.eye(n)).astype(np.result_type(a, a_delayed))  # complex for a modal (diagonal) a
    m[:n, :] = 0.0
    m[:n, :n] = a
    m[:n, k * n:] += a_delayed
    return m


def standing_loop(ocp) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The loop's parts linearised at quiet standing: A = df/dy and B = df/de of the explicit dynamics (the
    standing excitations, platform still), C = dz/dy of the law's scaled sensed signals with the
    acceleration read through y' = A y, and D = dz/dydot (C's part through the derivative, for the
    feedthrough check). y' = A y + B L C y(t - tau) for a law of slope L at standing. Built once per OCP and
    kept on it (the report's unstable modes and closed-loop root, and the standing-law search, read it)."""
    from colloc_balance.verify.simulate import kept_on

    return kept_on(ocp, "_standing_loop", _build_standing_loop)


def _build_standing_loop(ocp) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from colloc_balance.verify.simulate import explicit_numeric_ab, kept_on

    st = ocp.standing
    y0 = st.state(ocp.elastic)
    plat = np.array([ocp.platform[0, 0], 0.0, 0.0])
    _, ab = explicit_numeric_ab(ocp)
    a, b = ab(np.asarray(y0, float), np.asarray(st.activation, float), plat)
    _, z_y, z_yd = (np.array(v) for v in kept_on(ocp, "_sensed_jacobians", sensed_jacobians)(
        np.asarray(y0, float), np.zeros(len(y0)), plat))
    return a, b, z_y + z_yd @ a, z_yd


@threadpool_limits.wrap(limits=1)  # eigenvalue problems of a few hundred rows: one BLAS thread is faster
def closed_loop_standing(ocp, gains_v: np.ndarray, nodes: int = CLOSED_LOOP_NODES) -> dict:
    """The optimised law's loop linearised at quiet standing: y' = A y + B L C y(t - tau), with A, B the
    explicit dynamics' df/dy and df/de, C the sensed signals' (scaled) derivative and L the law's slope at
    standing (0 for the ramp law: it is flat there, so its loop is the open one). Its rightmost root (1/s,
    ``delayed_generator``): below 0 the policy holds quiet standing against small deviations."""
    law = ocp.feedback
    a, b, c, z_yd = standing_loop(ocp)
    feedthrough = float(np.max(np.abs(z_yd @ b))) if b.size else 0.0  # 0: no excitation reaches z at once
    slope_m = ocp.excitation_map @ law.slope_at_standing(gains_v)  # n_m x n_s
    # a law flat at standing leaves y' = A y, whose roots are A's own eigenvalues
    roots = (np.linalg.eigvals(delayed_generator(a, b @ slope_m @ c, law.tau_s, nodes)) if np.any(slope_m)
             else np.linalg.eigvals(a))
    i = int(np.argmax(roots.real))
    return {"abscissa_1_s": float(roots[i].real), "frequency_hz": float(abs(roots[i].imag) / (2 * np.pi)),
            "holds_standing": bool(roots[i].real < 0), "law_slope_at_standing": (
                ("signed gains" if law.control.rectification == "none" else "0 (the ramp is flat at standing)")
                + (" + the standing law" if law.k_standing is not None else "")),
            "chebyshev_nodes": int(nodes) + 1 if np.any(slope_m) else None,  # N + 1 points on [-tau, 0]; none needed
            "feedthrough": feedthrough}


#: Spacing of the frozen-loop samples along the response (s) and the Chebyshev nodes of each (``frozen_loop``): 6
#: nodes give the roots of 12 at a quarter of the time (benchmarks/notes/constants.md).
FROZEN_EVERY_S, FROZEN_NODES = 0.05, 6


def frozen_loop_parts(sol, k: int, k_delayed: int, excitation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B L, C) of the loop frozen at collocation point ``k``: y' = A y + B L C y(t - tau), A and B the explicit
    dynamics' df/dy and df/de at the collocation state and the law's excitation there (``excitation``: the
    solution's ``law_excitation``, built once per solution), L = d e / d z the law's
    slope at the signals sensed at point ``k_delayed`` (~tau earlier; 0 for a muscle whose excitation the bounds
    clip), C = dz/dy there, the acceleration read through y' = A y at that point."""
    from colloc_balance.verify.simulate import explicit_numeric_ab, kept_on

    ocp = sol.ocp
    law = ocp.feedback
    f, ab = explicit_numeric_ab(ocp)
    jz = kept_on(ocp, "_sensed_jacobians", sensed_jacobians)
    emap = ocp.excitation_map if ocp.excitation_map is not None else np.eye(law.n_e)
    lo, hi = ocp.problem.bounds.activation
    y_d, plat_d, e_d = sol.states[:, k_delayed], ocp.platform[:, k_delayed], sol.excitations[:, k_delayed]
    yd_d = np.asarray(f(y_d, e_d, plat_d), float).ravel()
    a_d = np.asarray(ab(y_d, e_d, plat_d)[0], float)
    z, z_y, z_yd = (np.array(v) for v in jz(y_d, yd_d, plat_d))
    z = z.ravel()
    e_law = excitation(float(ocp.times[k]), z)
    e = np.clip(e_law, lo, hi)  # the replay's law (``policy_control``)
    inside = ((e_law >= lo - 1e-6) & (e_law <= hi + 1e-6)).astype(float)  # clipped beyond a bound: no slope
    a, b = (np.asarray(v, float) for v in ab(sol.states[:, k], e, ocp.platform[:, k]))
    slope = inside[:, None] * (emap @ law.slope(np.asarray(ocp.layout.gains(sol.w), float), z))
    return a, b @ slope, z_y + z_yd @ a_d


def sensed_jacobians(ocp):
    """CasADi (y, ydot, plat) -> (z, dz/dy, dz/dydot): the law's scaled sensed signals, as the NLP reads them, and
    their derivatives (the standing loop's C and the frozen loop's; kept on the OCP as ``_sensed_jacobians``)."""
    import casadi as ca

    n = len(ocp.x_scale)
    y, yd, plat = ca.SX.sym("y", n), ca.SX.sym("yd", n), ca.SX.sym("plat", 3)
    z = ocp.feedback.sense_scaled(sense_function(ocp)(y, yd, plat))
    return ca.Function("frozen_sense", [y, yd, plat], [z, ca.jacobian(z, y), ca.jacobian(z, yd)])


@threadpool_limits.wrap(limits=1)  # eigenvalue problems of a few hundred rows: one BLAS thread is faster
def frozen_loop(sol, every_s: float = FROZEN_EVERY_S, nodes: int = FROZEN_NODES) -> dict:
    """The delayed loop frozen along the response (``frozen_loop_parts``): its rightmost root (1/s) every
    ``every_s`` after the delay and at the last point. A diagnostic, not a proof: a time-varying loop can grow
    while every frozen root is negative and the reverse, but a loop frozen unstable for a while tells where a
    replay leaves its trajectory; at the last point (the body nearly still) it is close to the loop about the
    end state. Returns times_s, roots_1_s, frequencies_hz, end_root_1_s, largest_root_1_s (and its time), the
    fraction of samples with a root right of 0 and ``unstable_growth``, the integral of the roots right of 0 (-)."""
    ocp = sol.ocp
    law = ocp.feedback
    times = ocp.times
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    wanted = np.r_[np.arange(t_delay + law.tau_s, times[-1], every_s), times[-1]]
    picks = sorted({int(np.argmin(np.abs(times - t))) for t in wanted})
    t_out, roots, freqs = [], [], []
    excitation = law_excitation(sol)
    for k in picks:
        k_delayed = int(np.argmin(np.abs(times - (times[k] - law.tau_s))))
        a, bl, c = frozen_loop_parts(sol, k, k_delayed, excitation)
        r = np.linalg.eigvals(delayed_generator(a, bl @ c, law.tau_s, nodes))
        i = int(np.argmax(r.real))
        t_out.append(float(times[k])), roots.append(float(r[i].real)), freqs.append(float(abs(r[i].imag) / (2 * np.pi)))
    j = int(np.argmax(roots))
    right = np.maximum(np.array(roots), 0.0)
    return {"times_s": t_out, "roots_1_s": roots, "frequencies_hz": freqs, "end_root_1_s": roots[-1],
            "largest_root_1_s": roots[j], "largest_root_time_s": t_out[j],
            # the growth the frozen roots right of 0 add up to (trapezoids between the samples): e^this is how far
            # a loop that followed its frozen roots would amplify a deviation; a figure to compare, not a bound
            "unstable_growth": float(np.sum(0.5 * (right[1:] + right[:-1]) * np.diff(t_out))),
            "unstable_fraction": float(np.mean(np.array(roots) > 0)), "chebyshev_nodes": int(nodes) + 1,
            "every_s": every_s}
