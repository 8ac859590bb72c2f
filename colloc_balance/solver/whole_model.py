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
    from colloc_balance.transcription.ocp import build_ocp, problem_model

    model = problem_model(sol.ocp.problem)
    whole = build_ocp(sol.ocp.problem, model=model, whole=True,
                      standing=mirrored_standing(sol.ocp, [m.name for m in model.muscles]))
    _check_excitation_rows(sol.ocp, whole)
    xs = state_map(half, sol.ocp.elastic) @ sol.states / whole.x_scale[:, None]
    us = control_map(half, sol.ocp.elastic) @ sol.controls / whole.u_scale[:, None]
    _, _, es, e_const = sol.ocp.layout.split(sol.w)
    w = whole.layout.pack(xs, us, es, e_const if whole.layout.free_constant else None)
    out = solution_from_vectors(whole, sol.problem, w, np.zeros(whole.lbg.size), np.zeros(w.size), sol.status)
    return replace(out, success=sol.success, iterations=sol.iterations, wall_time_s=sol.wall_time_s,
                   attempts=sol.attempts, history=sol.history, mesh_convergence=sol.mesh_convergence,
                   start=sol.start, reduced=sol)


def mirrored_standing(half_ocp, muscle_names: list[str]):
    """The half's quiet standing on the whole model (``muscle_names``: the whole model's): the whole NLP that reads a
    half's solution starts where the half does (the whole model's own static optimum differs from it by the left
    paths' fits, 2e-4 in activation). Each leg's joint moments are half the half's summed ones."""
    half, s = half_ocp.half, half_ocp.standing
    return replace(s, posture_rad=half.expand_q @ s.posture_rad, activation=half.expand_m @ s.activation,
                   tendon_force_n=half.expand_m @ s.tendon_force_n,
                   joint_moments_N_m=half.expand_q @ (s.joint_moments_N_m / half.expand_q.sum(axis=0)),
                   muscle_names=list(muscle_names),
                   multipliers=None if s.multipliers is None else half.expand_lam @ s.multipliers)


def _check_excitation_rows(half_ocp, whole) -> None:
    """The half's free excitation rows must be the whole model's, muscle for muscle (identical legs: one row per
    pair, named by its right muscle)."""
    rows = [whole.model.muscles[i].name for i in np.argmax(whole.excitation_map, axis=0)]
    if rows != [m.name for m in half_ocp.model.muscles] or whole.layout.n_e_cols != half_ocp.layout.n_e_cols:
        raise RuntimeError("the half model's excitation rows do not match the whole model's")


def variable_map(half_ocp, whole) -> tuple[np.ndarray, np.ndarray]:
    """(source, sign) per variable of the whole NLP: whole w[i] = sign[i] x half w[source[i]] (sign -1 for the left
    foot's mirrored multipliers), source -1 where there is none (a lateral pelvis coordinate's). Scaled variables
    are copied as they are: the mates' scales are equal (checked)."""
    half = half_ocp.half
    idx = half_ocp.layout.split(np.arange(half_ocp.layout.size, dtype=float))
    sources, signs = [], []
    for mapping, block_h, scale_h, scale_w in ((state_map(half, half_ocp.elastic), idx[0], half_ocp.x_scale,
                                                whole.x_scale),
                                               (control_map(half, half_ocp.elastic), idx[1], half_ocp.u_scale,
                                                whole.u_scale)):
        src, sign = _mirror_rows(mapping, summed=False)
        if not np.allclose(scale_w[src >= 0], scale_h[src[src >= 0]]):
            raise RuntimeError("the whole model's variable scales are not the half's")
        sources.append(np.where(src[:, None] >= 0, np.asarray(block_h)[np.maximum(src, 0)], -1.0))
        signs.append(np.repeat(sign[:, None], sources[-1].shape[1], axis=1))
    e_const = idx[3] if whole.layout.free_constant else None
    ones = np.ones_like(np.asarray(idx[2]))
    source = whole.layout.pack(sources[0], sources[1], idx[2], e_const).astype(int)
    sign = whole.layout.pack(signs[0], signs[1], ones, None if e_const is None else np.ones_like(e_const))
    return source, sign


def _mirror_rows(mapping: np.ndarray, summed: bool) -> tuple[np.ndarray, np.ndarray]:
    """(source, factor) of rows copied by ``mapping`` (whole x half, entries 0, +-1): a whole row's value is its half
    row's (factor +-1), or, where the half row sums the mates (``summed``: the projected equations), a share of it
    (+-1 / the number of mates)."""
    source = np.where(mapping.any(axis=1), np.argmax(np.abs(mapping), axis=1), -1)
    sign = mapping[np.arange(len(source)), np.maximum(source, 0)]
    mates = np.abs(mapping).sum(axis=0)[np.maximum(source, 0)]
    return source, np.where(source >= 0, sign / (mates if summed else 1.0), 0.0)


def row_map(half_ocp, whole, w_half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(source, factor) per row of the whole NLP's g: on the symmetric motion g_whole[i] = factor[i] x
    g_half[source[i]], source -1 for a row that vanishes there (a lateral pelvis row). By the rows' structure: a
    defect row copies its state's (factor 1); of a point's equalities the inverse dynamics and the feet rows are
    the mates' sums in the half (factor 1/2 for each leg's and foot's, the left foot's mirrored), the contraction rows
    copies; the inequalities and the remaining rows (spline, end, start) are matched by value, one to one, at a point
    off ``w_half`` (random, so that no two rows share a value by chance) mirrored."""
    half = half_ocp.half
    n_int = len(half_ocp.nodes) - 1
    n_def = (2 if half_ocp.scheme.name == "hermite-simpson" else 1) * n_int
    (eq_h, in_h), (eq_w, in_w) = half_ocp.point_rows[1:3], whole.point_rows[1:3]
    n_pts = half_ocp.layout.n_pts
    d_src, d_fac = _mirror_rows(state_map(half, half_ocp.elastic), summed=False)
    parts = [_mirror_rows(half.expand_q, summed=True)]
    if half_ocp.elastic:
        parts.append(_mirror_rows(half.expand_m, summed=False))
    parts.append(_mirror_rows(half.expand_lam, summed=True))
    offsets_h = np.cumsum([0, half.n_q] + ([half.n_m] if half_ocp.elastic else []))
    e_src = np.concatenate([np.where(p[0] >= 0, p[0] + oh, -1) for p, oh in zip(parts, offsets_h)])
    e_fac = np.concatenate([p[1] for p in parts])
    if len(e_src) != eq_w:
        raise RuntimeError("the whole model's point equalities are not laid out as expected")
    source, factor = [], []
    for k in range(n_def):
        source.append(np.where(d_src >= 0, d_src + k * half_ocp.layout.n_x, -1)), factor.append(d_fac)
    base_h = n_def * half_ocp.layout.n_x
    for k in range(n_pts):
        source.append(np.where(e_src >= 0, e_src + base_h + k * eq_h, -1)), factor.append(e_fac)
    source, factor = np.concatenate(source), np.concatenate(factor)
    rng = np.random.default_rng(0)
    g_h, g_w = _g_values(half_ocp, whole, w_half * (1 + 0.05 * rng.normal(size=w_half.size))
                         + 0.01 * rng.normal(size=w_half.size))
    start_h, start_w = base_h + n_pts * eq_h, len(source)
    rest_src, rest_fac = np.full(g_w.size - start_w, -1), np.zeros(g_w.size - start_w)
    _match_by_value(g_h[start_h:], g_w[start_w:], start_h, rest_src, rest_fac, in_h, in_w, n_pts)
    return np.concatenate([source, rest_src]), np.concatenate([factor, rest_fac])


def _g_values(half_ocp, whole, w_half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g of the half NLP at ``w_half`` and of the whole NLP at its mirror image."""
    import casadi as ca

    vmap, vsign = variable_map(half_ocp, whole)
    w_whole = np.where(vmap >= 0, vsign * w_half[np.maximum(vmap, 0)], 0.0)
    out = []
    for ocp, w in ((half_ocp, w_half), (whole, w_whole)):
        g = ca.Function("g", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["g"]])
        out.append(np.array(g(w, half_ocp.parameters())).ravel())
    return out[0], out[1]


def _match_by_value(gh: np.ndarray, gw: np.ndarray, offset: int, source: np.ndarray, factor: np.ndarray,
                    in_h: int, in_w: int, n_pts: int) -> None:
    """Fill ``source``/``factor`` of the inequality rows (point by point) and the rows after them (spline, end, start)
    by equal values (1e-9 of the group's largest); a whole row with no such mate, or with two, is an error, and so
    is a half row taken by more whole rows than the mirror can give it (two)."""
    groups = [(k * in_h, in_h, k * in_w, in_w) for k in range(n_pts)]
    groups.append((n_pts * in_h, len(gh) - n_pts * in_h, n_pts * in_w, len(gw) - n_pts * in_w))
    for oh, nh, ow, nw in groups:
        h, w = gh[oh:oh + nh], gw[ow:ow + nw]
        if nh == nw and np.allclose(h, w, rtol=0, atol=1e-9 * max(np.abs(w).max(initial=0), 1.0)):
            source[ow:ow + nw], factor[ow:ow + nw] = offset + oh + np.arange(nh), 1.0
            continue
        taken = np.zeros(nh, int)
        for i, v in enumerate(w):
            close = np.flatnonzero(np.abs(h - v) <= 1e-9 * max(abs(v), 1.0))
            if len(close) != 1 or taken[close[0]] >= 2:
                raise RuntimeError(f"a row of the whole NLP has {len(close)} mates in the half's where one is needed")
            taken[close[0]] += 1
            source[ow + i], factor[ow + i] = offset + oh + close[0], 1.0


def whole_multipliers(half_sol, whole) -> tuple[np.ndarray, np.ndarray]:
    """(lam_g, lam_x) of the whole NLP at the mirrored half optimum: each half multiplier shared among the whole
    rows (variables) that copy it, divided by their factor, so the whole Lagrangian's gradient at the mirrored
    point is the half's mirrored (and its antisymmetric part vanishes by the mirror symmetry)."""
    half_ocp = half_sol.ocp
    source, factor = row_map(half_ocp, whole, half_sol.w)
    lam_g = np.zeros(source.size)
    used = source >= 0
    counts = np.bincount(source[used], minlength=half_sol.lam_g.size)
    lam_g[used] = half_sol.lam_g[source[used]] / (factor[used] * counts[source[used]])
    vmap, vsign = variable_map(half_ocp, whole)
    vcounts = np.bincount(vmap[vmap >= 0], minlength=half_sol.lam_x.size)
    lam_x = np.where(vmap >= 0, vsign * half_sol.lam_x[np.maximum(vmap, 0)]
                     / np.maximum(vcounts[np.maximum(vmap, 0)], 1), 0.0)
    return lam_g, lam_x
