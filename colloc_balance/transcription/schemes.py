"""Direct-collocation schemes and the time mesh.

The mesh is piecewise uniform with breakpoints at the window start, the end of the neural
delay, the start of the terminal window and the window end, so every phase boundary is a
mesh node. A scheme says where its collocation points are, how states are tied together
(defects), and how to integrate a sampled function (quadrature weights matching the
scheme's own accuracy).

Point layout (the columns of the state/control matrices):
  hermite-simpson  2N + 1 points: node k at column 2k, midpoint of interval k at 2k + 1
  trapezoidal      N + 1 points: node k at column k
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


def mesh_nodes(breakpoints: list[float], intervals: int, density: list[float] | None = None) -> np.ndarray:
    """Node times (s): ``intervals`` distributed over the segments by length x ``density`` (one
    factor per segment, 1 by default), >= 1 each; uniform within a segment."""
    bp = np.asarray(breakpoints, float)
    lengths = np.diff(bp)
    if np.any(lengths <= 0):
        raise ValueError(f"mesh breakpoints must increase: {breakpoints}")
    if density is not None:
        lengths = lengths * np.asarray(density, float)
    counts = np.maximum(1, np.round(intervals * lengths / lengths.sum()).astype(int))
    while counts.sum() > intervals and counts.max() > 1:
        counts[np.argmax(counts)] -= 1
    while counts.sum() < intervals:
        counts[np.argmax(lengths / counts)] += 1
    nodes = [bp[0]]
    for a, b, n in zip(bp[:-1], bp[1:], counts):
        nodes.extend(np.linspace(a, b, n + 1)[1:])
    return np.array(nodes)


@dataclass(frozen=True)
class HermiteSimpson:
    """Separated Hermite-Simpson: midpoint states are variables; two defects per interval."""

    name: str = "hermite-simpson"

    def point_times(self, nodes: np.ndarray) -> np.ndarray:
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        out = np.empty(2 * len(nodes) - 1)
        out[0::2], out[1::2] = nodes, mids
        return out

    def node_columns(self, n_nodes: int) -> np.ndarray:
        return np.arange(0, 2 * n_nodes - 1, 2)

    def defects(self, x, f, h) -> ca.MX:
        """Simpson (x_{k+1} - x_k - h/6 (f_k + 4 f_m + f_{k+1})) and Hermite interpolation
        (x_m - (x_k + x_{k+1})/2 - h/8 (f_k - f_{k+1})) defects, h a row of interval lengths."""
        xk, xm, xk1 = x[:, 0:-1:2], x[:, 1::2], x[:, 2::2]
        fk, fm, fk1 = f[:, 0:-1:2], f[:, 1::2], f[:, 2::2]
        hh = ca.repmat(ca.DM(h).T, x.shape[0], 1)
        simpson = xk1 - xk - hh / 6 * (fk + 4 * fm + fk1)
        hermite = xm - 0.5 * (xk + xk1) - hh / 8 * (fk - fk1)
        return ca.vertcat(ca.vec(simpson), ca.vec(hermite))

    def quadrature_weights(self, nodes: np.ndarray, t_from: float, t_to: float) -> np.ndarray:
        """Simpson weights over the intervals inside [t_from, t_to] (both must be nodes)."""
        w = np.zeros(2 * len(nodes) - 1)
        for k in range(len(nodes) - 1):
            if nodes[k] >= t_from - 1e-12 and nodes[k + 1] <= t_to + 1e-12:
                h = nodes[k + 1] - nodes[k]
                w[2 * k] += h / 6
                w[2 * k + 1] += 4 * h / 6
                w[2 * k + 2] += h / 6
        return w

    def state_interpolant(self, nodes: np.ndarray, x: np.ndarray, f: np.ndarray):
        """The scheme's own continuous state trajectory: on each interval the cubic Hermite
        polynomial through the node states and node derivatives (the separated form's midpoint
        state equals its midpoint value by the Hermite defect). ``x``, ``f``: n x points; returns
        a callable t -> (n,) or (n, len(t))."""
        from scipy.interpolate import CubicHermiteSpline

        cols = self.node_columns(len(nodes))
        return CubicHermiteSpline(nodes, x[:, cols], f[:, cols], axis=1)

    def midpoint_average(self, node_values: ca.MX) -> ca.MX:
        """Values at all points from node values, midpoints the average (piecewise-linear control)."""
        n = node_values.shape[1]
        cols = []
        for k in range(n):
            cols.append(node_values[:, k])
            if k < n - 1:
                cols.append(0.5 * (node_values[:, k] + node_values[:, k + 1]))
        return ca.horzcat(*cols)


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoidal collocation on the nodes."""

    name: str = "trapezoidal"

    def point_times(self, nodes: np.ndarray) -> np.ndarray:
        return nodes.copy()

    def node_columns(self, n_nodes: int) -> np.ndarray:
        return np.arange(n_nodes)

    def defects(self, x, f, h) -> ca.MX:
        hh = ca.repmat(ca.DM(h).T, x.shape[0], 1)
        return ca.vec(x[:, 1:] - x[:, :-1] - hh / 2 * (f[:, 1:] + f[:, :-1]))

    def quadrature_weights(self, nodes: np.ndarray, t_from: float, t_to: float) -> np.ndarray:
        w = np.zeros(len(nodes))
        for k in range(len(nodes) - 1):
            if nodes[k] >= t_from - 1e-12 and nodes[k + 1] <= t_to + 1e-12:
                h = nodes[k + 1] - nodes[k]
                w[k] += h / 2
                w[k + 1] += h / 2
        return w

    def state_interpolant(self, nodes: np.ndarray, x: np.ndarray, f: np.ndarray):
        """The scheme's own continuous state trajectory: on each interval the quadratic with
        x(t_k) = x_k whose derivative is linear from f_k to f_{k+1} (the trapezoidal rule integrates
        it exactly). Returns a callable t -> (n,) or (n, len(t))."""
        from scipy.interpolate import PPoly

        h = np.diff(nodes)
        c = np.stack([(f[:, 1:] - f[:, :-1]) / (2 * h), f[:, :-1], x[:, :-1]])  # 3 x n x N, highest power first
        pp = PPoly(np.transpose(c, (0, 2, 1)), nodes)  # coefficients (3, N, n)
        return lambda t: pp(t).T

    def midpoint_average(self, node_values: ca.MX) -> ca.MX:
        return node_values


SCHEMES = {"hermite-simpson": HermiteSimpson(), "trapezoidal": Trapezoidal()}
