"""A solution carried onto a refined mesh as the next mesh's start: states by the scheme's own interpolant,
controls linearly (under the spline: such that every point's own rows hold, from the explicit dynamics on the
sagittal model, by Newton's method on the 3D one), excitations as the transcription holds them (linear between
nodes, or the spline's own coefficients, projected where the spline would leave its bounds at a new point), and
the multipliers as densities (per unit time) re-weighted by the new quadrature weights."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from colloc_balance.solver.refinement_rules import free_node_columns


@dataclass
class Guess:
    """A start for a solve: primal (scaled decision vector) and dual vectors."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray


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
    if spline:
        lo_x, hi_x = (np.asarray(lay.split(b)[0]) * new_ocp.x_scale[:, None] for b in (new_ocp.lbw, new_ocp.ubw))
        x = np.clip(x, lo_x, hi_x)  # the controls must fit the states the start will hold
        consistent = _controls_solving_point_rows if new_ocp.model.is_3d else _consistent_controls
        u = consistent(new_ocp, x, u, excitation_function(sol))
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
    """The spline's excitation variables of ``new_ocp`` from the old ones: the coefficients (they do not depend on
    the mesh), then the points' own excitations: the spline at the new points. A muscle whose spline leaves the
    excitation bounds at a new point has its coefficients projected back (``spline_within_bounds``): a value
    clipped there would leave its row (excitation = spline) off, and the solve would creep pulling that point
    out through its bound (benchmarks/README.md)."""
    from colloc_balance.transcription.spline import design_matrix

    knots = new_ocp.knot_times
    coef = e_old[:, :len(knots) - 1]
    rep = np.argmax(new_ocp.excitation_map, axis=0)
    first = sol.excitations[rep, :1]
    b_old, b_new = (design_matrix(knots, _spline_points(ocp)[1]) for ocp in (sol.ocp, new_ocp))
    coef = spline_within_bounds(first[:, 0], coef, b_old, b_new, new_ocp.problem.bounds.activation)
    values = np.hstack([first, coef]) @ b_new.T
    return np.hstack([coef, values])


#: Below or above the bounds by more than this, a carried spline value is projected (excitation units): above
#: Ipopt's own bound relaxation, so a spline that an optimum holds on its bound is left as it is.
BOUND_SLACK = 1e-6
#: How far inside the bounds a projected spline's values are put (excitation units), scaled at each point by the
#: share of the free coefficients in its value (the first coefficient is fixed, and may be on a bound).
PROJECTION_MARGIN = 1e-4


def spline_within_bounds(first: np.ndarray, coef: np.ndarray, b_old: np.ndarray, b_new: np.ndarray,
                         bounds: tuple[float, float]) -> np.ndarray:
    """The free spline coefficients (muscles x K-1) with which every muscle's values at the new points
    (``b_new @ [first, c]``) lie within ``bounds`` (excitation units). A muscle already inside (to
    ``BOUND_SLACK``) keeps its coefficients exactly; the others get those closest to their values at the old
    points (least squares over ``b_old``'s rows), inside the bounds by ``PROJECTION_MARGIN``. The first
    coefficient (the delay's constant excitation) stays fixed, so the margin shrinks where it dominates; with
    the B-splines non-negative and summing to one, those bounds can always be met."""
    from scipy.optimize import minimize

    lo, hi = bounds

    def inside(m: int, c: np.ndarray) -> bool:
        values = b_new @ np.r_[first[m], c]
        return bool(values.min() >= lo - BOUND_SLACK and values.max() <= hi + BOUND_SLACK)

    out = np.array(coef, float)
    margin = PROJECTION_MARGIN * (1.0 - b_new[:, 0])
    a_old, a_new = b_old[:, 1:], b_new[:, 1:]
    for m in range(out.shape[0]):
        if inside(m, out[m]):
            continue
        target = b_old @ np.r_[first[m], out[m]] - b_old[:, 0] * first[m]
        fixed_new = b_new[:, 0] * first[m]
        rows = [{"type": "ineq", "fun": lambda c: a_new @ c + fixed_new - (lo + margin), "jac": lambda c: a_new},
                {"type": "ineq", "fun": lambda c: hi - margin - a_new @ c - fixed_new, "jac": lambda c: -a_new}]
        res = minimize(lambda c: 0.5 * np.sum((a_old @ c - target) ** 2), out[m],
                       jac=lambda c: a_old.T @ (a_old @ c - target), constraints=rows, method="SLSQP",
                       options={"maxiter": 200, "ftol": 1e-14})
        if inside(m, res.x):
            out[m] = res.x  # else (not met) the values stay clipped, as without the projection
    return out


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


def _controls_solving_point_rows(ocp, x: np.ndarray, u: np.ndarray, e_of_t, newton_steps: int = 8) -> np.ndarray:
    """The controls (physical, n_u x points) with which every point's own equality rows hold at the carried states
    ``x`` under the excitations e(t), for models whose controls include the feet constraints' multipliers (3D):
    the rows (inverse dynamics, contraction, the constraints' accelerations, the root foot's balance) are as many
    as the controls, so each point's controls solve them by Newton's method from ``u`` (linear in the joint
    accelerations and multipliers, nonlinear in the tendon-force rates). A point whose rows cannot be solved
    (singular) keeps ``u``."""
    import casadi as ca

    from colloc_balance.transcription.point import point_function

    point = point_function(ocp.model, ocp.dyn, ocp.elastic, ocp.com0_x_m, ocp.problem.support,
                           ocp.problem.effort_measure)
    xs, us, es, ps = (ca.SX.sym(name, point.size1_in(i)) for i, name in enumerate("xuep"))
    eq = point(xs, us, es, ps)[1]
    if eq.numel() != us.numel():
        return u
    n_pts, n_u = len(ocp.times), us.numel()
    rows = ca.Function("point_eq", [xs, us, es, ps], [eq, ca.jacobian(eq, us)]).map(n_pts)
    e = np.column_stack([e_of_t(t) for t in ocp.times])
    out = np.array(u, float)
    for _ in range(newton_steps):
        r, jac = (np.array(v) for v in rows(x, out, e, ocp.platform))
        if np.max(np.abs(r)) < 1e-12:
            break
        blocks = jac.reshape(n_u, n_pts, n_u).transpose(1, 0, 2)  # per point: d rows / d controls
        step = np.zeros_like(out)
        for j in range(n_pts):
            try:
                step[:, j] = np.linalg.solve(blocks[j], -r[:, j])
            except np.linalg.LinAlgError:
                pass
        out += step
    r = np.array(rows(x, out, e, ocp.platform)[0])
    return np.where(np.isfinite(r).all(axis=0) & (np.max(np.abs(r), axis=0) < 1e-6), out, u)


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
