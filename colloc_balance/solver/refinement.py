"""Mesh convergence: solve, find the intervals that do not resolve the optimum, refine them, re-solve
warm-started from the previous optimum carried onto the new mesh, until two successive meshes agree.

Why not a GPOPS-style error estimate: the optimum is bang-bang right after the neural delay (effort is
paid on activations, so excitation switches are nearly free), and what a coarse mesh gets wrong is
*where the excitations switch*, not the integration of the dynamics under given excitations (each
interval integrated alone is accurate to ~0.04 deg on the default mesh while the objective is 30 % off).
The indicator is therefore the excitations' own resolution: on interval k,

    I_k = h_k * max_m |e_m(t_{k+1}) - e_m(t_k)|        (s; e in [0, 1])

which is ~h_k for an interval that holds a switch (first-order error there) and ~h_k^2 |de/dt| where
the excitations are smooth. Each round splits every interval with I_k above ``max(I) / split`` into
``ceil(I_k / (max(I) / split))`` equal parts (at most ``split``, never below ``min_interval_s``), so
the worst intervals shrink ``split``-fold and the indicator is equidistributed over rounds; the threshold
is lowered where needed so that each round splits at least ``min_refined_fraction`` (25 %) of the
intervals, so that two successive meshes differ over a good part of the window, not in one interval. The
states get their own test: each interval integrated alone from its first node under the collocated
excitations (``simulate.interval_check``); where it misses the next node by more than
``state_tol_deg``, the interval is split enough for the scheme's fourth order to bring it below.

That is the rule for free excitations (``mesh.convergence.refine_by: excitations``). The study's spline
(``parameterisation: spline``) has no switches to chase: its variables, the B-spline coefficients, do not
depend on the mesh, and only the state trajectory needs resolving. Its rule (``auto`` = ``uniform``) halves
every interval, so two successive meshes differ everywhere and their agreement puts the whole window to the
test; ``states`` instead splits the intervals whose per-interval integration error (deg) is largest (at least
``min_refined_fraction`` of them).

A round's start is the previous optimum on the new mesh: states by the scheme's own interpolant,
controls linearly, excitations as the transcription holds them (linear between nodes), and the
multipliers as densities (per unit time) carried over and re-weighted by the new quadrature weights.

An interval already shorter than twice ``min_interval_s`` cannot be split. When the indicator asks for it, it
counts as resolved (``resolved_at_min_interval``, default): an excitation switch inside it is placed to within
``min_interval_s`` (0.1 ms), and the activations that the cost and the dynamics see filter the excitations with
time constants of 15 ms (activation) and 60 ms (deactivation), so a switch that moves by 0.1 ms moves them by
less than 1 % of the switch for a few ms. Such intervals are counted in each mesh's record
(``blocked_intervals``) and in the convergence record. With ``resolved_at_min_interval: false`` two agreeing
meshes say nothing about those intervals and the loop ends *not converged*, saying so.

Convergence (``mesh.convergence`` in the problem file): two successive meshes agree when the
objective differs by at most ``objective_rel_tol`` and every reported peak (the maxima over the
collocation points, as reported) by at most ``peak_deg_tol`` (angles) / ``peak_cm_tol`` (CoM). The
limit and the observed order are estimated from the last three meshes (Aitken's extrapolation of a
geometric sequence of differences).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from colloc_balance.problem.problem import Problem
from colloc_balance.transcription.outcomes import PEAK_KEYS


@dataclass
class Guess:
    """A start for a solve: primal (scaled decision vector) and dual vectors."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray


# ----------------------------------------------------------------------------- where to refine

def free_node_columns(ocp) -> np.ndarray:
    """Node indices whose excitation is free (after the delay)."""
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    return np.flatnonzero(ocp.nodes > t_delay + 1e-12)


def interval_indicator(sol) -> np.ndarray:
    """I_k (s) of every mesh interval (module docstring): interval length times the largest change of
    any excitation across it; 0 in the delay phase (the excitations are held constant there)."""
    ocp = sol.ocp
    cols = ocp.scheme.node_columns(len(ocp.nodes))
    e_nodes = sol.excitations[:, cols]
    h = np.diff(ocp.nodes)
    jump = np.max(np.abs(np.diff(e_nodes, axis=1)), axis=0)
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    jump[ocp.nodes[1:] <= t_delay + 1e-12] = 0.0
    return h * jump


def interval_parts(indicator: np.ndarray, state_error_deg: np.ndarray | None, split: int,
                   state_tol_deg: float, min_fraction: float = 0.25) -> np.ndarray:
    """Parts (1..split) each interval is split into: ceil(I_k / tau) for the excitations' resolution, with
    tau = max I / split, lowered so that at least ``min_fraction`` of the intervals with I_k > 0 are split
    (a round that splits only the one worst interval would make two successive meshes agree while the
    rest of the mesh is never put to the test); and for the states, enough parts that the per-interval
    integration error (deg) falls below ``state_tol_deg`` at the scheme's fourth order,
    ceil((err_k / tol)^(1/4)). The larger of the two."""
    top = float(np.max(indicator)) if len(indicator) else 0.0
    parts = np.ones(len(indicator), int)
    if top > 0:
        tau = top / split
        positive = indicator[indicator > 0]
        if min_fraction > 0 and len(positive):
            tau = min(tau, float(np.quantile(positive, 1.0 - min_fraction)) * (1 - 1e-12))
        parts = np.where(indicator > tau, np.maximum(2, np.ceil(indicator / tau - 1e-9)), 1).astype(int)
    if state_error_deg is not None:
        err = np.nan_to_num(np.asarray(state_error_deg, float), nan=np.inf)  # a failed integration: refine
        need = np.where(err > state_tol_deg, np.ceil(np.minimum(err / state_tol_deg, 1e12) ** 0.25), 1)
        parts = np.maximum(parts, need.astype(int))
    return np.clip(parts, 1, split)


def refined_nodes(nodes: np.ndarray, indicator: np.ndarray, split: int, min_interval_s: float,
                  state_error_deg: np.ndarray | None = None, state_tol_deg: float = np.inf,
                  min_fraction: float = 0.0) -> np.ndarray:
    """New node times: every interval split into ``interval_parts`` equal parts, none shorter than
    ``min_interval_s``; the old nodes stay nodes."""
    return split_nodes(nodes, indicator, split, min_interval_s, state_error_deg, state_tol_deg, min_fraction)[0]


def split_nodes(nodes: np.ndarray, indicator: np.ndarray, split: int, min_interval_s: float,
                state_error_deg: np.ndarray | None = None, state_tol_deg: float = np.inf,
                min_fraction: float = 0.0) -> tuple[np.ndarray, int]:
    """(new node times, number of intervals that asked to be split but are already too short to be
    split at all). While any is blocked, two agreeing meshes prove nothing about those intervals."""
    parts = interval_parts(indicator, state_error_deg, split, state_tol_deg, min_fraction)
    out = [nodes[0]]
    blocked = 0
    for k in range(len(nodes) - 1):
        a, b = nodes[k], nodes[k + 1]
        n = max(1, min(int(parts[k]), int((b - a) / min_interval_s + 1e-9)))
        blocked += int(parts[k] > 1 and n == 1)
        out.extend(a + (b - a) * np.arange(1, n) / n)
        out.append(b)
    return np.array(out), blocked


def refinement_rule(problem: Problem) -> str:
    """How the loop refines (``mesh.convergence.refine_by``): ``auto`` is ``excitations`` for free excitations
    (their switches are what a coarse mesh gets wrong) and ``uniform`` for the spline, whose variables do not
    depend on the mesh (module docstring)."""
    rule = problem.mesh.convergence.refine_by
    if rule != "auto":
        return rule
    return "uniform" if problem.excitation.parameterisation == "spline" else "excitations"


def refined_start(problem: Problem) -> str:
    """Where a refined mesh starts (``mesh.convergence.refined_start``): ``auto`` is the previous mesh's optimum
    carried over (``previous``) for free excitations and the default guess (``default``) for the spline. On the
    spline every refinement moves the activations right after the delay, and from a carried start Ipopt's barrier
    falls to its floor before the iterate has moved there, then creeps (benchmarks/README.md)."""
    start = problem.mesh.convergence.refined_start
    if start != "auto":
        return start
    return "default" if problem.excitation.parameterisation == "spline" else "previous"


def next_mesh(sol, conv, rule: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(indicator per interval, the refined mesh's nodes, intervals that asked to be split but are at
    ``min_interval_s``) by ``rule`` (``refinement_rule``): ``excitations`` (the excitation indicator and the
    states' per-interval test), ``states`` (the per-interval integration error alone, deg, as the indicator: the
    worst intervals split up to ``split``-fold, at least ``min_refined_fraction`` of them) or ``uniform`` (every
    interval halved)."""
    from colloc_balance.verify.simulate import interval_check

    nodes = sol.ocp.nodes
    if rule == "uniform":
        indicator = np.diff(nodes)
        halves = np.full(len(indicator), 2)
        halves[indicator < 2 * conv.min_interval_s] = 1
        new = np.sort(np.r_[nodes, 0.5 * (nodes[:-1] + nodes[1:])[halves == 2]])
        return indicator, new, int(np.sum(halves == 1))
    if rule == "states":
        indicator = np.asarray(interval_check(sol), float)
        failed = ~np.isfinite(indicator)  # an interval whose integration failed: refined like the worst
        indicator[failed] = 10 * np.max(indicator[~failed], initial=1.0)
        new, blocked = split_nodes(nodes, indicator, conv.split, conv.min_interval_s, None, np.inf,
                                   conv.min_refined_fraction)
        return indicator, new, blocked
    indicator = interval_indicator(sol)
    new, blocked = split_nodes(nodes, indicator, conv.split, conv.min_interval_s, interval_check(sol),
                               conv.state_tol_deg, conv.min_refined_fraction)
    return indicator, new, blocked


def _parts_of(nodes: np.ndarray, new_nodes: np.ndarray) -> np.ndarray:
    """Intervals of ``new_nodes`` inside each interval of ``nodes`` (the old nodes are nodes of the new mesh)."""
    return np.array([int(np.sum((new_nodes > a + 1e-12) & (new_nodes < b - 1e-12))) + 1
                     for a, b in zip(nodes[:-1], nodes[1:])])


def cap_refinement(nodes: np.ndarray, new_nodes: np.ndarray, indicator: np.ndarray,
                   max_intervals: int) -> tuple[np.ndarray, int]:
    """The refinement ``nodes`` -> ``new_nodes`` cut down to at most ``max_intervals`` intervals: the old intervals
    keep their split in order of need (the parts they asked for, then ``indicator``), the last one granted gets what
    is left, the rest stay whole. Returns (node times, number of intervals whose split was cut or dropped)."""
    parts = _parts_of(nodes, new_nodes)
    if parts.sum() <= max_intervals:
        return new_nodes, 0
    budget = max(0, max_intervals - (len(nodes) - 1))
    granted = np.ones_like(parts)
    for k in np.lexsort((-np.asarray(indicator, float), -parts)):  # most parts first, then the larger indicator
        if parts[k] == 1 or budget == 0:
            continue
        granted[k] = 1 + min(parts[k] - 1, budget)
        budget -= granted[k] - 1
    out = [nodes[0]]
    for a, b, n in zip(nodes[:-1], nodes[1:], granted):
        out.extend(a + (b - a) * np.arange(1, n) / n)
        out.append(b)
    return np.array(out), int(np.sum(granted < parts))


def _split_share(parts: np.ndarray, indicator: np.ndarray) -> float:
    """Share of the intervals with a positive indicator that a round split."""
    pointed = np.asarray(indicator) > 0
    return float(np.sum((parts > 1) & pointed) / np.sum(pointed)) if pointed.any() else 1.0


# ----------------------------------------------------------------------------- carrying a solution over

def _point_weights(ocp) -> np.ndarray:
    """Quadrature weight (s) of every collocation point over the window."""
    return ocp.scheme.quadrature_weights(ocp.nodes, ocp.problem.t_start_s, ocp.problem.t_end_s)


def _node_weights(nodes: np.ndarray) -> np.ndarray:
    h = np.diff(nodes)
    return np.r_[h[0] / 2, (h[:-1] + h[1:]) / 2, h[-1] / 2]


def _carry_density(t_old, v_old, w_old, t_new, w_new, keep_ends: bool = True) -> np.ndarray:
    """Rows of point-wise multipliers ``v_old`` (rows x len(t_old)) at the new times: divided by their
    quadrature weights, interpolated linearly in time, multiplied by the new weights. The first and last
    column (initial state, end bounds) are not integrals and are carried as they are; their neighbours'
    densities stand in for them in the interpolation (their own would leak into the new points beside them)."""
    dens = v_old / np.where(w_old > 0, w_old, 1.0)
    if keep_ends and dens.shape[1] > 2:
        dens[:, 0], dens[:, -1] = dens[:, 1], dens[:, -2]
    out = np.vstack([np.interp(t_new, t_old, r) for r in dens]) * w_new
    if keep_ends:
        out[:, 0], out[:, -1] = v_old[:, 0], v_old[:, -1]
    return out


def carry_over(sol, new_ocp) -> Guess:
    """The optimum ``sol`` as a primal-dual start of ``new_ocp`` (same problem, another mesh)."""
    from colloc_balance.verify.simulate import excitation_function
    from colloc_balance.verify.stabilised import reference_interpolant

    old = sol.ocp
    spline = old.knot_times is not None  # the knots do not depend on the mesh: carried as they are
    lay, t_new = new_ocp.layout, new_ocp.times
    x = np.asarray(reference_interpolant(sol)(t_new))
    u = np.vstack([np.interp(t_new, sol.times, row) for row in sol.controls])
    if spline and not new_ocp.model.is_3d:
        lo_x, hi_x = (np.asarray(lay.split(b)[0]) * new_ocp.x_scale[:, None] for b in (new_ocp.lbw, new_ocp.ubw))
        x = np.clip(x, lo_x, hi_x)  # the controls must fit the states the start will hold
        u = _consistent_controls(new_ocp, x, u, excitation_function(sol))
    free_new = free_node_columns(new_ocp)
    _, _, e_old, e_const = old.layout.split(sol.w)
    if spline:
        e = _spline_start(sol, new_ocp, np.asarray(e_old))
    else:
        e_of_t = excitation_function(sol)
        e = np.column_stack([e_of_t(new_ocp.nodes[k]) for k in free_new])
        if new_ocp.excitation_map is not None and new_ocp.excitation_map.shape[0] != new_ocp.excitation_map.shape[1]:
            e = e[np.argmax(new_ocp.excitation_map, axis=0)]
    lo, hi = new_ocp.lbw, new_ocp.ubw
    gains = np.asarray(old.layout.gains(sol.w))  # feedback gains: constant in time, carried as they are
    sensed = np.vstack([np.interp(t_new, sol.times, r) for r in np.asarray(old.layout.sensed(sol.w))]) \
        if lay.n_sensed else None
    feedforward = None
    if lay.n_feedforward:  # linear between nodes, 0 at the delay's end: its values at the new nodes
        from colloc_balance.verify.policy import feedforward_at

        f_of_t = feedforward_at(sol)
        feedforward = np.column_stack([f_of_t(new_ocp.nodes[k]) for k in free_new])
    w = np.clip(lay.pack(x / new_ocp.x_scale[:, None], u / new_ocp.u_scale[:, None], e, np.asarray(e_const), gains,
                         sensed, feedforward), lo, hi)

    # bound multipliers: X and U point-wise, E node-wise, e_const as it is
    wp_old, wp_new = _point_weights(old), _point_weights(new_ocp)
    lx, lu, le, lc = old.layout.split(sol.lam_x)
    lx_new = _carry_density(sol.times, np.asarray(lx), wp_old, t_new, wp_new)
    lu_new = _carry_density(sol.times, np.asarray(lu), wp_old, t_new, wp_new)
    if spline:  # the coefficients' as they are, the points' own excitations' (if any) as densities
        n_c = len(old.knot_times) - 1
        le = np.asarray(le)
        (_, t_old, w_old), (_, t_new_sp, w_new_sp) = _spline_points(old), _spline_points(new_ocp)
        le_new = np.hstack([le[:, :n_c], _carry_density(t_old, le[:, n_c:], w_old, t_new_sp, w_new_sp, False)])
    else:
        free_old = free_node_columns(old)
        wn_old, wn_new = _node_weights(old.nodes)[free_old], _node_weights(new_ocp.nodes)[free_new]
        le_new = _carry_density(old.nodes[free_old], np.asarray(le), wn_old, new_ocp.nodes[free_new], wn_new, False)
    lf_new = None
    if lay.n_feedforward:
        lf_new = _carry_density(old.nodes[free_old], np.asarray(old.layout.feedforward(sol.lam_x)), wn_old,
                                new_ocp.nodes[free_new], wn_new, False)
    lam_x = lay.pack(lx_new, lu_new, le_new, np.asarray(lc), np.asarray(old.layout.gains(sol.lam_x)),
                     np.zeros(lay.n_sensed), lf_new)  # the sensed signals have no bounds

    # constraint multipliers: defects are costates (Simpson) or scale with h (Hermite); eq/ineq point-wise
    lam_g = _carry_constraint_multipliers(sol, new_ocp, wp_old, wp_new)
    return Guess(w, lam_g, lam_x)


def _spline_start(sol, new_ocp, e_old: np.ndarray) -> np.ndarray:
    """The spline's excitation variables of ``new_ocp`` from the old ones: the coefficients as they are (they do
    not depend on the mesh), then the points' own excitations: the spline at the new points."""
    from colloc_balance.transcription.spline import design_matrix

    knots = new_ocp.knot_times
    coef = e_old[:, :len(knots) - 1]
    rep = np.argmax(new_ocp.excitation_map, axis=0)
    values = np.hstack([sol.excitations[rep, :1], coef]) @ design_matrix(knots, _spline_points(new_ocp)[1]).T
    return np.hstack([coef, values])


def _consistent_controls(ocp, x: np.ndarray, u: np.ndarray, e_of_t) -> np.ndarray:
    """The controls (physical, n_u x points) with which every point's own rows hold at the carried states ``x``:
    joint accelerations and tendon-force rates from the explicit dynamics under the same excitations e(t)
    (sagittal models: no feet multipliers). Interpolated linearly instead, they leave the inverse-dynamics and
    contraction residuals of the new points well off zero where the motion is fast, and Ipopt, started at a
    small barrier parameter, then crawls (benchmarks/README.md)."""
    from colloc_balance.verify.simulate import explicit_numeric

    f, _ = explicit_numeric(ocp)
    out = u.copy()
    for j, t in enumerate(ocp.times):
        xdot = f(x[:, j], e_of_t(t), ocp.platform[:, j])
        out[ocp.control_rows.qdd, j] = xdot[ocp.rows.qd]
        if ocp.elastic:
            out[ocp.control_rows.dft, j] = xdot[ocp.rows.ft]
    return out


def _carry_constraint_multipliers(sol, new_ocp, wp_old, wp_new) -> np.ndarray:
    """The constraint multipliers of ``sol`` for ``new_ocp``; the end criteria's rows (one point, not integrals)
    as they are."""
    n_end_old, n_end_new = sol.ocp.n_end_rows, new_ocp.n_end_rows
    lam = np.asarray(sol.lam_g)
    body = _carry_body_multipliers(sol, lam[:len(lam) - n_end_old], new_ocp, wp_old, wp_new)
    end = lam[len(lam) - n_end_old:] if n_end_old == n_end_new else np.zeros(n_end_new)
    return np.concatenate([body, end])


def _carry_body_multipliers(sol, lam_g: np.ndarray, new_ocp, wp_old, wp_new) -> np.ndarray:
    old = sol.ocp
    n_x = old.layout.n_x
    n_int_old = len(old.nodes) - 1
    mid_old = 0.5 * (old.nodes[:-1] + old.nodes[1:])
    mid_new = 0.5 * (new_ocp.nodes[:-1] + new_ocp.nodes[1:])
    h_old, h_new = np.diff(old.nodes), np.diff(new_ocp.nodes)
    n_law_old, n_law_new = old.n_law_rows + old.n_sense_rows, new_ocp.n_law_rows + new_ocp.n_sense_rows
    lg = lam_g[:len(lam_g) - n_law_old]
    law_parts = []
    if n_law_old and n_law_new:  # the feedback rows: the sensed signals per point, the law per free node
        tail = lam_g[len(lam_g) - n_law_old:]
        sense = tail[:old.n_sense_rows].reshape(len(sol.times), -1).T
        law_parts = [_carry_density(sol.times, sense, wp_old, new_ocp.times, wp_new, False).T.ravel()]
        free_old, free_new = free_node_columns(old), free_node_columns(new_ocp)
        block = tail[old.n_sense_rows:].reshape(len(free_old), -1).T
        law_parts.append(_carry_density(old.nodes[free_old], block, _node_weights(old.nodes)[free_old],
                                        new_ocp.nodes[free_new], _node_weights(new_ocp.nodes)[free_new],
                                        False).T.ravel())
    elif n_law_new:
        law_parts = [np.zeros(n_law_new)]
    pos = 0
    parts = []
    n_def = 2 if old.scheme.name == "hermite-simpson" else 1
    for j in range(n_def):
        block = lg[pos:pos + n_x * n_int_old].reshape(n_int_old, n_x).T
        pos += n_x * n_int_old
        if j == 0:
            new = np.vstack([np.interp(mid_new, mid_old, r) for r in block])
        else:
            new = np.vstack([np.interp(mid_new, mid_old, r) for r in block / h_old]) * h_new
        parts.append(new.T.ravel())
    n_pts_old, n_pts_new = len(old.times), len(new_ocp.times)
    rest = lg[pos:]
    n_g_new = len(new_ocp.lbg) - new_ocp.n_end_rows - n_law_new - sum(len(p) for p in parts)
    # after the per-point eq and ineq rows (the same counts per point on both meshes): the spline's rows at every
    # point after the delay, then the static start's rows (free_constant)
    (n_sp, t_sp_old, w_sp_old), (_, t_sp_new, w_sp_new) = _spline_points(old), _spline_points(new_ocp)
    n_static = old.model.n_muscles if old.layout.free_constant else 0
    n_tail_old, n_tail_new = n_sp * len(t_sp_old) + n_static, n_sp * len(t_sp_new) + n_static
    per_point = (len(rest) - n_tail_old) / n_pts_old
    if per_point != int(per_point) or n_g_new != int(per_point) * n_pts_new + n_tail_new:
        return np.concatenate(parts + [np.zeros(n_g_new)] + law_parts)  # a layout not known here: from zero
    per_point = int(per_point)
    n_eq = new_ocp.outputs.size1_out(6)
    eq = rest[:n_eq * n_pts_old].reshape(n_pts_old, n_eq).T
    ineq = rest[n_eq * n_pts_old:per_point * n_pts_old].reshape(n_pts_old, per_point - n_eq).T
    for block in (eq, ineq):
        parts.append(_carry_density(sol.times, block, wp_old, new_ocp.times, wp_new, False).T.ravel())
    if n_sp:  # point-wise rows: multipliers that scale with the point's weight, carried as densities
        block = rest[per_point * n_pts_old:per_point * n_pts_old + n_sp * len(t_sp_old)].reshape(len(t_sp_old), n_sp).T
        parts.append(_carry_density(t_sp_old, block, w_sp_old, t_sp_new, w_sp_new, False).T.ravel())
    parts.append(rest[len(rest) - n_static:])
    return np.concatenate(parts + law_parts)


def _spline_points(ocp) -> tuple[int, np.ndarray, np.ndarray]:
    """(rows per point, times s, quadrature weights s) of the spline's rows and excitation variables: every point
    after the delay; (0, empty, empty) without a spline."""
    if ocp.knot_times is None:
        return 0, np.zeros(0), np.zeros(0)
    after = ocp.times > ocp.problem.t_start_s + ocp.problem.delay.duration_s + 1e-12
    return ocp.layout.n_m, ocp.times[after], _point_weights(ocp)[after]


# ----------------------------------------------------------------------------- the loop

def agreement(prev: dict, cur: dict, conv) -> tuple[bool, dict]:
    """(agree, differences) of two meshes' objective (relative) and peaks (deg | cm)."""
    d_obj = abs(cur["objective"] - prev["objective"]) / max(abs(cur["objective"]), 1e-12)
    d_peaks = {k: abs(cur["peaks"][k] - prev["peaks"][k]) for k in PEAK_KEYS}
    ok = d_obj <= conv.objective_rel_tol and all(
        v <= (conv.peak_cm_tol if k == "com_cm" else conv.peak_deg_tol) for k, v in d_peaks.items())
    return ok, {"objective_rel": d_obj, **{f"{k}": v for k, v in d_peaks.items()}}


def extrapolate(values: list[float], intervals: list[int]) -> dict:
    """Estimated limit, observed order (in the interval count) and remaining error of the last value of
    a sequence that converges geometrically: Aitken's extrapolation of the last three values. None where
    the last differences do not shrink (not yet in the asymptotic range) or fewer than 3 values."""
    if len(values) < 3:
        return {"limit": None, "order": None, "remaining_error": None}
    v0, v1, v2 = values[-3:]
    d1, d2 = v1 - v0, v2 - v1
    if d1 == 0 or d2 == 0:
        return {"limit": float(v2), "order": None, "remaining_error": 0.0}
    rho = d2 / d1
    if not 0 < rho < 1:
        return {"limit": None, "order": None, "remaining_error": None}
    limit = v2 + d2 * rho / (1 - rho)
    n0, n1, n2 = intervals[-3:]
    order = math.log(rho) / math.log(n1 / n2) if n2 != n1 and n1 != n0 else None
    return {"limit": float(limit), "order": None if order is None else float(order),
            "remaining_error": float(abs(limit - v2))}


def mesh_totals(sol) -> tuple[int, float]:
    """(iterations, wall time s) of a solution summed over every mesh its convergence loop solved (its
    own when there was none)."""
    if sol.mesh_convergence is None:
        return sol.iterations, sol.wall_time_s
    hist = sol.mesh_convergence["history"]
    return int(sum(r["iterations"] for r in hist)), float(sum(r["wall_time_s"] for r in hist))


def mesh_record(sol, peaks: dict, refined: list, wall_s: float, start: str) -> dict:
    h = np.diff(sol.ocp.nodes)
    return {"intervals": int(len(h)), "refined": refined, "objective": float(sol.objective), "peaks": peaks,
            "iterations": int(sol.iterations), "wall_time_s": float(wall_s), "status": sol.status,
            "success": bool(sol.success), "min_interval_s": float(h.min()), "max_interval_s": float(h.max()),
            "start": start, "nodes_s": [float(t) for t in sol.ocp.nodes]}


def _refined_regions(old_nodes: np.ndarray, new_nodes: np.ndarray) -> list[dict]:
    """Where a refinement split intervals: [{from_s, to_s, intervals_before, intervals_after}], merged runs."""
    out: list[dict] = []
    for a, b, n in zip(old_nodes[:-1], old_nodes[1:], _parts_of(old_nodes, new_nodes)):
        n = int(n)
        if n == 1:
            continue
        if out and abs(out[-1]["to_s"] - a) < 1e-12:
            out[-1]["to_s"] = float(b)
            out[-1]["intervals_before"] += 1
            out[-1]["intervals_after"] += n
        else:
            out.append({"from_s": float(a), "to_s": float(b), "intervals_before": 1, "intervals_after": n})
    return out


def solve_converged(problem: Problem, guess=None, print_level: int | None = None, log=print,
                    label: str | None = None, start_solution=None, checkpoint=None):
    """Solve ``problem`` and refine its mesh until two successive meshes agree (``mesh.convergence``).

    The first mesh is the problem's, or that of ``guess`` (a Solution of the same problem, e.g. another
    weighting's converged optimum), which then warm-starts it on exactly its nodes; or ``start_solution``,
    an already solved first mesh (the best of a sweep's starts) from which the loop goes on. Returns the
    final mesh's solution with ``mesh_convergence`` set (every mesh solved, the verdict, the estimated
    limits).

    ``checkpoint`` (a ``checkpoint.Checkpoint``): every mesh solved is saved there, and a loop that was
    interrupted resumes from the last one saved (``guess`` and ``start_solution`` are then not used)."""
    from colloc_balance.solver.ipopt import start_for

    guess, start_solution = start_for(problem, guess), start_for(problem, start_solution)
    conv = problem.mesh.convergence
    sol, history, resumed_after, ended = _first_mesh(problem, guess, print_level, log, label, start_solution,
                                                     checkpoint)
    converged, reason = (checkpoint.final["converged"], checkpoint.final["reason"]) if ended else (False, "")
    while not ended:
        if checkpoint is not None and len(history) - 1 != resumed_after:  # (the mesh resumed from is saved already)
            checkpoint.save_mesh(sol, history)  # the loop goes on from here: what a resumed loop needs
        if not sol.success:
            reason = f"the solve on {history[-1]['intervals']} intervals failed ({sol.status})"
            break
        if len(history) > conv.max_rounds:
            reason = f"{conv.max_rounds} refinements (max_rounds) without agreement"
            break
        nodes, indicator, blocked, capped, reason = _next_nodes(sol, problem, log)
        if reason:
            break
        previous_nodes = sol.ocp.nodes
        sol, record = _solve_refined(problem, sol, nodes, print_level, log)
        ok, diffs = agreement(history[-1], record, conv)
        record.update(difference_to_previous=diffs, blocked_intervals=blocked,
                      **({"capped_intervals": capped} if capped else {}))
        history.append(record)
        log(_round_line(record, diffs) + (f"; {blocked} interval(s) at min_interval_s not split" if blocked else ""))
        if ok and sol.success:
            reason = _why_agreement_does_not_count(previous_nodes, nodes, indicator, capped, blocked, conv)
            converged = not reason
            break
    if checkpoint is not None:
        checkpoint.save_final(converged, reason, history)
    sol.mesh_convergence = {**convergence_record(problem, history, converged, reason), "history": history}
    if resumed_after is not None:
        sol.mesh_convergence["resumed_after_mesh"] = resumed_after
    return sol


def _first_mesh(problem: Problem, guess, print_level, log, label, start_solution, checkpoint) -> tuple:
    """(solution, mesh history, index of the mesh resumed after or None, whether the loop had ended already): the
    loop's first mesh solved (or given), or the checkpoint's last mesh when there is one."""
    from colloc_balance.transcription.outcomes import peaks
    from colloc_balance.solver.ipopt import solve_on_mesh

    if checkpoint is not None and checkpoint.has_mesh:
        ended = checkpoint.final is not None  # the loop had ended; only its result was not written
        log(checkpoint.describe())
        sol, history = checkpoint.last_solution(problem), checkpoint.history
        if not ended:  # the next mesh is compared with this one: its peaks as this version defines them
            history[-1] = {**history[-1], "peaks": peaks(sol)}
        for rec in history:
            log(_round_line(rec, rec.get("difference_to_previous")))
        return sol, history, len(history) - 1, ended
    t = time.perf_counter()
    if start_solution is not None:
        sol = start_solution
    else:
        first = problem
        if guess is not None and not np.array_equal(guess.ocp.nodes, own_nodes(problem)):
            first = problem.with_nodes(guess.ocp.nodes)  # start on the guess's own mesh
        sol = solve_on_mesh(first, guess=guess, print_level=print_level)
    label = label or ("default guess" if guess is None else "given guess")
    history = [mesh_record(sol, peaks(sol), [], sol.wall_time_s if start_solution is not None
                           else time.perf_counter() - t, label)]
    log(_round_line(history[-1], None))
    return sol, history, None, False


def _next_nodes(sol, problem: Problem, log) -> tuple:
    """(next mesh's nodes, the indicator per interval, intervals at min_interval_s not split, intervals capped by
    max_intervals, the reason the loop must stop here or ""): the refinement rule's next mesh, within the cap."""
    conv = problem.mesh.convergence
    indicator, nodes, blocked = next_mesh(sol, conv, refinement_rule(problem))
    capped = 0
    if len(nodes) - 1 > conv.max_intervals:  # split the neediest intervals only, up to the cap
        asked = len(nodes) - 1
        nodes, capped = cap_refinement(sol.ocp.nodes, nodes, indicator, conv.max_intervals)
        if len(nodes) == len(sol.ocp.nodes):
            return nodes, indicator, blocked, capped, (f"the mesh has max_intervals ({conv.max_intervals}) intervals "
                                                       f"and the next one would have {asked}")
        log(f"mesh: the refinement asked for {asked} intervals; {capped} interval(s) split less or not at all to "
            f"stay within max_intervals ({conv.max_intervals})")
    if len(nodes) == len(sol.ocp.nodes):
        return nodes, indicator, blocked, capped, "no interval left to refine (min_interval_s reached where the " \
                                                  "indicator points)"
    return nodes, indicator, blocked, capped, ""


def _solve_refined(problem: Problem, sol, nodes: np.ndarray, print_level, log) -> tuple:
    """(solution, mesh record) of the refined mesh ``nodes``, from the start ``refined_start`` chooses; a carried
    start that fails is solved again from the default guess, and one that rose above the previous mesh's objective
    too (``retry_on_rise``); the record sums what every start cost."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.transcription.outcomes import peaks
    from colloc_balance.solver.ipopt import Solver

    conv = problem.mesh.convergence
    t = time.perf_counter()
    new_problem = problem.with_nodes(nodes)
    ocp = build_ocp(new_problem)
    start = refined_start(problem)
    if start in ("default", "primal"):  # Ipopt's cold barrier, from the default guess or the carried point
        new = Solver(ocp, print_level=print_level).solve(new_problem,
                                                        carry_over(sol, ocp) if start == "primal" else None)
    else:
        new = Solver(ocp, warm=True, print_level=print_level, mu_init=conv.warm_mu_init).solve(
            new_problem, carry_over(sol, ocp))
    label = {"default": "default guess", "primal": "previous mesh, primal"}.get(start, "previous mesh")
    record = mesh_record(new, peaks(new), _refined_regions(sol.ocp.nodes, nodes), time.perf_counter() - t, label)
    if not new.success and record["start"].startswith("previous mesh"):  # once more from the default guess
        t = time.perf_counter()
        new = Solver(ocp, print_level=print_level).solve(new_problem)
        failed = {"start": record["start"], "status": record["status"], "iterations": record["iterations"],
                  "wall_time_s": record["wall_time_s"]}
        record = {**mesh_record(new, peaks(new), record["refined"], time.perf_counter() - t,
                                "default guess"), "failed_start": failed}
        record["iterations"] += failed["iterations"]  # the mesh cost both solves
        record["wall_time_s"] += failed["wall_time_s"]
    previous_objective = sol.objective
    rose = new.objective > previous_objective * (1 + conv.objective_rel_tol)
    if new.success and conv.retry_on_rise and record["start"] == "previous mesh" and rose:
        new, record = _cold_if_lower(new, record, ocp, new_problem, print_level, previous_objective, log)
    return new, record


def _why_agreement_does_not_count(previous_nodes, nodes, indicator, capped: int, blocked: int, conv) -> str:
    """"" when two agreeing meshes converge the loop; else why their agreement says too little: max_intervals let
    too few of the intervals the indicator points at be split, or some of those are at min_interval_s."""
    split_share = _split_share(_parts_of(previous_nodes, nodes), indicator) if capped else 1.0
    if split_share < conv.min_refined_fraction:  # too few intervals put to the test for the agreement to count
        return (f"the last two meshes agree, but max_intervals ({conv.max_intervals}) let the last round "
                f"split only {100 * split_share:.0f} % of the intervals the indicator points at (less than "
                f"min_refined_fraction, {100 * conv.min_refined_fraction:.0f} %)")
    if blocked and not conv.resolved_at_min_interval:  # the agreement says nothing about those intervals
        return (f"the last two meshes agree, but {blocked} interval(s) that the indicator points at are "
                f"already at min_interval_s ({1e3 * conv.min_interval_s:g} ms) and could not be tested")
    return ""


def _cold_if_lower(new, record: dict, ocp, new_problem: Problem, print_level, previous_objective: float, log):
    """A refined mesh whose optimum from the previous mesh's start lies above the previous mesh's objective
    (beyond the tolerance) most likely slid into another basin: solve the same mesh from the default guess
    too and keep the lower optimum. Both starts are recorded (``other_start``) and their cost summed."""
    from colloc_balance.solver.ipopt import Solver
    from colloc_balance.transcription.outcomes import peaks

    log(f"    the objective rose {100 * (new.objective / previous_objective - 1):.2f} % above the previous mesh's: "
        "solving this mesh from the default guess too")
    t = time.perf_counter()
    cold = Solver(ocp, print_level=print_level).solve(new_problem)
    wall = time.perf_counter() - t
    cold_rec = mesh_record(cold, peaks(cold), record["refined"], wall, "default guess")
    keep_cold = cold.success and cold.objective < new.objective
    kept, other = (cold_rec, record) if keep_cold else (record, cold_rec)
    kept = {**kept, "other_start": {k: other[k] for k in ("start", "status", "objective", "peaks", "iterations",
                                                          "wall_time_s")}}
    kept["iterations"] = record["iterations"] + cold_rec["iterations"]  # the mesh cost both solves
    kept["wall_time_s"] = record["wall_time_s"] + cold_rec["wall_time_s"]
    return (cold if keep_cold else new), kept


def own_nodes(problem: Problem) -> np.ndarray:
    """The node times (s) of a problem's own mesh."""
    from colloc_balance.transcription.mesh import collocation_mesh
    from colloc_balance.transcription.schemes import SCHEMES

    return collocation_mesh(problem, SCHEMES[problem.mesh.scheme]).nodes


def convergence_record(problem: Problem, history: list[dict], converged: bool, reason: str) -> dict:
    """summary.json's ``mesh.convergence``: the verdict, the tolerances, the estimated limits."""
    conv = problem.mesh.convergence
    ns = [h["intervals"] for h in history]
    est = {"objective": extrapolate([h["objective"] for h in history], ns)}
    for k in PEAK_KEYS:
        est[k] = extrapolate([h["peaks"][k] for h in history], ns)
    last_diff = history[-1].get("difference_to_previous") or {}
    remaining = {}
    for k in ("objective",) + PEAK_KEYS:
        r = est[k]["remaining_error"]
        # without an extrapolation, the last difference between meshes bounds what is left (order >= 1, the
        # meshes' resolution at least doubling where it matters)
        if r is None and last_diff:
            r = last_diff["objective_rel"] * abs(history[-1]["objective"]) if k == "objective" else last_diff[k]
        remaining[k] = r
    return {"converged": converged, "reason": "" if converged else reason,
            # intervals the indicator pointed at on the last refinement that were already min_interval_s long
            "intervals_at_min_interval": int(history[-1].get("blocked_intervals", 0)),
            "tolerances": {"objective_rel": conv.objective_rel_tol, "peak_deg": conv.peak_deg_tol,
                           "peak_cm": conv.peak_cm_tol},
            "rounds": len(history), "estimate": est, "remaining_error": remaining}


def _round_line(rec: dict, diffs: dict | None) -> str:
    p = rec["peaks"]
    s = (f"mesh {rec['intervals']} intervals (h {1e3 * rec['min_interval_s']:.2f}-{1e3 * rec['max_interval_s']:.1f} ms): "
         f"{rec['status']}, {rec['iterations']} it, {rec['wall_time_s']:.1f} s, objective {rec['objective']:.6g}, "
         f"CoM {p['com_cm']:.3f} cm, trunk {p['trunk_deg']:.2f}, hip {p['hip_flexion_deg']:.2f}, "
         f"knee {p['knee_flexion_deg']:.2f} deg")
    if diffs:
        worst = max((v for k, v in diffs.items() if k not in ("objective_rel", "com_cm")), default=0.0)
        s += (f"; change {100 * diffs['objective_rel']:.2f} %, peaks <= {worst:.3f} deg, "
              f"CoM {diffs['com_cm']:.3f} cm")
    return s
