"""The delayed feedback law inside the transcription (``control.mode: delayed_feedback``).

After the neural delay the free excitations are no longer free: at every mesh node t_k after it,

    E[:, k] = e_stand + G @ [ r(+y(t_k - tau) / Y) ; r(-y(t_k - tau) / Y) ]        (one equality row each)

and, with ``control.law_points: points`` (the default), likewise at every free Hermite-Simpson midpoint, whose
excitations are then variables too. G >= 0 are the gains (NLP variables, constant in time), y the sensed signals
relative to quiet standing and Y their scales (``problem.control``). The excitation bounds stay bounds of those
variables, so the law is held inside them wherever it is imposed (a path constraint on the law); the
rectification makes the lower bound natural (e >= e_stand where G >= 0).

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

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from colloc_balance.model.digest import same_model
from colloc_balance.problem.control import Control, signal_scale

#: Rows of the law's sensed source (``sense_source``): the five cost signals (x cm, xdot cm/s, xddot cm/s^2
#: relative to the platform, theta rad, omega rad/s), then the coordinates q (rad or m) and their speeds qdot.
TASK_ROWS = {"com_displacement": (0, 0.01), "com_velocity": (1, 0.01), "com_acceleration": (2, 0.01),
             "trunk_angle": (3, 1.0), "trunk_velocity": (4, 1.0)}
N_TASK_ROWS = 5


def sense_source(signals, q, qd):
    """The rows the law reads at each point (columns): the five cost signals, then q, then qdot (CasADi or
    numpy, one column per point)."""
    if isinstance(signals, (ca.MX, ca.SX, ca.DM)) or isinstance(q, (ca.MX, ca.SX, ca.DM)):
        return ca.vertcat(signals[:N_TASK_ROWS, :], q, qd)
    return np.vstack([np.asarray(signals, float)[:N_TASK_ROWS], np.asarray(q, float), np.asarray(qd, float)])


def solution_source(sol) -> np.ndarray:
    """``sense_source`` of a solution at its collocation points."""
    from colloc_balance.problem import cost as cost_mod

    sig = np.vstack([sol.signals[k] for k in cost_mod.SIGNALS[:N_TASK_ROWS]])
    return sense_source(sig, sol.q, sol.qd)


def rotational_coordinates(model) -> tuple[str, ...]:
    """The coordinates whose joint rotates (sliders excluded): what ``joint_angles`` senses."""
    kind = {j.coordinate: j.type for j in model.joints if getattr(j, "coordinate", None)}
    return tuple(c for c in model.coordinates if kind.get(c) != "slider")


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
    #: the sensed signals one by one (joint groups expanded, ``Control.signal_names``)
    signal_names: tuple[str, ...] = ()
    #: per signal: its row in ``sense_source``, the factor to SI and the quiet-standing value subtracted (SI)
    source_rows: tuple[tuple[int, float, float], ...] = ()
    #: the rotational coordinates the joint signals expand over
    rotational: tuple[str, ...] = ()
    #: K0 (n_e x n_s, excitation per signal scale): the fixed linear law added to the optimised one
    #: (``control.standing_law``); None: none
    k_standing: np.ndarray | None = None
    #: ``control.law_points: points`` on Hermite-Simpson: the free midpoints (after the delay), where law rows set
    #: the midpoint excitation variables too, and their delay map; empty / None otherwise
    mid_times_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mid_delay_map: np.ndarray | None = None

    def __post_init__(self):
        if not self.signal_names:  # task-level signals only (no model given): as named in the control block
            if any(s not in TASK_ROWS for s in self.control.signals):
                raise ValueError("joint signals need the model's coordinates (build_law with model)")
            self.signal_names = tuple(self.control.signals)
            self.source_rows = source_rows(list(self.signal_names), (), np.zeros(0), self.theta_stand_rad)

    @property
    def n_s(self) -> int:
        """Sensed signals (joint groups expanded)."""
        return len(self.signal_names)

    @property
    def column_names(self) -> list[str]:
        """Names of the columns of G (``Control.directions``)."""
        return self.control.directions(self.rotational)

    @property
    def n_dir(self) -> int:
        """Columns of G: two directions per signal (ramp), one signed column per signal (no rectification)."""
        return self.n_s * (1 if self.linear else 2)

    @property
    def linear(self) -> bool:
        """``rectification: none``: signed gains, no ramp."""
        return self.control.rectification == "none"

    @property
    def gain_columns(self) -> np.ndarray:
        """Indices of the columns of G the optimised gains fill (``control.gain_signals``; all by default); the
        others are 0 (read by the standing law only)."""
        read = set(self.control.gain_signal_names(self.rotational))
        per = self.n_dir // max(self.n_s, 1)
        return np.array([per * i + d for i, name in enumerate(self.signal_names) if name in read
                         for d in range(per)], dtype=int)

    @property
    def n_gain_dir(self) -> int:
        """Columns of G the optimised gains fill."""
        return len(self.gain_columns)

    def _spread(self, g_sub):
        """G (n_e x n_dir) from its ``gain_columns`` (n_e x n_gain_dir; CasADi or numpy)."""
        if self.n_gain_dir == self.n_dir:
            return g_sub
        if isinstance(g_sub, (ca.MX, ca.SX, ca.DM)):
            cols = [int(c) for c in self.gain_columns]
            sel = ca.DM(ca.Sparsity.triplet(self.n_gain_dir, self.n_dir, list(range(self.n_gain_dir)), cols), 1.0)
            return ca.mtimes(g_sub, sel)
        out = np.zeros((np.shape(g_sub)[0], self.n_dir))
        out[:, self.gain_columns] = g_sub
        return out

    @property
    def n_gains(self) -> int:
        c = self.control
        if c.gains == "none":
            return 0
        return self.n_e * self.n_gain_dir if c.gains == "per_muscle" else c.synergies * (self.n_e + self.n_gain_dir)

    def gain_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the gain variables: G in [0, max_gain] ([-max_gain, max_gain] without rectification);
        synergies: weights in [0, 1], gains as G."""
        c = self.control
        low_gain = -c.max_gain if self.linear else 0.0
        if c.gains in ("per_muscle", "none"):
            return np.full(self.n_gains, low_gain), np.full(self.n_gains, c.max_gain)
        n_w = c.synergies * self.n_e
        return (np.r_[np.zeros(n_w), np.full(self.n_gains - n_w, low_gain)],
                np.r_[np.ones(n_w), np.full(self.n_gains - n_w, c.max_gain)])

    def gain_guess(self) -> np.ndarray:
        """A start inside the bounds (the law is e_stand for any gains at quiet standing)."""
        c = self.control
        if c.gains in ("per_muscle", "none"):
            return np.full(self.n_gains, 0.1)
        n_w = c.synergies * self.n_e
        return np.r_[np.full(n_w, 0.5), np.full(self.n_gains - n_w, 0.2)]

    def gain_matrix(self, v):
        """G (n_e x n_dir) from the gain variables (CasADi or numpy); synergies: W @ H; the columns no optimised
        gain fills (``gain_columns``) 0."""
        c = self.control
        symbolic = isinstance(v, (ca.MX, ca.SX, ca.DM))
        if c.gains == "none":  # no optimised law: G = 0
            return type(v).zeros(self.n_e, self.n_dir) if symbolic else np.zeros((self.n_e, self.n_dir))
        reshape = ca.reshape if symbolic else (lambda a, r, k: np.reshape(a, (r, k), "F"))
        if c.gains == "per_muscle":
            return self._spread(reshape(v, self.n_e, self.n_gain_dir))
        n_w = c.synergies * self.n_e
        w_m, h = reshape(v[:n_w], self.n_e, c.synergies), reshape(v[n_w:], c.synergies, self.n_gain_dir)
        return self._spread(ca.mtimes(w_m, h) if isinstance(v, (ca.MX, ca.SX, ca.DM)) else w_m @ h)

    def sensed(self, source):
        """y (n_s x points, SI, relative to quiet standing) from the ``sense_source`` rows (the five cost signals,
        then q and qdot; a law of task-level signals only needs the first five)."""
        parts = [source[row, :] * factor - offset for row, factor, offset in self.source_rows]
        return ca.vertcat(*parts) if isinstance(source, (ca.MX, ca.SX, ca.DM)) else np.vstack(parts)

    def directions(self, y_scaled):
        """[r(+z); r(-z)] interleaved per signal (the columns of G), z = y / Y; z itself without rectification."""
        if self.linear:
            return y_scaled
        w = self.control.rectification_width
        if not isinstance(y_scaled, (ca.MX, ca.SX, ca.DM)):  # every signal at once: the replay calls this per step
            z = np.asarray(y_scaled, float)
            assert z.shape[0] == self.n_s, (z.shape, self.n_s)
            out = np.empty((2 * z.shape[0],) + z.shape[1:])
            out[0::2], out[1::2] = ramp(z, w), ramp(-z, w)
            return out
        parts = []
        for i in range(self.n_s):
            parts += [ramp(y_scaled[i, :], w), ramp(-y_scaled[i, :], w)]
        return ca.vertcat(*parts)

    def direction_slopes(self, y_scaled: np.ndarray) -> np.ndarray:
        """d directions / d z (n_dir x n_s) at one point z (n_s,): per signal r'(+z) and -r'(-z), r' = 0 (z <= 0),
        z / w (0 < z < w), 1 (z >= w); the identity without rectification."""
        z = np.asarray(y_scaled, float)
        if self.linear:
            return np.eye(self.n_s)
        w = self.control.rectification_width
        slope = lambda v: float(np.clip(v / w, 0.0, 1.0))  # noqa: E731 (r' of ``ramp``)
        out = np.zeros((self.n_dir, self.n_s))
        for i in range(self.n_s):
            out[2 * i, i], out[2 * i + 1, i] = slope(z[i]), -slope(-z[i])
        return out

    def slope(self, gains_v, y_scaled: np.ndarray) -> np.ndarray:
        """d e / d z (n_e x n_s) of the law at one point z (n_s,): G d(directions)/dz, plus K0 when there is one."""
        g = np.asarray(self.gain_matrix(np.asarray(gains_v, float)))
        out = g @ self.direction_slopes(y_scaled)
        return out + self.k_standing if self.k_standing is not None else out

    def slope_at_standing(self, gains_v) -> np.ndarray:
        """d e / d z at z = 0 (n_e x n_s): the signed gains without rectification, 0 for the ramp (flat there),
        plus the fixed standing law K0 when there is one."""
        g = np.asarray(self.gain_matrix(np.asarray(gains_v, float)))
        slope = g if self.linear else np.zeros((self.n_e, self.n_s))
        return slope + self.k_standing if self.k_standing is not None else slope

    def standing_term(self, z):
        """K0 z (n_e x columns) of the fixed standing law for scaled delayed signals z (n_s x columns); 0 without."""
        if self.k_standing is None:
            return 0.0
        if isinstance(z, (ca.MX, ca.SX, ca.DM)):
            return ca.mtimes(ca.DM(self.k_standing), z)
        return self.k_standing @ np.asarray(z, float)

    def scales(self) -> np.ndarray:
        """Y_s (SI) of every sensed signal."""
        return np.array([signal_scale(s) for s in self.signal_names])

    def delayed(self, at_points):
        """Rows sampled at the points (n x points) read tau earlier at the law's nodes (n x nodes)."""
        if isinstance(at_points, (ca.MX, ca.SX, ca.DM)):
            return ca.mtimes(at_points, ca.DM(self.delay_map.T))
        return at_points @ self.delay_map.T

    def delayed_scaled(self, signals):
        """z = y(t_k - tau) / Y at the law's nodes (n_s x nodes) from the signals at the points."""
        return self.delayed(self.sense_scaled(signals))

    def delayed_scaled_point(self, source_now: np.ndarray) -> np.ndarray:
        """z = y / Y (n_s,) of one column of ``sense_source`` values (the replay's sensed signals)."""
        return self.sensed(np.asarray(source_now, float)[:, None])[:, 0] / self.scales()

    def sense_scaled(self, signals):
        """z = y / Y at every point (n_s x points): what the sensed-signal variables are set to."""
        y = self.sensed(signals)
        if isinstance(y, (ca.MX, ca.SX, ca.DM)):
            return y / ca.repmat(ca.DM(self.scales()), 1, y.shape[1])
        return y / self.scales()[:, None]

    def excitation_from_sensed(self, gains_v, sensed_scaled, delay_map: np.ndarray | None = None):
        """The law's excitations at its nodes (n_e x nodes) from the sensed-signal variables at the points: the
        delay map then reads only these n_s rows, so the KKT couples each node to the signals tau earlier, not
        to the whole state there (a thin delay line in the factorisation). ``delay_map``: another set of times
        (the free midpoints' ``mid_delay_map``) instead of the nodes."""
        g = self.gain_matrix(gains_v)
        if delay_map is None:
            z = self.delayed(sensed_scaled)
        elif isinstance(sensed_scaled, (ca.MX, ca.SX, ca.DM)):
            z = ca.mtimes(sensed_scaled, ca.DM(delay_map.T))
        else:
            z = np.asarray(sensed_scaled, float) @ delay_map.T
        r = self.directions(z)
        if isinstance(r, (ca.MX, ca.SX, ca.DM)):
            return ca.repmat(ca.DM(self.e_stand), 1, r.shape[1]) + ca.mtimes(g, r) + self.standing_term(z)
        return self.e_stand[:, None] + g @ r + self.standing_term(z)

    def excitation(self, gains_v, signals):
        """The law's excitations at its nodes (n_e x nodes) from the cost signals at the points."""
        return self.excitation_from_sensed(gains_v, self.sense_scaled(signals))

    def contributions(self, gains_v, signals) -> np.ndarray:
        """n_e x n_s x nodes: each signal's share of the excitation above quiet standing (both directions)."""
        g = np.asarray(self.gain_matrix(np.asarray(gains_v, float)))
        z = self.delayed_scaled(np.asarray(signals, float))
        r = self.directions(z)
        n_s = self.n_s
        k = self.n_dir // n_s
        k0 = self.k_standing if self.k_standing is not None else np.zeros((self.n_e, n_s))
        return np.stack([g[:, k * i:k * i + k] @ r[k * i:k * i + k] + k0[:, i:i + 1] * z[i] for i in range(n_s)],
                        axis=1)


def source_rows(names: list[str], coordinates: tuple[str, ...], q_stand_rad: np.ndarray,
                theta_stand_rad: float) -> tuple[tuple[int, float, float], ...]:
    """(row in ``sense_source``, factor to SI, standing value SI) of every sensed signal name."""
    n_q = len(coordinates)
    out = []
    for name in names:
        if name in TASK_ROWS:
            row, factor = TASK_ROWS[name]
            out.append((row, factor, theta_stand_rad if name == "trunk_angle" else 0.0))
        elif name.endswith("_angle"):
            j = coordinates.index(name[:-len("_angle")])
            out.append((N_TASK_ROWS + j, 1.0, float(q_stand_rad[j])))
        else:
            j = coordinates.index(name[:-len("_velocity")])
            out.append((N_TASK_ROWS + n_q + j, 1.0, 0.0))
    return tuple(out)


def build_law(control: Control, problem, scheme_name: str, nodes: np.ndarray, n_e: int, e_stand: np.ndarray,
              theta_stand_rad: float, model=None, q_stand_rad: np.ndarray | None = None) -> FeedbackLaw:
    """The law of ``control`` on a mesh (``nodes``, s); ``model`` and the standing posture ``q_stand_rad``
    are needed for joint signals."""
    t_delay = problem.t_start_s + problem.delay.duration_s
    tau = control.delay_s(problem.delay.duration_s)
    free = nodes[nodes > t_delay + 1e-12]
    rotational = rotational_coordinates(model) if model is not None else ()
    names = control.signal_names(rotational)
    if len(set(names)) != len(names):
        raise ValueError(f"{problem.file}: control.signals: a joint signal's name repeats another signal "
                         f"({names}); rename the coordinate or drop the task-level signal")
    coords = tuple(model.coordinates) if model is not None else ()
    q0 = np.zeros(len(coords)) if q_stand_rad is None else np.asarray(q_stand_rad, float)
    k0 = (load_standing_law(control.standing_law, names, n_e, problem, model) if control.standing_law else None)
    mids = np.zeros(0)
    if control.law_points == "points" and scheme_name == "hermite-simpson":
        mids = 0.5 * (nodes[:-1] + nodes[1:])
        mids = mids[mids > t_delay + 1e-12]
    return FeedbackLaw(control, tau, n_e, np.asarray(e_stand, float), float(theta_stand_rad), free,
                       delay_weights(scheme_name, nodes, free - tau), tuple(names),
                       source_rows(names, coords, q0, theta_stand_rad), rotational, k0, mids,
                       delay_weights(scheme_name, nodes, mids - tau) if mids.size else None)


def load_standing_law(path: str, names: list[str], n_e: int, problem, model=None) -> np.ndarray:
    """K0 (n_e x n_s) from a ``control.standing_law`` file, checked against the law's signals and rows and, when
    the file records it, against what it was found for (``law_context``: the model file, its
    overrides, the standing floor, the delay)."""
    problem_file = problem.file
    try:
        with np.load(path) as d:
            gains, signals = np.asarray(d["gains"], float), [str(x) for x in d["signals"]]
            context = {k[len("context_"):]: str(d[k]) for k in d.files if k.startswith("context_")}
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{problem_file}: control.standing_law: {path} is not an .npz file with 'gains' and "
                         f"'signals' ({exc}); write one with colloc-balance stabilise") from exc
    if signals != list(names):
        raise ValueError(f"{problem_file}: control.standing_law: {path} is a law of {signals}, but this problem senses "
                         f"{list(names)}; use the same control.signals (or find a law for these)")
    if context and model is not None:
        here = law_context(problem, model)
        for k, v in context.items():
            if k == "model_sha256" and same_model(here[k], v):  # the same text, or one a regenerated model replaced
                continue
            if k in here and here[k] != v:
                raise ValueError(f"{problem_file}: control.standing_law: {path} was found for {k} {v}, this problem has "
                                 f"{here[k]}; find a law for this problem with colloc-balance stabilise")
    if gains.shape != (n_e, len(names)):
        raise ValueError(f"{problem_file}: control.standing_law: {path} has gains of shape {gains.shape}, expected "
                         f"{(n_e, len(names))} (free excitations x signals) for this model")
    return gains


def law_context(problem, model) -> dict:
    """What a standing law depends on besides its signals: the model file's content, the problem's model
    overrides, the floor's direction of motion (the CoM signals are read along it), the standing co-contraction
    floor and the delay (strings, compared exactly)."""
    import json

    return {"model_sha256": model.content_sha256,
            "model_overrides": json.dumps(problem.model_overrides or {}, sort_keys=True, default=str),
            "direction_deg": repr(float(problem.direction_deg)),
            "standing_min_activation": repr(problem.delay.standing_min_activation),
            "feedback_delay_s": repr(float(problem.control.delay_s(problem.delay.duration_s)))}
