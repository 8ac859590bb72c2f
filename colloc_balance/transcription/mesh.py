"""The collocation mesh: nodes, collocation points (s) and the platform motion at the points."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colloc_balance.problem.problem import Problem
from colloc_balance.transcription.schemes import mesh_nodes


@dataclass
class CollocationMesh:
    """Mesh nodes and collocation points (s) and the platform motion at the points."""

    nodes: np.ndarray
    times: np.ndarray
    h: np.ndarray
    platform: np.ndarray  # 3 x n_pts: position (m), velocity (m/s), acceleration (m/s^2)
    t_delay: float


def collocation_mesh(problem: Problem, scheme) -> CollocationMesh:
    """Piecewise-uniform nodes with the delay end, the terminal window and the edges of the
    ``mesh.refine`` regions as breakpoints; a region's share of the intervals is its length times
    its factor."""
    t0, t1 = problem.t_start_s, problem.t_end_s
    t_delay = t0 + problem.delay.duration_s
    refine = problem.mesh.refine
    breakpoints = sorted({t0, t_delay, problem.terminal_window_s[0], t1} | {t for a, b, _ in refine for t in (a, b)})
    mids = 0.5 * (np.array(breakpoints[:-1]) + np.array(breakpoints[1:]))
    density = [max([f for a, b, f in refine if a <= m <= b], default=1.0) for m in mids]
    if problem.mesh.nodes_s is not None:
        nodes = np.asarray(problem.mesh.nodes_s, float)
        missing = [t for t in (t0, t_delay, problem.terminal_window_s[0], t1) if np.min(np.abs(nodes - t)) > 1e-9]
        if missing or np.any(np.diff(nodes) <= 0) or abs(nodes[0] - t0) > 1e-12 or abs(nodes[-1] - t1) > 1e-12:
            raise ValueError(f"{problem.file}: explicit mesh nodes must increase from {t0} to {t1} s and hold the "
                             f"delay end and the terminal window start (missing {missing})")
    else:
        nodes = mesh_nodes(breakpoints, problem.mesh.intervals, density)
    times = scheme.point_times(nodes)
    return CollocationMesh(nodes, times, np.diff(nodes), np.vstack(problem.perturbation.evaluate(times)), t_delay)
