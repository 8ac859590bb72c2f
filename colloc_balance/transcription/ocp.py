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
from colloc_balance.model.model import Model
from colloc_balance.model.schema import load_model
from colloc_balance.dynamics import symmetry as symmetry_mod
from colloc_balance.problem.problem import Problem
from colloc_balance.transcription.standing import StandingSolution, solve_standing
from colloc_balance.transcription.derivatives import NLPDerivatives, structured_derivatives
from colloc_balance.transcription import spline as spline_mod
from colloc_balance.transcription.schemes import SCHEMES
from colloc_balance.transcription.bounds import bounds_and_guess
from colloc_balance.transcription.layout import Layout, excitation_map, variables_of
from colloc_balance.transcription.mesh import CollocationMesh, collocation_mesh
from colloc_balance.transcription.point import extra_names, point_function, stacked_point_function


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
    #: rows of one point's outputs (``point.point_function``): state derivatives, equalities, inequalities, signals
    point_rows: tuple = ()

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


def _excitation_columns(problem: Problem, mesh: CollocationMesh) -> tuple[int, np.ndarray | None]:
    """(number of free excitation columns, spline knot times or None)."""
    if problem.excitation.parameterisation == "spline":
        # the coefficients, then the excitation at every point after the delay (section 5)
        n_after = int(np.sum(mesh.times > mesh.t_delay + 1e-12))
        return problem.excitation.knots - 1 + n_after, np.linspace(mesh.t_delay, problem.t_end_s,
                                                                   problem.excitation.knots)
    return int(np.sum(mesh.nodes > mesh.t_delay + 1e-12)), None


def _excitations_at_points(problem: Problem, scheme, mesh: CollocationMesh, e_delay, e_free, knot_times):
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


def _law_at_midpoints(law, layout, w, E, mesh: CollocationMesh, feedforward: bool):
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


def _constraints(scheme, mesh: CollocationMesh, X, x_scale: np.ndarray, xdot, eq, ineq, more_rows: list) -> tuple:
    """(g, lbg, ubg): defects (scaled like the states they tie), inverse-dynamics and contraction
    residuals, support margins (>= 0), then ``more_rows`` (g, lbg, ubg) blocks."""
    defects = scheme.defects(X, xdot, mesh.h)
    defects = defects / ca.DM(np.tile(x_scale, defects.shape[0] // len(x_scale)))
    blocks = [(defects, np.zeros(defects.shape[0]), np.zeros(defects.shape[0])),
              (ca.vec(eq), np.zeros(eq.numel()), np.zeros(eq.numel())),
              (ca.vec(ineq), np.zeros(ineq.numel()), np.full(ineq.numel(), np.inf))] + more_rows
    return ca.vertcat(*[b[0] for b in blocks]), np.concatenate([b[1] for b in blocks]), \
        np.concatenate([b[2] for b in blocks])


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
    mesh = collocation_mesh(problem, scheme)
    n_pts = len(mesh.times)
    rows_x = StateRows.of(model, elastic)
    standing, com0_x = _quiet_standing(problem, model, dyn, elastic, float(mesh.platform[0, 0]), standing)
    x_scale, u_scale, state_names, control_names = variables_of(model, elastic)
    free_constant = problem.delay.excitation == "free_constant"
    n_e_cols, knot_times = _excitation_columns(problem, mesh)
    emap = excitation_map(model, problem.excitation.legs)
    n_e = emap.shape[1]
    representative = np.argmax(emap, axis=0)  # one muscle per free excitation row
    law = _feedback_law(problem, model, dyn, scheme, mesh, standing, representative) if problem.control.feedback \
        else None
    feedforward = law is not None and law.control.has_feedforward
    layout = _layout(len(x_scale), len(u_scale), n_pts, n_e, n_e_cols, free_constant, law)

    # ---- decision vector and the point arguments (affine in w)
    w = ca.MX.sym("w", layout.size)
    xs, us, es, e_const_s = layout.split(w)
    X = xs * ca.repmat(ca.DM(x_scale), 1, n_pts)
    U = us * ca.repmat(ca.DM(u_scale), 1, n_pts)
    e_stand = standing.excitation[representative]
    E, more_rows = _muscle_excitations(problem, scheme, mesh, layout, w, X, rows_x, emap, e_const_s, es,
                                       ca.DM(e_stand), knot_times, law)
    Z = ca.vertcat(X, U, E)

    # ---- constraints and cost, written on the stacked point outputs P
    point = point_function(model, dyn, elastic, com0_x, problem.support, problem.effort_measure)
    stacked = stacked_point_function(point)
    P = ca.MX.sym("P", stacked.size1_out(0), n_pts)
    point_rows = tuple(point.size1_out(i) for i in range(4))
    rows = np.cumsum((0,) + point_rows)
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

    lbw, ubw, w0 = bounds_and_guess(problem, model, dyn, standing, e_stand, layout, x_scale, u_scale, knot_times,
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
               term_names=tuple(terms), n_end_rows=0 if end_rows is None else END_ROWS, half=half,
               point_rows=point_rows)


def _layout(n_x: int, n_u: int, n_pts: int, n_e: int, n_e_cols: int, free_constant: bool, law) -> Layout:
    """The decision vector's layout: the states, controls and free excitations, and with a feedback law its gains,
    sensed signals, feedforward terms and free midpoints."""
    feedforward = law is not None and law.control.has_feedforward
    return Layout(n_x=n_x, n_u=n_u, n_pts=n_pts, n_m=n_e, n_e_cols=n_e_cols, free_constant=free_constant,
                  n_gains=law.n_gains if law else 0, n_sensed=law.n_s * n_pts if law else 0,
                  n_feedforward=n_e * n_e_cols if feedforward else 0, n_mid_cols=len(law.mid_times_s) if law else 0)


def _muscle_excitations(problem: Problem, scheme, mesh: CollocationMesh, layout: Layout, w, X, rows_x: StateRows,
                        emap: np.ndarray, e_const_s, es, e_stand, knot_times, law) -> tuple:
    """(every muscle's excitation at every point, the rows that tie them: the spline's, the law's midpoints', the
    static start of ``free_constant``) from the free excitation variables ``es`` (and ``e_const_s``)."""
    free_constant = problem.delay.excitation == "free_constant"
    n_m, n_e = emap.shape
    e_delay = e_const_s if free_constant else e_stand
    E, more_rows = _excitations_at_points(problem, scheme, mesh, e_delay, es, knot_times)
    if law is not None and law.mid_delay_map is not None:
        E, mid_rows = _law_at_midpoints(law, layout, w, E, mesh, law.control.has_feedforward)
        more_rows.append(mid_rows)
    if n_e != n_m:
        E = ca.mtimes(ca.DM(emap), E)
    if free_constant:  # static equilibrium at t0: activation equals the constant excitation
        e0 = ca.mtimes(ca.DM(emap), e_delay) if n_e != n_m else e_delay
        more_rows.append((X[rows_x.a, 0] - e0, np.zeros(n_m), np.zeros(n_m)))
    return E, more_rows


def _feedback_law(problem: Problem, model: Model, dyn: Dynamics, scheme, mesh: CollocationMesh, standing, representative):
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


def _cost(problem: Problem, scheme, mesh: CollocationMesh, signals, quad_window_s, quad_terminal_s, params, law,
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


def _nlp_functions(problem: Problem, stacked: ca.Function, mesh: CollocationMesh, w, params, Z, glue: ca.Function) -> tuple:
    """(objective, constraints, structured derivatives or None) of w: the glue on the per-point outputs, with
    exact derivatives from per-point ones (``solver.derivatives: structured``) or CasADi's on the whole graph."""
    n_pts = len(mesh.times)
    if problem.solver.derivatives == "structured":
        derivatives = structured_derivatives(stacked, n_pts, mesh.platform, w, params, Z, glue,
                                             compile_points=problem.solver.compile)
        return derivatives.f, derivatives.g, derivatives  # the glue on cheaper graphs of the point outputs
    objective, g_of_w = glue(w, stacked.map(n_pts)(Z, ca.DM(mesh.platform)), params)
    return objective, g_of_w, None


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


def _feedforward_effort(ff_free, scheme, mesh: CollocationMesh, quad_window_s: np.ndarray, params, weight: float):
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
