"""Forward-simulation re-check of an optimum and the acceptance verdicts (formulation section 8).

The optimised excitations are replayed exactly as the transcription represents them
(linear between mesh nodes, or the not-a-knot cubic spline through the knots after the delay), from
the same initial state, through the explicit dynamics

    qdd = M(q)^-1 (muscle moments + passive moments - bias(q, qd, platform))
    da/dt = activation dynamics(e(t), a)
    dft/dt = explicit contraction dynamics(a, ft, l_mt, v_mt)       (elastic tendon)

with scipy's variable-step stiff integrator (Radau IIA, order 5) and the CasADi Jacobian.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from colloc_balance.dynamics.system import mass_matrix_and_bias
from colloc_balance.transcription.spline import knot_values, spline_function
from colloc_balance.verify.integrate import radau

#: Radau tolerances of the open-loop replay and the per-interval check: their figures (leave time, per-interval
#: error) do not move at tighter ones (benchmarks/notes/constants.md).
RTOL = 1e-6
ATOL = 1e-8
#: The simulation is stopped (and reported as diverged) once a joint angle leaves +-180 deg.
DIVERGED_RAD = np.pi


@dataclass
class ForwardResult:
    times: np.ndarray       # s, the collocation points
    states: np.ndarray      # n_x x n_pts, same layout as the collocation states
    signals: dict           # x_cm, xdot_cm_s, theta_rad at the points
    success: bool
    message: str
    max_joint_gap_deg: float
    n_rhs: int
    gap_deg: np.ndarray  # largest joint-angle gap at each point (deg), nan after a failure


def excitation_function(sol):
    """e(t) (n_m,) as the transcription represents the optimised excitations."""
    ocp = sol.ocp
    t_delay = ocp.problem.t_start_s + ocp.problem.delay.duration_s
    e_delay = sol.excitations[:, 0].copy()
    if ocp.knot_times is not None:
        spline = spline_function(ocp.knot_times, spline_coefficients(sol))

        def e_of_t(t: float) -> np.ndarray:
            return e_delay if t <= t_delay else spline(min(t, ocp.knot_times[-1]))
        return e_of_t
    cols = ocp.scheme.node_columns(len(ocp.nodes))
    e_nodes = sol.excitations[:, cols]
    nodes = ocp.nodes
    if ocp.layout.n_mid_cols:  # the law sets the midpoints too: the quadratic through node, midpoint and node
        e_pts = sol.excitations

        def e_quadratic(t: float) -> np.ndarray:
            k = int(np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2))
            s = (t - nodes[k]) / (nodes[k + 1] - nodes[k])
            return ((2 * s - 1) * (s - 1) * e_pts[:, 2 * k] + 4 * s * (1 - s) * e_pts[:, 2 * k + 1]
                    + s * (2 * s - 1) * e_pts[:, 2 * k + 2])
        return e_quadratic

    def e_of_t(t: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(nodes, t, side="right") - 1, 0, len(nodes) - 2))
        s = (t - nodes[k]) / (nodes[k + 1] - nodes[k])
        return (1 - s) * e_nodes[:, k] + s * e_nodes[:, k + 1]
    return e_of_t


def spline_coefficients(sol) -> np.ndarray:
    """The B-spline coefficients (n_m x knots) of every muscle's excitation after the delay
    (``transcription.spline``; the first column is the delay excitation). Only for the spline parameterisation."""
    ocp = sol.ocp
    _, _, e_free, _ = ocp.layout.split(sol.w)
    e_free = np.asarray(e_free)[:, :len(ocp.knot_times) - 1]  # (then the points' own excitation variables)
    e_free = e_free if ocp.excitation_map is None else ocp.excitation_map @ e_free
    return np.hstack([sol.excitations[:, :1], e_free])


def spline_knot_values(sol) -> np.ndarray:
    """Every muscle's excitation at the spline's knots (n_m x knots): the values the not-a-knot cubic
    interpolates. Only for the spline parameterisation."""
    return knot_values(sol.ocp.knot_times, spline_coefficients(sol))


def kept_on(ocp, name: str, build):
    """``build(ocp)``, computed once per OCP and kept on it as the attribute ``name``."""
    cached = getattr(ocp, name, None)
    if cached is None:
        cached = build(ocp)
        setattr(ocp, name, cached)
    return cached


def explicit_dynamics(ocp) -> tuple[ca.Function, ca.Function]:
    """(f, df/dy): ydot = f(y, e, plat) for y = [q, qd, a(, ft)]. Built once per OCP and kept on it (the
    three forward checks share it; its symbolic Jacobian is most of the 3D checks' set-up)."""
    return kept_on(ocp, "_explicit_dynamics", _build_explicit_dynamics)


def _build_explicit_dynamics(ocp) -> tuple[ca.Function, ca.Function]:
    y, e, plat, ydot = explicit_ydot(ocp)
    f = ca.Function("explicit", [y, e, plat], [ydot])
    jac = ca.Function("explicit_jac", [y, e, plat], [ca.jacobian(ydot, y)])
    return f, jac


def explicit_ydot(ocp) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """(y, e, plat, ydot): the explicit dynamics as symbols, the accelerations by a symbolic solve."""
    p = _explicit_parts(ocp)
    n_q = ocp.model.n_q
    qdd = ca.solve(p["kkt"], p["right"])[:n_q]  # 3D: below them the constraint forces
    return p["y"], p["e"], p["plat"], ca.vertcat(p["y"][n_q:2 * n_q], qdd, p["rest"])


def _explicit_parts(ocp) -> dict:
    """The explicit dynamics in parts, as symbols: y, e, plat, the system K(q) z = right(y, plat) whose first n_q
    entries of z are the accelerations (K the mass matrix; 3D: with the feet constraints, ``constrained_system``)
    and ``rest`` = [activation rates; tendon-force rates]."""
    dyn, model = ocp.dyn, ocp.model
    n_m = model.n_muscles
    elastic, r = ocp.elastic, ocp.rows
    y, e, plat = ca.SX.sym("y", r.size), ca.SX.sym("e", n_m), ca.SX.sym("plat", 3)
    q, qd, a = y[r.q], y[r.qd], y[r.a]
    l_mt, v_mt, _ = dyn.paths(q, qd)
    if elastic:
        ft = y[r.ft]
        dft = dyn.tendon_force_rate(a, ft, l_mt, v_mt)
    else:
        ft = dyn.rigid_tendon_force(a, l_mt, v_mt)
    mass, bias = mass_matrix_and_bias(dyn)
    rhs = dyn.muscle_moments(q, ft) + dyn.passive(q, qd) - bias(q, qd, plat[0], plat[1], plat[2])
    kkt, right = constrained_system(dyn, mass(q), rhs, q, qd) if model.is_3d else (mass(q), rhs)
    rest = ca.vertcat(dyn.activation_rate(e, a), dft if elastic else ca.SX.zeros(0))
    return {"y": y, "e": e, "plat": plat, "q": q, "kkt": kkt, "right": right, "rest": rest}


def explicit_numeric(ocp):
    """(f, df/dy) of the explicit dynamics as numpy callables of (y, e, plat). On the sagittal model they are
    ``explicit_dynamics``'s; on the 3D model they equal those to rounding but skip its symbolic solve: the
    accelerations come from a numeric solve of
    K(q) z = r(y, plat) (K the mass matrix, 3D: with the feet constraints, ``constrained_system``),
    and their Jacobian from dz/dy = K^-1 (dr/dy - d(K z)/dq dq/dy) at the solved z. The 3D symbolic Jacobian has
    6.8 M instructions: measured on one machine under load, it builds in 14.5 s and takes 91 ms a call, the
    numeric parts 3.0 s and 13 ms. Built once per OCP and kept on it; each call returns new arrays."""
    return kept_on(ocp, "_explicit_numeric", _build_explicit_numeric)[:2]


def explicit_numeric_ab(ocp):
    """(f, ab) with ab(y, e, plat) -> (df/dy, df/de), numpy (``explicit_numeric``; only the activation dynamics
    depend on the excitations, so df/de is their diagonal block). The stabilised replay and the feedback report
    share them."""
    f, _, ab = kept_on(ocp, "_explicit_numeric", _build_explicit_numeric)
    return f, ab


def _build_explicit_numeric(ocp):
    if not ocp.model.is_3d:  # the symbolic solve is small here and its Jacobian 3x faster than the numeric one
        return _symbolic_as_numeric(ocp)
    return numeric_solve_parts(ocp)


def numeric_solve_parts(ocp):
    """(f, df/dy, ab) by the numeric solve of ``explicit_numeric`` (any model; the 3D model's path)."""
    n_q, n_m = ocp.model.n_q, ocp.model.n_muscles
    parts = _explicit_parts(ocp)
    y, e, plat, q, kkt, right, rest = (parts[k] for k in ("y", "e", "plat", "q", "kkt", "right", "rest"))
    n_y = y.shape[0]
    z = ca.SX.sym("z", kkt.shape[0])
    kkt_f = numeric(ca.Function("kkt", [q], [ca.densify(kkt)]))
    right_f = numeric(ca.Function("right", [y, plat], [right]))
    rest_f = numeric(ca.Function("rest", [y, e], [rest]))
    right_jac = numeric(ca.Function("right_jac", [y, plat], [ca.jacobian(right, y)]))
    kz_f = numeric(ca.Function("kz_q", [q, z], [ca.jacobian(kkt @ z, q)]))
    rest_jac = numeric(ca.Function("rest_jac", [y, e], [ca.jacobian(rest, y), ca.jacobian(rest, e)]))

    def f(yv, ev, pv):
        zv = np.linalg.solve(kkt_f(yv[:n_q])[0], right_f(yv, pv)[0])
        return np.concatenate([yv[n_q:2 * n_q], zv[:n_q], rest_f(yv, ev)[0]])

    def df_dy(yv, ev, pv):
        k = kkt_f(yv[:n_q])[0].copy()
        zv = np.linalg.solve(k, right_f(yv, pv)[0])
        dr = right_jac(yv, pv)[0].copy()
        dr[:, :n_q] -= kz_f(yv[:n_q], zv)[0]
        out = np.zeros((n_y, n_y))
        out[np.arange(n_q), n_q + np.arange(n_q)] = 1.0
        out[n_q:2 * n_q] = np.linalg.solve(k, dr)[:n_q]
        out[2 * n_q:] = rest_jac(yv, ev)[0]
        return out

    def ab(yv, ev, pv):
        b = np.zeros((n_y, n_m))
        b[2 * n_q:] = rest_jac(yv, ev)[1]
        return df_dy(yv, ev, pv), b
    return f, df_dy, ab


def _symbolic_as_numeric(ocp):
    """``explicit_dynamics``'s symbolic functions behind the numeric callables' interface (f, df/dy, ab)."""
    f_fn, a_fn = explicit_dynamics(ocp)
    y, e, p = ca.SX.sym("y", f_fn.size1_in(0)), ca.SX.sym("e", f_fn.size1_in(1)), ca.SX.sym("p", 3)
    f_c, a_c = numeric(f_fn), numeric(a_fn)
    ab_c = numeric(ca.Function("explicit_ab", [y, e, p], [a_fn(y, e, p), ca.jacobian(f_fn(y, e, p), e)]))

    def ab(yv, ev, pv):
        a, b = ab_c(yv, ev, pv)
        return a.copy(), b.copy()
    return (lambda yv, ev, pv: f_c(yv, ev, pv)[0].copy()), (lambda yv, ev, pv: a_c(yv, ev, pv)[0].copy()), ab


def constrained_system(dyn, mass, rhs, q, qd):
    """(K, right) of a 3D model's accelerations: the feet constraints at acceleration level with Baumgarte
    stabilisation, exactly as the collocation imposes them (``dynamics.constraints``),

        [ M  -J^T ] [ qdd    ]   [ rhs                                 ]
        [ J   0   ] [ lambda ] = [ -dJ/dt qd - 2 b J qd - b^2 phi(q) ],   b = BAUMGARTE_RATE."""
    from colloc_balance.dynamics.constraints import BAUMGARTE_RATE

    phi, jac = dyn.constraints(q)
    n_c = jac.shape[0]
    b = BAUMGARTE_RATE
    kkt = ca.vertcat(ca.horzcat(mass, -jac.T), ca.horzcat(jac, ca.SX.zeros(n_c, n_c)))
    right = ca.vertcat(rhs, -dyn.constraint_bias(q, qd) - 2 * b * (jac @ qd) - b * b * phi)
    return kkt, right


def constrained_accelerations(dyn, mass, rhs, q, qd):
    """qdd of a 3D model (``constrained_system``), solved symbolically (CasADi's ``solve``)."""
    kkt, right = constrained_system(dyn, mass, rhs, q, qd)
    return ca.solve(kkt, right)[:mass.shape[0]]


def numeric(fn: ca.Function):
    """A fast numpy wrapper of a CasADi Function of vector inputs: call(*arrays) -> tuple of dense
    arrays (vectors for column outputs). It evaluates through the Function's buffer, ~20 us a call
    instead of ~75 us for the plain call with its DM conversions (the integrators call it thousands
    of times). The returned arrays are reused by the next call: copy what you keep."""
    buf, evaluate = fn.buffer()
    n_in, n_out = fn.n_in(), fn.n_out()
    args = [np.zeros(fn.nnz_in(i)) for i in range(n_in)]
    nz = [np.zeros(fn.nnz_out(i)) for i in range(n_out)]
    for i in range(n_in):
        buf.set_arg(i, memoryview(args[i]))
    for i in range(n_out):
        buf.set_res(i, memoryview(nz[i]))
    shapes = [fn.size_out(i) for i in range(n_out)]
    dense = [np.zeros(sh) for sh in shapes]
    where = []
    for i in range(n_out):
        sp = fn.sparsity_out(i)
        where.append(None if sp.is_dense() else (np.array(sp.row()), np.array(sp.get_col())))

    def call(*inputs, _keep=(buf, fn)):  # the buffer must outlive every call of ``evaluate``
        for a, x in zip(args, inputs):
            a[:] = x
        evaluate()
        out = []
        for i in range(n_out):
            if where[i] is None:
                out.append(nz[i].reshape(shapes[i], order="F") if shapes[i][1] > 1 else nz[i])
            else:
                dense[i][where[i]] = nz[i]
                out.append(dense[i])
        return tuple(out)
    return call


def ode_closures(ocp, e_of_t, functions=None, perturbation=None):
    """(rhs(t, y), jacobian(t, y), call counter) of the explicit dynamics under e(t) and the platform
    (the problem's, or ``perturbation``); ``functions`` = a prebuilt ``explicit_dynamics(ocp)`` pair for
    callers that simulate many times."""
    if functions is None:
        f, jac = explicit_numeric(ocp)
    else:
        f, jac = ((lambda *a, _c=numeric(fn): _c(*a)[0].copy()) for fn in functions)
    plat = (perturbation or ocp.problem.perturbation).at
    calls = [0]

    def rhs(t, y):
        calls[0] += 1
        return f(y, e_of_t(t), plat(t))

    def jacobian(t, y):
        return jac(y, e_of_t(t), plat(t))

    return rhs, jacobian, calls


def forward_simulate(sol, excitation=None, perturbation=None, stop_gap_deg: float | None = None) -> ForwardResult:
    """Integrate the explicit dynamics with the solution's excitations (or ``excitation(t)``), under the
    problem's platform motion (or ``perturbation``); ``stop_gap_deg``: stop at the first node where a joint
    angle is further than this from the collocation trajectory (the rest is left nan)."""
    ocp = sol.ocp
    rhs, jacobian, n_calls = ode_closures(ocp, excitation or excitation_function(sol), perturbation=perturbation)
    y0 = sol.states[:, 0].copy()
    times = ocp.times
    out = np.full((len(y0), len(times)), np.nan)
    out[:, 0] = y0
    nodes = ocp.nodes
    y = y0
    ok, msg = True, "ok"
    # integrate node to node: the excitation has kinks at the nodes only
    for k in range(len(nodes) - 1):
        idx = np.where((times > nodes[k] - 1e-12) & (times <= nodes[k + 1] + 1e-12))[0]
        res = radau(rhs, (nodes[k], nodes[k + 1]), y, jac=jacobian, rtol=RTOL, atol=ATOL, t_eval=times[idx],
                    dense_output=False)
        if not res.success:
            ok, msg = False, f"integration failed at t = {nodes[k]:.3f} s: {res.message}"
            break
        if np.max(np.abs(res.y[:ocp.model.n_q])) > DIVERGED_RAD:
            out[:, idx] = res.y
            ok, msg = False, f"diverged: a joint angle passed {np.degrees(DIVERGED_RAD):.0f} deg at t = {nodes[k + 1]:.3f} s"
            break
        out[:, idx] = res.y
        y = res.y[:, -1]
        if stop_gap_deg is not None:
            gap_k = np.degrees(np.max(np.abs(res.y[:ocp.model.n_q] - sol.states[:ocp.model.n_q, idx])))
            if gap_k > stop_gap_deg:
                ok, msg = False, (f"stopped at t = {nodes[k + 1]:.3f} s: a joint angle is {gap_k:.0f} deg from the "
                                  f"optimum (more than {stop_gap_deg:g} deg: diverged)")
                break
    signals = forward_signals(ocp, out, None if perturbation is None else platform_at(perturbation, times))
    n_q = ocp.model.n_q
    gap_t = np.degrees(np.max(np.abs(out[:n_q] - sol.states[:n_q]), axis=0))
    gap = float(np.nanmax(gap_t))  # up to the failure, if the integration stopped
    return ForwardResult(times.copy(), out, signals, ok, msg, gap, n_calls[0], gap_t)


def interval_check(sol, excitation=None) -> np.ndarray:
    """Largest joint-angle error (deg) of each mesh interval when integrated alone from the
    collocation state at its first node (a multiple-shooting view of the transcription error,
    insensitive to the open-loop instability that the whole-window simulation amplifies), under the
    excitations e(t) (n_m,) of ``excitation`` (default the collocation's own, ``excitation_function``)."""
    ocp = sol.ocp
    rhs, jacobian, _ = ode_closures(ocp, excitation or excitation_function(sol))
    n_q = ocp.model.n_q
    cols = ocp.scheme.node_columns(len(ocp.nodes))
    errs = []
    for k in range(len(ocp.nodes) - 1):
        y0 = sol.states[:, cols[k]]
        res = radau(rhs, (ocp.nodes[k], ocp.nodes[k + 1]), y0, jac=jacobian, rtol=RTOL, atol=ATOL)
        end = res.y[:, -1] if res.success else np.full_like(y0, np.nan)
        errs.append(float(np.degrees(np.max(np.abs(end[:n_q] - sol.states[:n_q, cols[k + 1]])))))
    return np.array(errs)


def platform_at(perturbation, times: np.ndarray) -> np.ndarray:
    """3 x len(times): platform position (m), velocity (m/s), acceleration (m/s^2)."""
    return np.vstack(perturbation.evaluate(times))


def forward_signals(ocp, states: np.ndarray, platform: np.ndarray | None = None) -> dict:
    """x (cm), xdot (cm/s), theta (rad) of state columns (qdd not needed for these), relative to the
    problem's platform at the points (or ``platform``, 3 x columns)."""
    dyn, n_q = ocp.dyn, ocp.model.n_q
    platform = ocp.platform if platform is None else platform
    x_cm, xd_cm, th = [], [], []
    z = np.zeros(n_q)
    for j in range(states.shape[1]):
        q, qd = states[:n_q, j], states[n_q:2 * n_q, j]
        if np.any(np.isnan(q)):
            x_cm.append(np.nan), xd_cm.append(np.nan), th.append(np.nan)
            continue
        xp, vp, _ = platform[:, j]
        c, cv, _ = dyn.com(q, qd, z, xp, vp, 0.0)
        c, cv = np.array(c).ravel(), np.array(cv).ravel()
        axis = np.asarray(ocp.model.platform_axis)
        x_cm.append(100 * (float((c - axis * xp) @ axis) - ocp.com0_x_m))
        xd_cm.append(100 * (float(cv @ axis) - vp))
        th.append(float(dyn.hat(q, qd)[0]))
    return {"x_cm": np.array(x_cm), "xdot_cm_s": np.array(xd_cm), "theta_rad": np.array(th)}
