"""The decision vector's layout: what each collocation point holds, in which order, its scales and names."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.model.model import Model
from colloc_balance.dynamics import constraints as constraints_mod


@dataclass(kw_only=True)
class Layout:
    """Where each block of the decision vector w lies (``split``, ``pack``), in this order: states, controls, free
    excitations, the constant delay excitation, free midpoint excitations, feedforward, sensed signals, gains."""

    n_x: int
    n_u: int
    n_pts: int
    n_m: int  # rows of E: the free excitations (n_m, or fewer with identical legs)
    n_e_cols: int
    free_constant: bool
    n_gains: int = 0  # feedback gains (control.mode delayed_feedback), the last block
    n_sensed: int = 0  # feedback: the sensed signals at every point (scaled), before the gains
    n_feedforward: int = 0  # feedback with feedforward: free: n_m x n_e_cols open-loop terms, before the sensed
    #: feedback with ``control.law_points: points``: the excitations at the free Hermite-Simpson midpoints
    #: (n_m x n_mid_cols, after e_const), set by law rows like the nodes'
    n_mid_cols: int = 0

    @property
    def sizes(self) -> list[int]:
        return [self.n_x * self.n_pts, self.n_u * self.n_pts, self.n_m * self.n_e_cols,
                self.n_m if self.free_constant else 0, self.n_m * self.n_mid_cols, self.n_feedforward,
                self.n_sensed, self.n_gains]

    @property
    def size(self) -> int:
        return sum(self.sizes)

    def split(self, w):
        """(X, U, E, e_const) blocks of a (scaled) decision vector; numpy or CasADi."""
        offs = np.cumsum([0] + self.sizes)
        blocks = [w[offs[i]:offs[i + 1]] for i in range(4)]
        rs = ca.reshape if isinstance(w, (ca.MX, ca.SX, ca.DM)) else (lambda v, r, c: np.reshape(v, (r, c), "F"))
        return (rs(blocks[0], self.n_x, self.n_pts), rs(blocks[1], self.n_u, self.n_pts),
                rs(blocks[2], self.n_m, self.n_e_cols), blocks[3])

    def midpoints(self, w):
        """The free midpoints' excitations (n_m x n_mid_cols; empty without ``control.law_points: points``)."""
        offs = np.cumsum([0] + self.sizes)
        block = w[offs[4]:offs[5]]
        if isinstance(w, (ca.MX, ca.SX, ca.DM)):
            return ca.reshape(block, self.n_m if self.n_mid_cols else 0, self.n_mid_cols)
        return np.reshape(block, (self.n_m if self.n_mid_cols else 0, self.n_mid_cols), "F")

    def gains(self, w):
        """The feedback gain variables of a decision vector (empty in open loop)."""
        return w[self.size - self.n_gains:]

    def sensed(self, w):
        """The sensed-signal variables (n_s x n_pts, scaled by their signal scales; empty in open loop)."""
        block = w[self.size - self.n_gains - self.n_sensed:self.size - self.n_gains]
        n_s = self.n_sensed // self.n_pts if self.n_sensed else 0
        if isinstance(w, (ca.MX, ca.SX, ca.DM)):
            return ca.reshape(block, n_s, self.n_pts)
        return np.reshape(block, (n_s, self.n_pts), "F")

    def feedforward(self, w):
        """The feedforward terms (n_m x n_e_cols, at the free nodes; empty without feedforward)."""
        start = self.size - self.n_gains - self.n_sensed - self.n_feedforward
        block = w[start:start + self.n_feedforward]
        cols = self.n_e_cols if self.n_feedforward else 0
        if isinstance(w, (ca.MX, ca.SX, ca.DM)):
            return ca.reshape(block, self.n_m if cols else 0, cols)
        return np.reshape(block, (self.n_m if cols else 0, cols), "F")

    def pack(self, x, u, e, e_const=None, gains=None, sensed=None, feedforward=None, midpoints=None) -> np.ndarray:
        """The decision vector of the blocks; ``midpoints`` (the free midpoints' excitations) by default the
        average of the free node columns either side (the first one's left neighbour: the first column)."""
        parts = [np.ravel(x, "F"), np.ravel(u, "F"), np.ravel(e, "F")]
        if self.free_constant:
            parts.append(np.ravel(e_const))
        if self.n_mid_cols:
            if midpoints is None:
                e = np.reshape(np.ravel(e, "F"), (self.n_m, self.n_e_cols), "F")
                left = np.hstack([e[:, :1], e[:, :-1]]) if self.n_mid_cols == self.n_e_cols else e[:, :-1]
                midpoints = 0.5 * (left + e[:, self.n_e_cols - left.shape[1]:])[:, -self.n_mid_cols:]
            parts.append(np.ravel(midpoints, "F"))
        if self.n_feedforward:
            parts.append(np.ravel(feedforward, "F"))
        if self.n_sensed:
            parts.append(np.ravel(sensed, "F"))
        if self.n_gains:
            parts.append(np.ravel(gains))
        return np.concatenate(parts)


def multiplier_scales(model: Model) -> np.ndarray:
    """Scale of each feet multiplier: body weight for forces (N), body weight x 10 cm for moments and
    body weight x 1 cm for the locks (N m)."""
    w = model.body_weight_N
    out = []
    for f in model.feet:
        out += [w] * 3 + [0.1 * w] * 3 + [0.01 * w] * len(f.locked_coordinates)
    return np.array(out)


def variables_of(model: Model, elastic: bool) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """(state scales, control scales, state names, control names) in the layout of the module docstring."""
    n_q, n_m = model.n_q, model.n_muscles
    x_scale = np.concatenate([np.ones(n_q), np.ones(n_q), np.ones(n_m)] + ([np.ones(n_m)] if elastic else []))
    u_scale = np.concatenate(([10.0 * np.ones(n_m)] if elastic else []) + [multiplier_scales(model)]
                             + [10.0 * np.ones(n_q)])
    state_names = ([f"q_{c}" for c in model.coordinates] + [f"qd_{c}" for c in model.coordinates]
                   + [f"a_{m.name}" for m in model.muscles] + ([f"ft_{m.name}" for m in model.muscles] if elastic else []))
    control_names = ([f"dft_{m.name}" for m in model.muscles] if elastic else []) + \
        [f"lambda_{n}" for n in constraints_mod.multiplier_names(model)] + [f"qdd_{c}" for c in model.coordinates]
    return x_scale, u_scale, state_names, control_names


def excitation_map(model: Model, legs: str | None) -> np.ndarray:
    """n_m x n_e: muscle excitations from the free ones. Identical legs: each ``*_l`` muscle takes the
    excitation of its ``*_r`` mate (one free row per pair); otherwise the identity."""
    names = [m.name for m in model.muscles]
    if legs != "identical":
        return np.eye(len(names))
    cols: list[int] = []
    owner: dict[str, int] = {}
    for i, n in enumerate(names):
        mate = n[:-2] + "_r" if n.endswith("_l") else None
        if mate in names:
            continue
        owner[n] = len(cols)
        cols.append(i)
    s = np.zeros((len(names), len(cols)))
    for i, n in enumerate(names):
        key = n[:-2] + "_r" if n.endswith("_l") and n[:-2] + "_r" in names else n
        s[i, owner[key]] = 1.0
    return s
