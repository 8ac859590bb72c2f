"""A solution of the symmetric half model read on the whole model (``dynamics.symmetry``).

The half is what Ipopt solves; the whole model is what a result is about. ``on_whole_model`` mirrors the half's
trajectory onto every coordinate, muscle and foot of the whole model and evaluates the whole model's own outputs
on it, so that the forward re-check, the reports and every file speak of the whole model. The half's primal-dual
vectors stay with the half (``Solution.reduced``): warm starts, checkpoints and ``solution.npz`` use them.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.linalg import block_diag

from colloc_balance.solver.ipopt import Solution, solution_from_vectors


def state_map(half, elastic: bool) -> np.ndarray:
    """Whole state column = state_map @ half state column: [q, qd, a, (ft)] each mirrored."""
    blocks = [half.expand_q, half.expand_q, half.expand_m] + ([half.expand_m] if elastic else [])
    return block_diag(*blocks)


def control_map(half, elastic: bool) -> np.ndarray:
    """Whole control column = control_map @ half control column: [(dft), lambda, qdd] each mirrored."""
    blocks = ([half.expand_m] if elastic else []) + [half.expand_lam, half.expand_q]
    return block_diag(*blocks)


def on_whole_model(sol: Solution) -> Solution:
    """``sol`` itself when it is a solution of the whole model; else the whole model's Solution of the mirrored
    trajectory, with the half's solver record (status, iterations, time, mesh history, attempts) and the half
    itself as ``reduced``. Its multipliers are zeros: the half's are the ones that mean something."""
    half = sol.ocp.half
    if half is None:
        return sol
    from colloc_balance.transcription.ocp import build_ocp

    whole = build_ocp(sol.ocp.problem, whole=True)
    _check_excitation_rows(sol.ocp, whole)
    xs = state_map(half, sol.ocp.elastic) @ sol.states / whole.x_scale[:, None]
    us = control_map(half, sol.ocp.elastic) @ sol.controls / whole.u_scale[:, None]
    _, _, es, e_const = sol.ocp.layout.split(sol.w)
    w = whole.layout.pack(xs, us, es, e_const if whole.layout.free_constant else None)
    out = solution_from_vectors(whole, sol.problem, w, np.zeros(whole.lbg.size), np.zeros(w.size), sol.status)
    return replace(out, success=sol.success, iterations=sol.iterations, wall_time_s=sol.wall_time_s,
                   attempts=sol.attempts, history=sol.history, mesh_convergence=sol.mesh_convergence,
                   start=sol.start, reduced=sol)


def _check_excitation_rows(half_ocp, whole) -> None:
    """The half's free excitation rows must be the whole model's, muscle for muscle (identical legs: one row per
    pair, named by its right muscle)."""
    rows = [whole.model.muscles[i].name for i in np.argmax(whole.excitation_map, axis=0)]
    if rows != [m.name for m in half_ocp.model.muscles] or whole.layout.n_e_cols != half_ocp.layout.n_e_cols:
        raise RuntimeError("the half model's excitation rows do not match the whole model's")
