"""The delayed feedback law inside the transcription (``control.mode: delayed_feedback``).

After the neural delay the free excitations are no longer free: at every mesh node t_k after it,

    E[:, k] = e_stand + G @ [ r(+y(t_k - tau) / Y) ; r(-y(t_k - tau) / Y) ]        (one equality row each)

with G >= 0 the gains (NLP variables, constant in time), y the sensed signals relative to quiet
standing and Y their scales (``problem.control``). The excitation bounds stay bounds of E, so the
law is held inside them at every node (a path constraint on the law; linear between nodes, so
everywhere); the rectification makes the lower bound natural (e >= e_stand where G >= 0).

Delayed signals come from the scheme's own representation of the sampled signals: on each
interval the polynomial through its collocation points (Hermite-Simpson: the quadratic through
node, midpoint and node; trapezoidal: the line between the nodes), exact on the points, so exact
on the mesh when tau is a multiple of the (uniform) interval. Before the window start the body
stood still: y = 0. The delayed values are a fixed sparse linear map of the point outputs, so the
law's derivatives are exact like the rest (the glue of ``derivatives``).

The ramp r(z) = 0 (z <= 0), z^2 / (2 w) (0 < z < w), z - w / 2 (z >= w) is C^1 with r(0) = 0 and
r >= 0: quiet standing stays quiet standing and no gain can push an excitation below e_stand.
With ``rectification: none`` there is no ramp: E = e_stand + K @ (y(t_k - tau) / Y) with K signed (one gain per
row and signal), a law linear in the delayed signals with a slope at quiet standing (the ramp's is 0); only the
excitation bounds keep it in range.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.problem.control import SIGNAL_SCALES, Control


def delay_weights(scheme_name: str, nodes: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """W (len(t_query) x points): value at t_query = W @ (values at the collocation points), by the scheme's
    per-interval polynomial; 0 rows before the first node (nothing sensed yet: quiet standing)."""
    hs = scheme_name == "hermite-simpson"
    n_pts = 2 * len(nodes) - 1 if hs else len(nodes)
    out = np.zeros((len(t_query), n_pts))
    for row, t in enumerate(np.asarray(t_query, float)):
        if t < nodes[0] - 1e-12:
            continue
        i = int(np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2))
        a, b = nodes[i], nodes[i + 1]
        s = (min(t, b) - a) / (b - a)
        if hs:  # Lagrange through s = 0, 1/2, 1
            out[row, 2 * i:2 * i + 3] = [(2 * s - 1) * (s - 1), 4 * s * (1 - s), s * (2 * s - 1)]
        else:
            out[row, i:i + 2] = [1 - s, s]
    return out


def ramp(z, width: float):
    """r(z) of the module docstring (CasADi or numpy)."""
    if isinstance(z, (ca.MX, ca.SX, ca.DM)):
        return ca.if_else(z <= 0, 0, ca.if_else(z < width, z * z / (2 * width), z - width / 2))
    z = np.asarray(z, float)
    return np.where(z <= 0, 0.0, np.where(z < width, z * z / (2 * width), z - width / 2))


@dataclass
class FeedbackLaw:
    """What the NLP and its readers need of the law: the gain layout, the delay map, the standing values."""

    control: Control
    tau_s: float
    n_e: int
    e_stand: np.ndarray          # n_e, quiet-standing excitation of the free rows
    theta_stand_rad: float
    node_times_s: np.ndarray     # the free nodes (after the delay), where the law is imposed
    delay_map: np.ndarray        # len(node_times_s) x n_pts (``delay_weights`` at node_times_s - tau)

    @property
    def n_dir(self) -> int:
        """Columns of G: two directions per signal (ramp), one signed column per signal (no rectification)."""
        return len(self.control.signals) * (1 if self.linear else 2)

    @property
    def linear(self) -> bool:
        """``rectification: none``: signed gains, no ramp."""
        return self.control.rectification == "none"

    @property
    def n_gains(self) -> int:
        c = self.control
        return self.n_e * self.n_dir if c.gains == "per_muscle" else c.synergies * (self.n_e + self.n_dir)

    def gain_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the gain variables: G in [0, max_gain] ([-max_gain, max_gain] without rectification);
        synergies: weights in [0, 1], gains as G."""
        c = self.control
        low_gain = -c.max_gain if self.linear else 0.0
        if c.gains == "per_muscle":
            return np.full(self.n_gains, low_gain), np.full(self.n_gains, c.max_gain)
        n_w = c.synergies * self.n_e
        return (np.r_[np.zeros(n_w), np.full(self.n_gains - n_w, low_gain)],
                np.r_[np.ones(n_w), np.full(self.n_gains - n_w, c.max_gain)])

    def gain_guess(self) -> np.ndarray:
        """A start inside the bounds (the law is e_stand for any gains at quiet standing)."""
        c = self.control
        if c.gains == "per_muscle":
            return np.full(self.n_gains, 0.1)
        n_w = c.synergies * self.n_e
        return np.r_[np.full(n_w, 0.5), np.full(self.n_gains - n_w, 0.2)]

    def gain_matrix(self, v):
        """G (n_e x n_dir) from the gain variables (CasADi or numpy); synergies: W @ H."""
        c = self.control
        reshape = ca.reshape if isinstance(v, (ca.MX, ca.SX, ca.DM)) else (lambda a, r, k: np.reshape(a, (r, k), "F"))
        if c.gains == "per_muscle":
            return reshape(v, self.n_e, self.n_dir)
        n_w = c.synergies * self.n_e
        w_m, h = reshape(v[:n_w], self.n_e, c.synergies), reshape(v[n_w:], c.synergies, self.n_dir)
        return ca.mtimes(w_m, h) if isinstance(v, (ca.MX, ca.SX, ca.DM)) else w_m @ h

    def sensed(self, signals):
        """y (n_s x points, SI, relative to quiet standing) from the cost signal rows (x cm, xdot cm/s, xddot
        cm/s^2, theta rad, omega rad/s; ``cost.SIGNALS``)."""
        rows = {"com_displacement": (0, 0.01, 0.0), "com_velocity": (1, 0.01, 0.0),
                "com_acceleration": (2, 0.01, 0.0), "trunk_angle": (3, 1.0, self.theta_stand_rad),
                "trunk_velocity": (4, 1.0, 0.0)}
        parts = [signals[rows[s][0], :] * rows[s][1] - rows[s][2] for s in self.control.signals]
        return ca.vertcat(*parts) if isinstance(signals, (ca.MX, ca.SX, ca.DM)) else np.vstack(parts)

    def directions(self, y_scaled):
        """[r(+z); r(-z)] interleaved per signal (the columns of G), z = y / Y; z itself without rectification."""
        if self.linear:
            return y_scaled
        w = self.control.rectification_width
        parts = []
        for i in range(len(self.control.signals)):
            parts += [ramp(y_scaled[i, :], w), ramp(-y_scaled[i, :], w)]
        return ca.vertcat(*parts) if isinstance(y_scaled, (ca.MX, ca.SX, ca.DM)) else np.vstack(parts)

    def slope_at_standing(self, gains_v) -> np.ndarray:
        """d e / d z at z = 0 (n_e x n_s): the signed gains without rectification, 0 for the ramp (flat there)."""
        g = np.asarray(self.gain_matrix(np.asarray(gains_v, float)))
        return g if self.linear else np.zeros((self.n_e, len(self.control.signals)))

    def scales(self) -> np.ndarray:
        return np.array([SIGNAL_SCALES[s] for s in self.control.signals])

    def delayed(self, at_points):
        """Rows sampled at the points (n x points) read tau earlier at the law's nodes (n x nodes)."""
        if isinstance(at_points, (ca.MX, ca.SX, ca.DM)):
            return ca.mtimes(at_points, ca.DM(self.delay_map.T))
        return at_points @ self.delay_map.T

    def delayed_scaled(self, signals):
        """z = y(t_k - tau) / Y at the law's nodes (n_s x nodes) from the signals at the points."""
        return self.delayed(self.sense_scaled(signals))

    def delayed_scaled_point(self, signals_now: np.ndarray) -> np.ndarray:
        """z = y / Y (n_s,) of one column of cost-signal values (the replay's sensed signals)."""
        return self.sensed(np.asarray(signals_now, float)[:, None])[:, 0] / self.scales()

    def sense_scaled(self, signals):
        """z = y / Y at every point (n_s x points): what the sensed-signal variables are set to."""
        y = self.sensed(signals)
        if isinstance(y, (ca.MX, ca.SX, ca.DM)):
            return y / ca.repmat(ca.DM(self.scales()), 1, y.shape[1])
        return y / self.scales()[:, None]

    def excitation_from_sensed(self, gains_v, sensed_scaled):
        """The law's excitations at its nodes (n_e x nodes) from the sensed-signal variables at the points: the
        delay map then reads only these n_s rows, so the KKT couples each node to the signals tau earlier, not
        to the whole state there (a thin delay line in the factorisation)."""
        g = self.gain_matrix(gains_v)
        r = self.directions(self.delayed(sensed_scaled))
        if isinstance(r, (ca.MX, ca.SX, ca.DM)):
            return ca.repmat(ca.DM(self.e_stand), 1, r.shape[1]) + ca.mtimes(g, r)
        return self.e_stand[:, None] + g @ r

    def excitation(self, gains_v, signals):
        """The law's excitations at its nodes (n_e x nodes) from the cost signals at the points."""
        return self.excitation_from_sensed(gains_v, self.sense_scaled(signals))

    def contributions(self, gains_v, signals) -> np.ndarray:
        """n_e x n_s x nodes: each signal's share of the excitation above quiet standing (both directions)."""
        g = np.asarray(self.gain_matrix(np.asarray(gains_v, float)))
        r = self.directions(self.delayed_scaled(np.asarray(signals, float)))
        n_s = len(self.control.signals)
        k = self.n_dir // n_s
        return np.stack([g[:, k * i:k * i + k] @ r[k * i:k * i + k] for i in range(n_s)], axis=1)


def build_law(control: Control, problem, scheme_name: str, nodes: np.ndarray, n_e: int, e_stand: np.ndarray,
              theta_stand_rad: float) -> FeedbackLaw:
    """The law of ``control`` on a mesh (``nodes``, s)."""
    t_delay = problem.t_start_s + problem.delay.duration_s
    tau = control.delay_s(problem.delay.duration_s)
    free = nodes[nodes > t_delay + 1e-12]
    return FeedbackLaw(control, tau, n_e, np.asarray(e_stand, float), float(theta_stand_rad), free,
                       delay_weights(scheme_name, nodes, free - tau))
