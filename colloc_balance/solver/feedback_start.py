"""The default start of a delayed-feedback solve: the law that best explains the open-loop optimum.

From quiet standing held (the open-loop default guess), a feedback NLP starts with every gain
equal, far from any trajectory the law could produce, and Ipopt spends its first iterations under
huge inertia corrections (measured on set1_com at 50 intervals: 18 iterations, regularisation
1e5-1e6, primal infeasibility 3.6 -> 2.7). Instead:

1. solve the same problem open loop on the same mesh (the study's formulation);
2. fit the gains by non-negative least squares, one muscle at a time: the open-loop excitation above
   quiet standing at every free node against the rectified delayed signals of the open-loop
   trajectory, ``e_m(t_k) - e_m,stand ~ sum_d g_md r_d(z(t_k - tau))`` (synergies: the per-muscle fit
   factorised by a non-negative matrix factorisation, a few multiplicative updates);
3. start from the open-loop states and controls, the fitted gains, the sensed signals of the
   open-loop trajectory, and the law's excitations clipped to the bounds.

The open-loop solve is recorded in the solution (``extra_attempts``) and its cost in the mesh's time.
"""
from __future__ import annotations

import numpy as np

from colloc_balance.transcription.feedback import solution_source


def fitted_gains(law, signals_at_points: np.ndarray, e_nodes: np.ndarray) -> np.ndarray:
    """The gain variables (``law``'s layout) whose law best explains free-node excitations ``e_nodes``
    (n_e x nodes) given the trajectory's sensed source at the points (``feedback.sense_source``; non-negative
    least squares)."""
    return shared_fitted_gains(law, [(signals_at_points, e_nodes)])


def shared_fitted_gains(law, trajectories: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``fitted_gains`` over several trajectories at once (a family's profiles, one law): the least-squares rows
    of every (signals at the points, free-node excitations) pair stacked."""
    from scipy.optimize import lsq_linear, nnls

    if law.n_gains == 0:  # gains: none
        return np.zeros(0)
    rows, targets = [], []
    for signals_at_points, e_nodes in trajectories:
        z = law.delayed_scaled(signals_at_points)
        rows.append(law.directions(z))  # n_dir x nodes
        targets.append(e_nodes - law.e_stand[:, None] - law.standing_term(z))  # what the fixed standing law leaves
    r, target = np.hstack(rows)[law.gain_columns], np.hstack(targets)  # only the columns the gains fill
    g = np.zeros((law.n_e, law.n_gain_dir))
    top = law.control.max_gain
    for m in range(law.n_e):
        if law.linear:  # signed gains: bounded least squares; the law may go below standing
            g[m] = lsq_linear(r.T, target[m], bounds=(-top, top)).x
        else:
            g[m] = nnls(r.T, np.maximum(target[m], 0.0))[0]
    g = np.minimum(g, top)
    if law.control.gains == "per_muscle":
        return g.ravel(order="F")
    if law.linear:
        return _semi_nmf(g, law.control.synergies, top)
    return _nmf(g, law.control.synergies, top).astype(float)


def open_loop_fit_data(ol) -> tuple[np.ndarray, np.ndarray]:
    """(sensed source at the points, free-node excitations) of ``ol``, an open-loop optimum: what the gains are
    fitted to."""
    _, _, e_free, _ = ol.ocp.layout.split(ol.w)
    return solution_source(ol), np.asarray(e_free)


def _semi_nmf(g: np.ndarray, k: int, max_gain: float, iterations: int = 100) -> np.ndarray:
    """Synergy variables [vec(W) ; vec(H)] with W (n_e x k, in [0, 1]) and H (k x n_dir) signed so that W H ~ g:
    alternating least squares, W by non-negative least squares row by row, H by least squares."""
    from scipy.optimize import nnls

    rng = np.random.default_rng(0)
    w = rng.uniform(0.1, 1.0, (g.shape[0], k))
    h = np.zeros((k, g.shape[1]))
    for _ in range(iterations):
        h = np.linalg.lstsq(w, g, rcond=None)[0]
        w = np.vstack([nnls(h.T, row)[0] for row in g])
    scale = np.maximum(w.max(axis=0), 1e-12)  # weights at most 1, the rest in H
    w, h = w / scale, h * scale[:, None]
    return np.r_[w.ravel(order="F"), np.clip(h, -max_gain, max_gain).ravel(order="F")]


def _nmf(g: np.ndarray, k: int, max_gain: float, iterations: int = 200) -> np.ndarray:
    """Synergy variables [vec(W) ; vec(H)] with W (n_e x k, in [0, 1]) and H (k x n_dir) so that W H ~ g."""
    rng = np.random.default_rng(0)
    w = rng.uniform(0.1, 1.0, (g.shape[0], k))
    h = rng.uniform(0.1, 1.0, (k, g.shape[1]))
    eps = 1e-12
    for _ in range(iterations):
        h *= (w.T @ g) / (w.T @ w @ h + eps)
        w *= (g @ h.T) / (w @ h @ h.T + eps)
    scale = np.maximum(w.max(axis=0), eps)  # weights at most 1, the rest in H
    w, h = w / scale, h * scale[:, None]
    return np.r_[w.ravel(order="F"), np.minimum(h, max_gain).ravel(order="F")]


def open_loop_problem(problem):
    """The same problem with ``control.mode: open_loop`` (the study's formulation), on the same mesh."""
    from dataclasses import replace

    from colloc_balance.problem.control import Control

    return replace(problem, control=Control())


def start_from_open_loop(ocp, ol, gains: np.ndarray | None = None) -> np.ndarray:
    """The start vector of the feedback ``ocp`` from ``ol``, the open-loop optimum on the same mesh: the fitted
    law's excitations (``gains``, when given, instead of the fit to ``ol`` alone: a family's shared fit); with a
    feedforward term, the open-loop excitations themselves, the feedforward taking what the law leaves (so the
    start is the open-loop optimum, feasible)."""
    open_ocp = ol.ocp
    law = ocp.feedback
    sig = solution_source(ol)
    x, u, e_free, e_const = open_ocp.layout.split(ol.w)
    if gains is None:
        gains = fitted_gains(law, sig, np.asarray(e_free))
    lo, hi = ocp.problem.bounds.activation
    e_law = np.clip(law.excitation(gains, sig), lo, hi)
    feedforward = None
    if ocp.layout.n_feedforward:
        feedforward = np.asarray(e_free) - law.excitation(gains, sig)
        e_law = np.asarray(e_free)
    w = ocp.layout.pack(np.asarray(x), np.asarray(u), e_law, np.asarray(e_const), gains, law.sense_scaled(sig),
                        feedforward)
    return np.clip(w, ocp.lbw, ocp.ubw)


def start_from_standing_law(ocp) -> tuple[np.ndarray, dict]:
    """The start vector of a feedback ``ocp`` with a standing law (``control.standing_law``) from that law alone:
    the optimised gains and any feedforward 0, the trajectory the policy replay of that law gives under the
    problem's platform motion (states at the points; tendon-force rates and accelerations from the explicit
    dynamics there; excitations the law's at the nodes; the sensed signals of that trajectory). A standing law
    that holds the body up thus starts the NLP on an (up to the mesh's error) feasible closed-loop trajectory.
    Returns (w, a record of the replay); raises RuntimeError when the replay falls."""
    if ocp.feedback.k_standing is None:
        raise ValueError(f"{ocp.problem.file}: control.start: standing_law needs control.standing_law (the law's file)")
    return start_from_law(ocp, None)


def start_from_law(ocp, gains: np.ndarray | None) -> tuple[np.ndarray, dict]:
    """The start vector of a feedback ``ocp`` on the trajectory of a given law: ``gains`` (the optimised law's
    variables, as ``layout.gains`` holds them; None: 0, the standing law alone) with no feedforward, replayed
    under the problem's platform motion from its own start (``start_from_standing_law`` for the rest).
    Returns (w, a record of the replay); raises RuntimeError when the replay falls."""
    from types import SimpleNamespace

    from colloc_balance.verify.policy import policy_replay, sense_function
    from colloc_balance.verify.simulate import explicit_numeric, numeric, platform_at

    law, lay = ocp.feedback, ocp.layout
    k = np.zeros(lay.n_gains) if gains is None else np.asarray(gains, float).ravel()
    if k.shape != (lay.n_gains,):
        raise ValueError(f"{ocp.problem.file}: a start law of {k.size} gains for a law of {lay.n_gains}")
    w = np.array(ocp.w0, float)
    w[lay.size - lay.n_gains:] = k  # the optimised law's gains (0: only K0 acts)
    if lay.n_feedforward:
        w[lay.size - lay.n_gains - lay.n_sensed - lay.n_feedforward:lay.size - lay.n_gains - lay.n_sensed] = 0.0
    x0 = np.asarray(lay.split(w)[0]) * ocp.x_scale[:, None]
    stab = policy_replay(SimpleNamespace(ocp=ocp, w=w, states=x0, times=ocp.times))
    res = stab.policy.result
    if not res.success:
        what = "the standing law alone" if gains is None else "the start law"
        raise RuntimeError(f"{ocp.problem.file}: control.start: {what} does not hold the body up under this platform "
                           f"motion ({res.message}); start from open_loop_fit instead")
    y = res.y_report  # n_y x points
    e_m = np.vstack([np.interp(ocp.times, res.t_samples, row) for row in res.e_samples])  # muscles x points
    f = explicit_numeric(ocp)[0]
    plat = platform_at(ocp.problem.perturbation, ocp.times)
    ydot = np.column_stack([f(y[:, k], e_m[:, k], plat[:, k]) for k in range(len(ocp.times))])
    n_q = ocp.model.n_q
    _, u_w, _, e_const = lay.split(w)
    u = np.array(u_w) * ocp.u_scale[:, None]
    if ocp.elastic:
        u[ocp.control_rows.dft] = ydot[ocp.rows.ft]
    u[ocp.control_rows.qdd] = ydot[ocp.rows.qd]
    rep = np.argmax(ocp.excitation_map, axis=0)
    node_pts = ocp.scheme.node_columns(len(ocp.nodes))
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    e_free = e_m[rep][:, node_pts[ocp.nodes > t_delay + 1e-12]]
    sense = numeric(sense_function(ocp))
    src = np.column_stack([sense(y[:, k], ydot[:, k], plat[:, k])[0].copy() for k in range(len(ocp.times))])
    w_new = lay.pack(y / ocp.x_scale[:, None], u / ocp.u_scale[:, None], e_free, np.asarray(e_const),
                     k, law.sense_scaled(src), np.zeros(lay.n_feedforward))
    gap = float(np.nanmax(np.abs(np.degrees(y[:n_q] - y[:n_q, :1]))))
    return np.clip(w_new, ocp.lbw, ocp.ubw), {
        "from": "the policy replay of the standing law alone (the optimised gains 0)" if gains is None else
                "the policy replay of a given law (its gains, no feedforward)",
        "largest_joint_excursion_deg": gap, "replay_wall_time_s": float(stab.wall_time_s)}
