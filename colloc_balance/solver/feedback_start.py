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
    from scipy.optimize import lsq_linear, nnls

    z = law.delayed_scaled(signals_at_points)
    r = law.directions(z)  # n_dir x nodes
    target = e_nodes - law.e_stand[:, None] - law.standing_term(z)  # what the fixed standing law leaves
    g = np.zeros((law.n_e, law.n_dir))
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

    return replace(problem, control=Control(), resolved={k: v for k, v in problem.resolved.items() if k != "control"})


def start_from_open_loop(ocp, ol) -> np.ndarray:
    """The start vector of the feedback ``ocp`` from ``ol``, the open-loop optimum on the same mesh: the fitted
    law's excitations; with a feedforward term, the open-loop excitations themselves, the feedforward taking
    what the fitted law leaves (so the start is the open-loop optimum, feasible)."""
    open_ocp = ol.ocp
    law = ocp.feedback
    sig = solution_source(ol)
    x, u, e_free, e_const = open_ocp.layout.split(ol.w)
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
