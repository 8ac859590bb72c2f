"""The balance optimal-control problem transcribed into one NLP (CasADi), weights as parameters.

Decision vector layout (``Layout`` packs and unpacks it), all entries scaled (physical =
scaled * scale):

    w = [ vec(X) ; vec(U) ; vec(E) ; e_const ]

    X  n_x x n_pts   states at every collocation point: q (rad), qd (rad/s), a (-), ft_n (-)
                     (rigid tendon: no ft_n)
    U  n_u x n_pts   implicit-dynamics controls: dft_n (1/s) (elastic only), the feet constraints'
                     multipliers lambda (N, N m; 3D models only), qdd (rad/s^2)
    E  n_e x n_e_cols  free excitations: node values after the delay (parameterisation "mesh"),
                     or the spline's B-spline coefficients after the first, then its value at every point
                     after the delay (parameterisation "spline", ``transcription.spline``); n_e = n_m, or
                     one row per right-left pair with identical legs (3D), mapped by ``excitation_map``
    e_const n_e      constant delay-phase excitation (only with delay.excitation free_constant)

followed, with a delayed-feedback law, by the free Hermite-Simpson midpoints' excitations (``control.law_points:
points``), the feedforward terms, the sensed signals and the gains (``Layout.sizes``).

Columns of X and U follow the scheme's point layout (see ``transcription``). Constraints:
collocation defects, inverse-dynamics residuals (implicit skeletal dynamics), contraction
residuals, support margins (CoP within heel-toe, Fy >= 0; optionally the vertical-force band and
the friction cone of ``support`` in the problem file), the initial state, and the semi-static end
(|qd_j| <= ``acceptance.joint_speed_deg_s`` at the last point, a bound on X).
3D models (feet held on the platform): the inverse-dynamics residual includes J(q)^T lambda, and
the feet constraints are imposed at every collocation point at acceleration level with Baumgarte
stabilisation (J qdd + dJ/dt qd + 2 b J qd + b^2 phi = 0, ``dynamics.constraints``) from the
standing start (phi = 0, qd = 0): drift decays at the rate b, and the largest |phi| over the
points is reported (``constraint_residual``). Per foot: CoP inside its sole rectangle, Fy >= 0.
NLP parameters p: the formulation section 6 weights in ``cost.PARAMETER_NAMES`` order, so a new
weighting never rebuilds the NLP.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from colloc_balance.problem import cost as cost_mod
from colloc_balance.dynamics.system import Dynamics, build_dynamics
from colloc_balance.dynamics.state import ControlRows, StateRows
from colloc_balance.model.overrides import apply_overrides
from colloc_balance.model.schema import Model, load_model
from colloc_balance.dynamics import constraints as constraints_mod
from colloc_balance.dynamics import symmetry as symmetry_mod
from colloc_balance.dynamics import contact
from colloc_balance.problem.problem_file import Problem, Support
from colloc_balance.transcription.standing import StandingSolution, solve_standing
from colloc_balance.transcription.derivatives import NLPDerivatives, structured_derivatives
from colloc_balance.transcription import spline as spline_mod
from colloc_balance.transcription.schemes import SCHEMES, mesh_nodes

#: Default joint bounds (deg): the path-fit box (knee 5 deg past straight for hyperextension).
DEFAULT_JOINT_BOUNDS_DEG = {"ankle_dorsiflexion": (-40.0, 30.0), "knee_flexion": (-5.0, 90.0),
                            "hip_flexion": (-30.0, 90.0)}
SPEED_BOUND_RAD_S = 20.0
ACCEL_BOUND_RAD_S2 = 500.0
TENDON_FORCE_BOUNDS = (0.0, 5.0)
TENDON_RATE_BOUND = 200.0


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


@dataclass(kw_only=True)
class OCP:
    """A built NLP and everything needed to read its solutions (built by keyword)."""

    problem: Problem
    model: Model
    dyn: Dynamics
    scheme: object
    nodes: np.ndarray
    times: np.ndarray
    platform: np.ndarray  # 3 x n_pts: position (m), velocity (m/s), acceleration (m/s^2)
    standing: StandingSolution
    layout: Layout
    x_scale: np.ndarray
    u_scale: np.ndarray
    nlp: dict
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    w0: np.ndarray
    outputs: ca.Function  # w -> X, U, E_points, signals, extra, terms, eq residuals
    quad_window_s: np.ndarray  # quadrature weights (s) of the points over the window
    quad_terminal_s: np.ndarray  # ... and over the terminal window
    knot_times: np.ndarray | None
    com0_x_m: float
    state_names: list[str] = field(default_factory=list)
    control_names: list[str] = field(default_factory=list)
    #: exact derivative Functions for Ipopt built from per-point derivatives (None: CasADi's own)
    derivatives: NLPDerivatives | None = None
    #: per-muscle weights of the effort measure (cost.effort_weights)
    effort_w: np.ndarray | None = None
    #: n_m x n_e: the muscles' excitations = excitation_map @ (free excitations) (identity unless
    #: identical legs)
    excitation_map: np.ndarray | None = None
    #: names of the ``extra`` outputs (``extra_names``)
    extra_names: tuple = ()
    #: the delayed feedback law (``transcription.feedback``); None in open loop
    feedback: object = None
    #: constraint rows of the law, the last rows of g but the end criteria's (0 in open loop)
    n_law_rows: int = 0
    #: constraint rows defining the sensed-signal variables, just before the law's (0 in open loop)
    n_sense_rows: int = 0
    #: names of the cost terms in the order of the outputs' ``terms`` (``cost.TERM_NAMES``, then
    #: ``feedforward`` with a feedforward term)
    term_names: tuple = cost_mod.TERM_NAMES
    #: constraint rows of the end criteria (``end_constraints``), the very last rows of g: CoM displacement (cm),
    #: CoM velocity (cm/s) and trunk angle (rad) at the last point; 0 without them
    n_end_rows: int = 0
    #: the maps to the full model when this NLP is the model's symmetric half (``dynamics.symmetry``), else None
    half: object = None

    @property
    def elastic(self) -> bool:
        return self.problem.tendon == "elastic"

    @property
    def rows(self) -> StateRows:
        """The rows of a state column (q, qd, a, ft)."""
        return StateRows.of(self.model, self.elastic)

    @property
    def control_rows(self) -> ControlRows:
        """The rows of a control column (dft, lambda, qdd)."""
        return ControlRows(self.model.n_q, self.model.n_muscles, self.dyn.n_c, self.elastic)

    def parameters(self, problem: Problem | None = None) -> np.ndarray:
        p = problem or self.problem
        return cost_mod.parameter_vector(p.weights, p.terminal_weights, p.effort_scale)


def _support_rows(model: Model, dyn: Dynamics, support: Support, q, qd, qdd, plat, force) -> ca.SX:
    """Inequality rows (>= 0, scaled by body weight) of feet in place: CoP within heel-toe and
    Fy >= 0 always, the vertical-force band and the friction cone when the problem file asks
    (``force``: the platform reaction, N)."""
    weight = model.body_weight_N
    rows = [dyn.support(q, qd, qdd, plat[0], plat[1], plat[2])]
    if support.vertical_force_band_N is not None:
        rows.append(contact.vertical_force_band(force, weight, support.vertical_force_band_N))
    if support.friction_coefficient is not None:
        rows.append(contact.friction_margins(force, support.friction_coefficient))
    return ca.vertcat(*rows) / weight


def _feet_support_rows(model: Model, dyn: Dynamics, support: Support, lam) -> ca.SX:
    """Inequality rows (>= 0, scaled by body weight) of a 3D model: each foot's CoP inside its sole and
    Fy >= 0; the band on the feet's total vertical force and each foot's friction pyramid when asked."""
    weight = model.body_weight_N
    rows = [dyn.foot_support(lam)]
    if support.vertical_force_band_N is not None:
        rows.append(contact.vertical_force_band(constraints_mod.total_force(model, lam), weight,
                                                support.vertical_force_band_N))
    if support.friction_coefficient is not None:
        rows.append(constraints_mod.friction_margins(model, lam, support.friction_coefficient))
    return ca.vertcat(*rows) / weight


def split_controls(model: Model, n_c: int, elastic: bool, u) -> tuple:
    """(dft_n or None, lambda (n_c), qdd) of a control column (``ControlRows``)."""
    r = ControlRows(model.n_q, model.n_muscles, n_c, elastic)
    return (u[r.dft] if elastic else None), u[r.lam], u[r.qdd]


def _point_function(model: Model, dyn: Dynamics, elastic: bool, com0_x: float, support: Support = Support(),
                    effort_measure: str = "activation_squared") -> ca.Function:
    n_q, n_m, n_c = model.n_q, model.n_muscles, dyn.n_c
    r = StateRows.of(model, elastic)
    n_u = n_q + (n_m if elastic else 0) + n_c
    x, u, e, plat = ca.SX.sym("x", r.size), ca.SX.sym("u", n_u), ca.SX.sym("e", n_m), ca.SX.sym("plat", 3)
    q, qd, a = x[r.q], x[r.qd], x[r.a]
    xp, vp, ap = plat[0], plat[1], plat[2]
    l_mt, v_mt, _ = dyn.paths(q, qd)
    dft, lam, qdd = split_controls(model, n_c, elastic, u)
    if elastic:
        ft = x[r.ft]
        contraction = dyn.contraction(a, ft, dft, l_mt, v_mt)[0]
    else:
        ft = dyn.rigid_tendon_force(a, l_mt, v_mt)
        contraction = ca.SX.zeros(0)
    _, tau_need = dyn.inverse_dynamics(q, qd, qdd, xp, vp, ap)
    weight = model.body_weight_N
    tau_scale = weight * 0.1  # body weight x 10 cm (N m)
    residual = tau_need - dyn.muscle_moments(q, ft) - dyn.passive(q, qd)
    com_p, com_v, com_a = dyn.com(q, qd, qdd, xp, vp, ap)
    if model.is_3d:
        phi, jac = dyn.constraints(q)
        n_root = constraints_mod.root_foot_rows(model)  # a root foot's multipliers enter the balance rows only
        eq = ca.vertcat((residual - jac.T @ lam[n_root:]) / tau_scale, contraction,
                        dyn.constraint_acceleration(q, qd, qdd),
                        dyn.balance(q, qd, qdd, xp, vp, ap, lam) / weight if n_root else ca.SX.zeros(0))
        ineq = _feet_support_rows(model, dyn, support, lam)
        axis = ca.DM(list(model.platform_axis))
        lateral = ca.cross(axis, ca.DM([0.0, 1.0, 0.0]))
        rel = com_p - axis * xp
        signals_x = ca.vertcat(ca.dot(rel, axis) - com0_x, ca.dot(com_v, axis) - vp, ca.dot(com_a, axis) - ap)
        total = constraints_mod.total_force(model, lam)
        cop = dyn.foot_cop(lam)
        extra = ca.vertcat(_combined_cop_along(dyn, cop, axis), ca.dot(total, axis), total[1], ca.dot(rel, axis),
                           com_p[1], ca.dot(rel, lateral), dyn.hat_pitch_roll(q), cop, ca.mmax(ca.fabs(phi)))
    else:
        eq = ca.vertcat(residual / tau_scale, contraction)
        force, _, cop = dyn.reaction(q, qd, qdd, xp, vp, ap)
        ineq = _support_rows(model, dyn, support, q, qd, qdd, plat, force)
        signals_x = ca.vertcat(com_p[0] - xp - com0_x, com_v[0] - vp, com_a[0] - ap)
        extra = ca.vertcat(cop, force[0], force[1], com_p[0] - xp, com_p[1])
    xdot = ca.vertcat(qd, qdd, dyn.activation_rate(e, a), dft if elastic else ca.SX.zeros(0))
    theta, omega = dyn.hat(q, qd)
    effort = cost_mod.effort_sum(a, effort_measure, dyn.muscle_copies * cost_mod.effort_weights(model, effort_measure))
    signals = ca.vertcat(100 * signals_x, theta, omega, effort)
    return ca.Function("point", [x, u, e, plat], [xdot, eq, ineq, signals, extra],
                       ["x", "u", "e", "plat"], ["xdot", "eq", "ineq", "signals", "extra"])


def _combined_cop_along(dyn: Dynamics, cop, axis) -> ca.SX:
    """Centre of pressure of both feet together along the platform axis (m, from the platform origin)."""
    num = den = 0
    for k, plane in enumerate(dyn.sole_planes):
        su, sv, fy = cop[3 * k], cop[3 * k + 1], cop[3 * k + 2]
        point = ca.DM(plane.origin) + su * ca.DM(plane.u) + sv * ca.DM(plane.v)
        num, den = num + ca.dot(point, axis) * fy, den + fy
    return num / den


def _stacked_point_function(point: ca.Function) -> ca.Function:
    """(z, plat) -> P: ``point`` with its inputs x, u, e stacked into z and its outputs xdot, eq,
    ineq, signals stacked into P (the form ``derivatives.structured_derivatives`` works on)."""
    sizes = [point.size1_in(i) for i in range(3)]
    z, plat = ca.SX.sym("z", sum(sizes)), ca.SX.sym("plat", 3)
    offs = np.cumsum([0] + sizes)
    outs = point(*[z[offs[i]:offs[i + 1]] for i in range(3)], plat)
    return ca.Function("point_stacked", [z, plat], [ca.vertcat(*outs[:4])], ["z", "plat"], ["P"])


EXTRA_NAMES = ("cop_x_m", "reaction_x_N", "reaction_y_N", "com_rel_platform_x_m", "com_y_m")


def extra_names(model: Model) -> tuple[str, ...]:
    """Names of the point function's ``extra`` outputs. 3D models: x means along the platform axis
    (the CoP of both feet, the feet's total horizontal force, the CoM relative to the platform), then
    the CoM's lateral offset, the HAT's forward lean and roll (rad), per foot its CoP along and across
    the sole (m) and its vertical force (N), and the largest feet-constraint residual (m | rad)."""
    if not model.is_3d:
        return EXTRA_NAMES
    feet = [n for f in model.feet for n in (f"{f.body}_cop_u_m", f"{f.body}_cop_v_m", f"{f.body}_fy_N")]
    return EXTRA_NAMES + ("com_lateral_m", "hat_pitch_rad", "hat_roll_rad", *feet, "constraint_residual")


@dataclass
class _Mesh:
    """Mesh nodes and collocation points (s) and the platform motion at the points."""

    nodes: np.ndarray
    times: np.ndarray
    h: np.ndarray
    platform: np.ndarray  # 3 x n_pts: position (m), velocity (m/s), acceleration (m/s^2)
    t_delay: float


def _mesh(problem: Problem, scheme) -> _Mesh:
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
    return _Mesh(nodes, times, np.diff(nodes), np.vstack(problem.perturbation.evaluate(times)), t_delay)


def _quiet_standing(problem: Problem, model: Model, dyn: Dynamics, elastic: bool,
                    platform_x0_m: float, standing: StandingSolution | None = None) -> tuple[StandingSolution, float]:
    """The initial state (static optimisation, or ``standing`` as given) and the initial CoM x relative to the
    platform (m)."""
    floor = problem.delay.standing_min_activation
    standing = standing or solve_standing(model, dyn=dyn, rigid_tendon=not elastic,
                                          min_activation=problem.bounds.activation[0] if floor is None else floor)
    if not standing.success:
        hint = ("lower delay.standing_min_activation (every muscle at least that active cannot balance the "
                "posture)" if floor is not None else "change the model's default posture")
        raise RuntimeError(f"{problem.file}: quiet standing has no solution at the model's posture "
                           f"({standing.status}); {hint}")
    z = np.zeros(model.n_q)
    com = np.array(dyn.com(standing.posture_rad, z, z, platform_x0_m, 0, 0)[0]).ravel()
    if model.is_3d:
        axis = np.asarray(model.platform_axis)
        return standing, float((com - axis * platform_x0_m) @ axis)
    return standing, float(com[0] - platform_x0_m)


def _multiplier_scales(model: Model) -> np.ndarray:
    """Scale of each feet multiplier: body weight for forces (N), body weight x 10 cm for moments and
    body weight x 1 cm for the locks (N m)."""
    w = model.body_weight_N
    out = []
    for f in model.feet:
        out += [w] * 3 + [0.1 * w] * 3 + [0.01 * w] * len(f.locked_coordinates)
    return np.array(out)


def _variables(model: Model, elastic: bool) -> tuple[np.ndarray, np.ndarray, list[str], list[str]]:
    """(state scales, control scales, state names, control names) in the layout of the module docstring."""
    n_q, n_m = model.n_q, model.n_muscles
    x_scale = np.concatenate([np.ones(n_q), np.ones(n_q), np.ones(n_m)] + ([np.ones(n_m)] if elastic else []))
    u_scale = np.concatenate(([10.0 * np.ones(n_m)] if elastic else []) + [_multiplier_scales(model)]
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


def directed_model(model: Model, direction_deg: float) -> Model:
    """The model with its platform axis turned to the perturbation direction (deg, 0 = backward,
    90 = toward the right): axis (cos d, 0, -sin d), along which the backward-signed platform motion
    runs (``problem._perturbation``). 0 and 180 deg keep the model's axis."""
    if direction_deg in (0.0, 180.0):
        return model
    from dataclasses import replace

    d = math.radians(direction_deg)
    axis = (math.cos(d), 0.0, -math.sin(d))
    return replace(model, platform_axis=tuple(0.0 if abs(v) < 1e-15 else v for v in axis))


def _excitation_columns(problem: Problem, mesh: _Mesh) -> tuple[int, np.ndarray | None]:
    """(number of free excitation columns, spline knot times or None)."""
    if problem.excitation.parameterisation == "spline":
        # the coefficients, then the excitation at every point after the delay (section 5)
        n_after = int(np.sum(mesh.times > mesh.t_delay + 1e-12))
        return problem.excitation.knots - 1 + n_after, np.linspace(mesh.t_delay, problem.t_end_s,
                                                                   problem.excitation.knots)
    return int(np.sum(mesh.nodes > mesh.t_delay + 1e-12)), None


def _excitations_at_points(problem: Problem, scheme, mesh: _Mesh, e_delay, e_free, knot_times):
    """(E at every point, more constraint rows [g, lbg, ubg]): constant during the delay, then linear
    between mesh nodes; or, for the spline, the points' own excitation variables (simply bounded), each tied
    by a row to the spline of the coefficients (``transcription.spline``: 4 of them reach a point, the first
    is the delay excitation). Why variables and rows rather than the spline itself at the points: the
    activation dynamics' second derivatives then stay on each point's own variables, and the coefficients
    enter only linear rows: MUMPS's time an iteration fell by 40 % (benchmarks/README.md)."""
    if knot_times is None:
        e_nodes = ca.horzcat(ca.repmat(e_delay, 1, int(np.sum(mesh.nodes <= mesh.t_delay + 1e-12))), e_free)
        return scheme.midpoint_average(e_nodes), []
    pts_delay = mesh.times <= mesh.t_delay + 1e-12
    basis = ca.sparsify(ca.DM(spline_mod.design_matrix(knot_times, mesh.times[~pts_delay])))
    n_c = len(knot_times) - 1
    e_pts = e_free[:, n_c:]
    rows = e_pts - ca.mtimes(ca.horzcat(e_delay, e_free[:, :n_c]), basis.T)
    n = rows.numel()
    return ca.horzcat(ca.repmat(e_delay, 1, int(pts_delay.sum())), e_pts), [(ca.vec(rows), np.zeros(n), np.zeros(n))]


def _law_at_midpoints(law, layout, w, E, mesh: _Mesh, feedforward: bool):
    """(E with the free Hermite-Simpson midpoints' excitation variables in place of the nodes' average, the law rows
    that set them [g, 0, 0]) for ``control.law_points: points``: e(t_k+1/2) = law(y(t_k+1/2 - tau)), plus the
    feedforward term linear between the nodes as the replay's. Variables and rows (not the law substituted), so
    the point arguments stay affine in w, as the structured derivatives need."""
    n_int = len(mesh.nodes) - 1
    first = n_int - len(law.mid_times_s)  # the free midpoints are the last ones
    e_mid = layout.midpoints(w)
    law_mid = law.excitation_from_sensed(layout.gains(w), layout.sensed(w), law.mid_delay_map)
    if feedforward:
        ff = layout.feedforward(w)  # at the free nodes; 0 at the nodes up to the delay's end
        n_fixed = len(mesh.nodes) - ff.shape[1]
        ff_nodes = ca.horzcat(ca.MX.zeros(ff.shape[0], n_fixed), ff)
        law_mid = law_mid + 0.5 * (ff_nodes[:, first:n_int] + ff_nodes[:, first + 1:n_int + 1])
    cols = [E[:, j] for j in range(E.shape[1])]
    for i, k in enumerate(range(first, n_int)):
        cols[2 * k + 1] = e_mid[:, i]
    n = e_mid.numel()
    return ca.horzcat(*cols), (ca.vec(e_mid - law_mid), np.zeros(n), np.zeros(n))


def _constraints(scheme, mesh: _Mesh, X, x_scale: np.ndarray, xdot, eq, ineq, more_rows: list) -> tuple:
    """(g, lbg, ubg): defects (scaled like the states they tie), inverse-dynamics and contraction
    residuals, support margins (>= 0), then ``more_rows`` (g, lbg, ubg) blocks."""
    defects = scheme.defects(X, xdot, mesh.h)
    defects = defects / ca.DM(np.tile(x_scale, defects.shape[0] // len(x_scale)))
    blocks = [(defects, np.zeros(defects.shape[0]), np.zeros(defects.shape[0])),
              (ca.vec(eq), np.zeros(eq.numel()), np.zeros(eq.numel())),
              (ca.vec(ineq), np.zeros(ineq.numel()), np.full(ineq.numel(), np.inf))] + more_rows
    return ca.vertcat(*[b[0] for b in blocks]), np.concatenate([b[1] for b in blocks]), \
        np.concatenate([b[2] for b in blocks])


def _state_bounds(problem: Problem, model: Model, elastic: bool, x_start: np.ndarray, n_pts: int,
                  free_constant: bool) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) physical bounds of X (n_x x n_pts): joint ranges (3D models: the model's
    ranges, the path-fit box; m for translations), speeds, activations, tendon forces; the initial
    state (``x_start``: quiet standing, or off balance with ``start_offset_deg``); the semi-static end
    (every joint speed within ``acceptance.joint_speed_deg_s`` at the last point; m/s for the pelvis
    translations, the same number)."""
    n_q = model.n_q
    n_x = len(x_start)
    lo_x, hi_x = np.zeros((n_x, n_pts)), np.zeros((n_x, n_pts))
    for i, (c, j) in enumerate(zip(model.coordinates, model.joints)):
        default = j.range_rad if model.is_3d else \
            tuple(math.radians(v) for v in DEFAULT_JOINT_BOUNDS_DEG.get(c, (-90.0, 90.0)))
        lo, hi = problem.bounds.joints_rad.get(c, default)
        lo_x[i], hi_x[i] = lo, hi
    r = StateRows.of(model, elastic)
    lo_x[r.qd], hi_x[r.qd] = -SPEED_BOUND_RAD_S, SPEED_BOUND_RAD_S
    lo_x[r.a], hi_x[r.a] = problem.bounds.activation
    if elastic:
        lo_x[r.ft], hi_x[r.ft] = TENDON_FORCE_BOUNDS
    end_speed = math.radians(problem.acceptance["joint_speed_deg_s"])
    lo_x[r.qd, -1], hi_x[r.qd, -1] = -end_speed, end_speed
    fixed = slice(0, 2 * n_q) if free_constant else slice(None)  # free_constant: activations free at t0
    lo_x[fixed, 0] = hi_x[fixed, 0] = x_start[fixed]
    return lo_x, hi_x


#: Bound of every feet multiplier, in its own scale (``_multiplier_scales``): 5 body weights.
MULTIPLIER_BOUND = 5.0


def _control_bounds(model: Model, elastic: bool, n_u: int, n_pts: int,
                    free_constant: bool) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) physical bounds of U: tendon-force rates, feet multipliers and joint
    accelerations; with a free constant delay excitation the start is static (no acceleration, no
    tendon-force change)."""
    lam = _multiplier_scales(model)[:, None] * MULTIPLIER_BOUND
    r = ControlRows(model.n_q, model.n_muscles, len(lam), elastic)
    lo_u, hi_u = np.zeros((n_u, n_pts)), np.zeros((n_u, n_pts))
    lo_u[r.dft], hi_u[r.dft] = -TENDON_RATE_BOUND, TENDON_RATE_BOUND
    lo_u[r.lam], hi_u[r.lam] = -lam, lam
    lo_u[r.qdd], hi_u[r.qdd] = -ACCEL_BOUND_RAD_S2, ACCEL_BOUND_RAD_S2
    if free_constant:  # the start is static: no tendon-force change, no acceleration
        lo_u[r.dft, 0] = hi_u[r.dft, 0] = 0.0
        lo_u[r.qdd, 0] = hi_u[r.qdd, 0] = 0.0
    return lo_u, hi_u


#: Bounds of the spline's B-spline coefficients: a safeguard only (the bounds of every point's excitation hold the
#: spline; on 50 intervals 7 points fall on each of its 0.1 s pieces, so it cannot run away between them).
SPLINE_COEFFICIENT_BOX = (-10.0, 10.0)


def _excitation_bounds(problem: Problem, n_m: int, n_e_cols: int, spline: bool) -> tuple:
    """(lower, upper) of the free excitations and of the constant delay excitation. Spline: the points'
    excitations bounded like free ones, which hold the spline; its coefficients only within a wide safeguard
    (``SPLINE_COEFFICIENT_BOX``: a box of [-1, 2] bound at the optima of set1_com and set2_cond4, where one
    coefficient went to 2.0 with every knot value inside [0.01, 0.98])."""
    lo_a, hi_a = problem.bounds.activation
    lo_e, hi_e = np.full((n_m, n_e_cols), lo_a), np.full((n_m, n_e_cols), hi_a)
    if spline:
        n_c = problem.excitation.knots - 1
        lo_e[:, :n_c], hi_e[:, :n_c] = SPLINE_COEFFICIENT_BOX
    return lo_e, hi_e, np.full(n_m, lo_a), np.full(n_m, hi_a)


def problem_model(problem: Problem) -> Model:
    """The model a problem solves: its file with the problem's overrides, turned to the perturbation's direction,
    re-rooted at ``tree_root`` when one is given (``dynamics.reroot``)."""
    model = directed_model(apply_overrides(load_model(problem.model_file), problem.model_overrides),
                           problem.direction_deg)
    if problem.tree_root is not None:
        from colloc_balance.dynamics.reroot import rooted_at_foot

        model = rooted_at_foot(model, problem.tree_root)
    return model


def build_ocp(problem: Problem, model: Model | None = None, dyn: Dynamics | None = None,
              whole: bool = False, standing: StandingSolution | None = None) -> OCP:
    """Transcribe ``problem`` into an NLP (not yet solved): on the symmetric half of the model when the problem
    says so (``symmetry``, ``dynamics.symmetry``), unless ``whole`` (the full model, as results are reported on).
    ``standing``: the quiet standing to start from, instead of the model's own (the mirrored half's, to read a
    half's solution on the whole model)."""
    model = model or problem_model(problem)
    dyn = dyn or build_dynamics(model)
    half = None
    if problem.symmetry == "sagittal" and not whole:
        half = symmetry_mod.sagittal_half(model)
        model = symmetry_mod.half_model(model, half)
        dyn = symmetry_mod.half_dynamics(dyn, half, model)
    elastic = problem.tendon == "elastic"
    scheme = SCHEMES[problem.mesh.scheme]
    mesh = _mesh(problem, scheme)
    n_pts = len(mesh.times)
    n_q, n_m = model.n_q, model.n_muscles
    rows_x = StateRows.of(model, elastic)
    standing, com0_x = _quiet_standing(problem, model, dyn, elastic, float(mesh.platform[0, 0]), standing)
    x_scale, u_scale, state_names, control_names = _variables(model, elastic)
    free_constant = problem.delay.excitation == "free_constant"
    n_e_cols, knot_times = _excitation_columns(problem, mesh)
    emap = excitation_map(model, problem.excitation.legs)
    n_e = emap.shape[1]
    representative = np.argmax(emap, axis=0)  # one muscle per free excitation row
    law = _feedback_law(problem, model, dyn, scheme, mesh, standing, representative) if problem.control.feedback \
        else None
    feedforward = law is not None and law.control.has_feedforward
    layout = Layout(n_x=len(x_scale), n_u=len(u_scale), n_pts=n_pts, n_m=n_e, n_e_cols=n_e_cols,
                    free_constant=free_constant, n_gains=law.n_gains if law else 0,
                    n_sensed=law.n_s * n_pts if law else 0, n_feedforward=n_e * n_e_cols if feedforward else 0,
                    n_mid_cols=len(law.mid_times_s) if law else 0)

    # ---- decision vector and the point arguments (affine in w)
    w = ca.MX.sym("w", layout.size)
    xs, us, es, e_const_s = layout.split(w)
    X = xs * ca.repmat(ca.DM(x_scale), 1, n_pts)
    U = us * ca.repmat(ca.DM(u_scale), 1, n_pts)
    e_stand = standing.excitation[representative]
    e_delay = e_const_s if free_constant else ca.DM(e_stand)
    E, more_rows = _excitations_at_points(problem, scheme, mesh, e_delay, es, knot_times)
    if law is not None and law.mid_delay_map is not None:
        E, mid_rows = _law_at_midpoints(law, layout, w, E, mesh, feedforward)
        more_rows.append(mid_rows)
    if n_e != n_m:
        E = ca.mtimes(ca.DM(emap), E)
    if free_constant:  # static equilibrium at t0: activation equals the constant excitation
        e0 = ca.mtimes(ca.DM(emap), e_delay) if n_e != n_m else e_delay
        more_rows.append((X[rows_x.a, 0] - e0, np.zeros(n_m), np.zeros(n_m)))
    Z = ca.vertcat(X, U, E)

    # ---- constraints and cost, written on the stacked point outputs P
    point = _point_function(model, dyn, elastic, com0_x, problem.support, problem.effort_measure)
    stacked = _stacked_point_function(point)
    P = ca.MX.sym("P", stacked.size1_out(0), n_pts)
    rows = np.cumsum([0] + [point.size1_out(i) for i in range(4)])
    xdot, eq, ineq, signals = (P[rows[i]:rows[i + 1], :] for i in range(4))
    n_sense = n_law = 0
    if law is not None:  # sensed-signal variables, then the free excitations follow the law (last rows of g)
        law_blocks = _law_rows(law, layout, w, signals, X, rows_x, es, feedforward)
        n_sense, n_law = (b[0].numel() for b in law_blocks)
        more_rows += law_blocks
    end_rows = _end_rows(problem, signals)
    if end_rows is not None:  # after the law's rows: the last rows of g
        more_rows.append(end_rows)
    g, lbg, ubg = _constraints(scheme, mesh, X, x_scale, xdot, eq, ineq, more_rows)
    quad_window_s = scheme.quadrature_weights(mesh.nodes, problem.t_start_s, problem.t_end_s)
    quad_terminal_s = scheme.quadrature_weights(mesh.nodes, *problem.terminal_window_s)
    params = ca.MX.sym("p", len(cost_mod.PARAMETER_NAMES))
    terms = _cost(problem, scheme, mesh, signals, quad_window_s, quad_terminal_s, params, law, layout, w, E,
                  dyn.muscle_copies)
    glue = ca.Function("glue", [w, P, params], [sum(terms.values()), g])
    objective, g_of_w, derivatives = _nlp_functions(problem, stacked, mesh, w, params, Z, glue)

    lbw, ubw, w0 = _bounds_and_guess(problem, model, dyn, standing, e_stand, layout, x_scale, u_scale, knot_times,
                                     law)

    outputs = _outputs_function(point, w, X, U, E, mesh.platform, P, params, terms)
    nlp = {"x": w, "p": params, "f": objective, "g": g_of_w}
    return OCP(problem=problem, model=model, dyn=dyn, scheme=scheme, nodes=mesh.nodes, times=mesh.times,
               platform=mesh.platform, standing=standing, layout=layout, x_scale=x_scale, u_scale=u_scale, nlp=nlp,
               lbw=lbw, ubw=ubw, lbg=lbg, ubg=ubg, w0=w0, outputs=outputs, quad_window_s=quad_window_s,
               quad_terminal_s=quad_terminal_s, knot_times=knot_times, com0_x_m=com0_x, state_names=state_names,
               control_names=control_names, derivatives=derivatives,
               effort_w=dyn.muscle_copies * cost_mod.effort_weights(model, problem.effort_measure), excitation_map=emap,
               extra_names=extra_names(model), feedback=law, n_law_rows=n_law, n_sense_rows=n_sense,
               term_names=tuple(terms), n_end_rows=0 if end_rows is None else END_ROWS, half=half)


def _feedback_law(problem: Problem, model: Model, dyn: Dynamics, scheme, mesh: _Mesh, standing, representative):
    """The delayed feedback law of a ``control.mode: delayed_feedback`` problem (``transcription.feedback``), about
    quiet standing (its posture, HAT angle and the free excitations' standing values)."""
    from colloc_balance.transcription.feedback import build_law

    theta0 = float(np.array(dyn.hat(standing.posture_rad, np.zeros(model.n_q))[0]).ravel()[0])
    return build_law(problem.control, problem, scheme.name, mesh.nodes, len(representative),
                     standing.excitation[representative], theta0, model, standing.posture_rad)


def _law_rows(law, layout: Layout, w, signals, X, r: StateRows, es, feedforward: bool) -> list:
    """The feedback law's constraint blocks [(g, lbg, ubg)]: the sensed-signal variables defined by the points'
    signals, then the free excitations following the law (and its feedforward term)."""
    from colloc_balance.transcription.feedback import sense_source

    sensed = layout.sensed(w)
    sense_rows = ca.vec(sensed - law.sense_scaled(sense_source(signals, X[r.q, :], X[r.qd, :])))
    e_law = law.excitation_from_sensed(layout.gains(w), sensed)
    law_rows = ca.vec(es - e_law - layout.feedforward(w) if feedforward else es - e_law)
    return [(rows, np.zeros(rows.numel()), np.zeros(rows.numel())) for rows in (sense_rows, law_rows)]


def _cost(problem: Problem, scheme, mesh: _Mesh, signals, quad_window_s, quad_terminal_s, params, law,
          layout: Layout, w, E, muscle_copies: int = 1) -> dict:
    """Every term of J (formulation section 6), plus a feedback law's feedforward effort and gain price and the
    excitation effort when the problem asks for them (each muscle's excitation counted ``muscle_copies`` times)."""
    terms = cost_mod.cost_terms({name: signals[i, :] for i, name in enumerate(cost_mod.SIGNALS)}, quad_window_s,
                                quad_terminal_s, params)
    if law is not None and law.control.has_feedforward:
        terms["feedforward"] = _feedforward_effort(layout.feedforward(w), scheme, mesh, quad_window_s, params,
                                                   law.control.feedforward_weight)
    if law is not None and law.control.gain_weight > 0 and law.n_gains:
        terms["gain_price"] = _gain_price(law, layout.gains(w))
    if problem.excitation_effort_weight > 0:
        terms["excitation_effort"] = _excitation_effort(E, quad_window_s, params,
                                                        muscle_copies * problem.excitation_effort_weight)
    return terms


def _nlp_functions(problem: Problem, stacked: ca.Function, mesh: _Mesh, w, params, Z, glue: ca.Function) -> tuple:
    """(objective, constraints, structured derivatives or None) of w: the glue on the per-point outputs, with
    exact derivatives from per-point ones (``solver.derivatives: structured``) or CasADi's on the whole graph."""
    n_pts = len(mesh.times)
    if problem.solver.derivatives == "structured":
        derivatives = structured_derivatives(stacked, n_pts, mesh.platform, w, params, Z, glue,
                                             compile_points=problem.solver.compile)
        return derivatives.f, derivatives.g, derivatives  # the glue on cheaper graphs of the point outputs
    objective, g_of_w = glue(w, stacked.map(n_pts)(Z, ca.DM(mesh.platform)), params)
    return objective, g_of_w, None


def _bounds_and_guess(problem: Problem, model: Model, dyn: Dynamics, standing, e_stand: np.ndarray, layout: Layout,
                      x_scale: np.ndarray, u_scale: np.ndarray, knot_times,
                      law) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lbw, ubw, w0): the decision vector's bounds and the initial guess, quiet standing held at every point (the
    first state ``start_offset_deg`` off it when asked; 3D: the standing feet reactions; ``e_stand``: the free
    excitations' standing values)."""
    elastic = problem.tendon == "elastic"
    n_q, n_m, n_pts = model.n_q, model.n_muscles, layout.n_pts
    n_e, n_e_cols, free_constant = layout.n_m, layout.n_e_cols, layout.free_constant
    x_stand = standing.state(elastic)
    x_start = _start_state(problem, model, x_stand)
    lo_x, hi_x = _state_bounds(problem, model, elastic, x_start, n_pts, free_constant)
    outside = (x_start < lo_x[:, 1]) | (x_start > hi_x[:, 1])
    if np.any(outside[:n_q]):
        raise ValueError(f"{problem.file}: start_offset_deg puts {model.coordinates[int(np.argmax(outside))]} "
                         "outside its joint bounds; choose a smaller offset")
    lo_u, hi_u = _control_bounds(model, elastic, len(u_scale), n_pts, free_constant)
    lo_e, hi_e, lo_ec, hi_ec = _excitation_bounds(problem, n_e, n_e_cols, knot_times is not None)
    sx, su = x_scale[:, None], u_scale[:, None]
    lo_g, hi_g = law.gain_bounds() if law else (None, None)
    big = np.full(layout.n_sensed, np.inf)  # the sensed signals are free (defined by their rows)
    ff_bound = np.full(layout.n_feedforward, FEEDFORWARD_BOUND)
    lbw = layout.pack(lo_x / sx, lo_u / su, lo_e, lo_ec, lo_g, -big, -ff_bound)
    ubw = layout.pack(hi_x / sx, hi_u / su, hi_e, hi_ec, hi_g, big, ff_bound)
    u_stand = np.zeros(len(u_scale))
    if model.is_3d:  # the standing feet reactions
        k = n_m if elastic else 0
        u_stand[k:k + dyn.n_c] = standing.multipliers
    x_guess = np.tile(x_stand[:, None], (1, n_pts))
    x_guess[:, 0] = x_start
    w0 = layout.pack(x_guess / sx, np.tile(u_stand[:, None], (1, n_pts)) / su,
                     np.tile(e_stand[:, None], (1, n_e_cols)), e_stand, law.gain_guess() if law else None,
                     np.zeros(layout.n_sensed), np.zeros(layout.n_feedforward))
    return lbw, ubw, w0


#: Rows of the end criteria as constraints: CoM displacement, CoM velocity, trunk angle at the last point.
END_ROWS = 3


def _end_rows(problem: Problem, signals) -> tuple | None:
    """(rows, lower, upper) of the end criteria as constraints (``Problem.end_constraint_limits``): at the last
    point |x| (cm), |xdot| (cm/s), |theta| (as rad) within them, the same figures the verdicts judge
    (``verify.checks``); None without them."""
    lim = problem.end_constraint_limits()
    if lim is None:
        return None
    limit = np.array([lim["com_cm"], lim["com_vel_cm_s"], math.radians(lim["trunk_deg"])])
    i = [cost_mod.SIGNALS.index(k) for k in ("x_cm", "xdot_cm_s", "theta_rad")]
    rows = ca.vertcat(*[signals[k, -1] for k in i])
    return rows, -limit, limit


def _start_state(problem: Problem, model: Model, x_stand: np.ndarray) -> np.ndarray:
    """The state at the window start: quiet standing, with ``start_offset_deg`` added to the posture (at rest,
    the muscles' activations and tendon forces as in quiet standing)."""
    x = x_stand.copy()
    for c, v in problem.start_offset_rad.items():
        x[list(model.coordinates).index(c)] += v
    return x


#: Bound of every feedforward term (excitation units): a term can take an excitation anywhere in [0, 1].
FEEDFORWARD_BOUND = 1.0


def _feedforward_effort(ff_free, scheme, mesh: _Mesh, quad_window_s: np.ndarray, params, weight: float):
    """The feedforward's effort term, ``weight`` x k_mu x s_mu x S[sum_m f_m^2] (``problem.control``): f 0 up to the
    delay's end, the free values at the nodes after it, at the points as the scheme holds excitations."""
    n_delay_nodes = int(np.sum(mesh.nodes <= mesh.t_delay + 1e-12))
    f_nodes = ca.horzcat(ca.MX.zeros(ff_free.shape[0], n_delay_nodes), ff_free)
    return _priced_squares(scheme.midpoint_average(f_nodes), quad_window_s, params, weight)


def _gain_price(law, gains):
    """The price of the optimised law, ``control.gain_weight`` x sum of G^2 (objective units), G the gain matrix per
    signal scale (``FeedbackLaw.gain_matrix``: with synergies the weights times the synergy gains)."""
    return law.control.gain_weight * ca.sumsqr(law.gain_matrix(gains))


def _excitation_effort(E, quad_window_s: np.ndarray, params, weight: float):
    """The optional excitation regularisation, ``weight`` x k_mu x s_mu x S[sum_m e_m^2] over the window
    (``effort.excitation_weight``): the excitations of every muscle at the points. It makes excitation switches
    cost something (measured: it does not make the mesh converge sooner, see benchmarks/README.md); before the
    delay's end the excitations are those of quiet standing (a constant of the cost) unless
    ``delay.excitation: free_constant``."""
    return _priced_squares(E, quad_window_s, params, weight)


def _priced_squares(values, quad_window_s: np.ndarray, params, weight: float):
    """``weight`` x k_mu x s_mu x S[sum_rows values^2]: a sum of squares at the points (one column a point) priced
    like the effort, on the scheme's quadrature weights ``quad_window_s`` (s) over the window."""
    k_mu, s_mu = (params[cost_mod.PARAMETER_NAMES.index(k)] for k in ("k_mu", "s_mu"))
    per_sample = 1.0 / cost_mod.SAMPLE_PERIOD_S
    return weight * k_mu * s_mu * per_sample * ca.mtimes(ca.sum1(values ** 2), ca.DM(quad_window_s))


def _outputs_function(point: ca.Function, w, X, U, E, platform: np.ndarray, P, params, terms: dict) -> ca.Function:
    """w, p -> X, U, E, signals, extra, terms, eq: what a solution reports (the point function
    evaluated once on every point)."""
    *blocks, extra_of_w = point.map(X.shape[1])(X, U, E, ca.DM(platform))
    term_vec = ca.vertcat(*terms.values())
    terms_of_w = ca.Function("terms", [w, P, params], [term_vec])(w, ca.vertcat(*blocks), params)
    return ca.Function("outputs", [w, params], [X, U, E, blocks[3], extra_of_w, terms_of_w, blocks[1]],
                       ["w", "p"], ["X", "U", "E", "signals", "extra", "terms", "eq"])
