"""Where a mesh is refined: the per-interval indicator (the excitations' resolution, the states' integration
error), how many parts each interval is split into, the cap on the mesh size, and the rule and start a problem
asks for (see ``refinement`` for why)."""
from __future__ import annotations


import numpy as np

from colloc_balance.problem.problem import Problem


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
    carried over (``previous``), its objective scaled as from the default guess (``refinement.solve_from_carried``),
    on every model. Under the spline the coefficients do not depend on the mesh, and the carried start is within
    the mesh's error of the refined optimum; scaled at the carried point instead, Ipopt traded the objective for
    feasibility and crept. On the 3D model the carried start crept until its spline was projected back into the
    excitation bounds at the new points (``carry_over.spline_within_bounds``; benchmarks/README.md)."""
    start = problem.mesh.convergence.refined_start
    return "previous" if start == "auto" else start


def resumable_without_vectors(problem: Problem) -> bool:
    """True when the loop's next mesh depends on the last mesh's nodes alone (every interval halved), so a
    checkpoint without the last mesh's vectors can be resumed: the next mesh then starts from the default guess."""
    return refinement_rule(problem) == "uniform"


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


def parts_of(nodes: np.ndarray, new_nodes: np.ndarray) -> np.ndarray:
    """Intervals of ``new_nodes`` inside each interval of ``nodes`` (the old nodes are nodes of the new mesh)."""
    return np.array([int(np.sum((new_nodes > a + 1e-12) & (new_nodes < b - 1e-12))) + 1
                     for a, b in zip(nodes[:-1], nodes[1:])])


def cap_refinement(nodes: np.ndarray, new_nodes: np.ndarray, indicator: np.ndarray,
                   max_intervals: int) -> tuple[np.ndarray, int]:
    """The refinement ``nodes`` -> ``new_nodes`` cut down to at most ``max_intervals`` intervals: the old intervals
    keep their split in order of need (the parts they asked for, then ``indicator``), the last one granted gets what
    is left, the rest stay whole. Returns (node times, number of intervals whose split was cut or dropped)."""
    parts = parts_of(nodes, new_nodes)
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


def split_share(parts: np.ndarray, indicator: np.ndarray) -> float:
    """Share of the intervals with a positive indicator that a round split."""
    pointed = np.asarray(indicator) > 0
    return float(np.sum((parts > 1) & pointed) / np.sum(pointed)) if pointed.any() else 1.0


def refined_regions(old_nodes: np.ndarray, new_nodes: np.ndarray) -> list[dict]:
    """Where a refinement split intervals: [{from_s, to_s, intervals_before, intervals_after}], merged runs."""
    out: list[dict] = []
    for a, b, n in zip(old_nodes[:-1], old_nodes[1:], parts_of(old_nodes, new_nodes)):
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
