"""The balance problem as an OpenSim model and a Moco study (worker side: imports opensim, never casadi).

The model is written in the platform's frame: the foot is welded to ground and every body carries
the inertial (d'Alembert) force -m_i a_p(t) x at its mass centre (``PrescribedForce``), which is the
same mechanics as a platform body with prescribed translation. (Moco turns a prescribed coordinate
into a kinematic constraint; on a one-link pendulum on such a platform MocoCasADiSolver did not
converge in 500 iterations, so the inertial-force form is used.) The weld sits at the ground origin
offset so that the whole-body CoM starts at x = 0: Moco's ``com_position`` x is then the formulation's x.

Muscles: ``DeGrooteFregly2016Muscle`` on a ``FunctionBasedPath`` whose length is the model file's
polynomial as a ``MultivariatePolynomialFunction`` (moment arms are its derivatives, as ours).
Passive joint moments: ``ExpressionBasedCoordinateForce`` with the model file's formula.
Used by ``worker`` tasks ``moco_dynamics`` (equivalence check) and ``moco_solve``.
"""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from colloc_balance.opensim import import_opensim as _osim  # imports opensim only when called

PRIMES = (2, 3, 5, 7)


def _vector(values):
    osim = _osim()
    v = osim.Vector(len(values), 0.0)
    for i, x in enumerate(values):
        v.set(i, float(x))
    return v


def polynomial_term_order(dimension: int, order: int) -> list[tuple[int, ...]]:
    """Exponent tuples of OpenSim's MultivariatePolynomialFunction coefficients, in its order
    (found by evaluating each unit coefficient vector at distinct primes and factorising)."""
    osim = _osim()
    from math import comb

    n = comb(order + dimension, dimension)
    x = _vector(PRIMES[:dimension])
    terms = []
    for k in range(n):
        c = [0.0] * n
        c[k] = 1.0
        val = int(round(osim.MultivariatePolynomialFunction(_vector(c), dimension, order).calcValue(x)))
        exps = []
        for p in PRIMES[:dimension]:
            e = 0
            while val % p == 0:
                val //= p
                e += 1
            exps.append(e)
        terms.append(tuple(exps))
    return terms


def path_function(exponents: list[list[int]], coefficients_m: list[float]):
    """Our path polynomial (terms of exponents with coefficients) as a MultivariatePolynomialFunction."""
    osim = _osim()
    dim = len(exponents[0])
    order = max(sum(e) for e in exponents)
    terms = polynomial_term_order(dim, order)
    coeffs = np.zeros(len(terms))
    index = {t: i for i, t in enumerate(terms)}
    for e, c in zip(exponents, coefficients_m):
        coeffs[index[tuple(e)]] += c
    return osim.MultivariatePolynomialFunction(_vector(coeffs), dim, order)


def _time_function(times_s, values):
    """Piecewise-linear function of time through the samples."""
    osim = _osim()
    f = osim.PiecewiseLinearFunction()
    for t, v in zip(times_s, values):
        f.addPoint(float(t), float(v))
    return f


def coordinate_paths(doc: dict) -> dict[str, str]:
    return {j["coordinate"]: f"/jointset/{j['name']}/{j['coordinate']}" for j in doc["joints"]}


def build_balance_model(doc: dict, com0_x_m: float, accel_times_s, accel_m_s2, toe_weld: bool = True,
                        tendon_mode: str = "implicit"):
    """OpenSim model of the model file ``doc`` (parsed YAML) in the platform frame.

    ``accel_times_s``/``accel_m_s2``: platform acceleration samples (linear interpolation, so sample
    finely). The foot is welded at its toe point (``toe_weld``) or heel point on the sole, so the
    weld's reaction moment about that point bounds the CoP on that side."""
    osim = _osim()
    m = osim.Model()
    m.setName(doc["name"] + "_moco")
    m.setGravity(osim.Vec3(*doc["gravity_m_s2"]))
    bodies = add_bodies(m, doc)
    contact = doc["contact"]
    sole_point = [contact["toe_x_m"] if toe_weld else contact["heel_x_m"], contact["sole_y_m"], 0.0]
    root_in_ground = np.array(doc["root_offset_m"], float) - np.array([com0_x_m, 0.0, 0.0])
    weld = osim.WeldJoint("root_weld", m.getGround(), osim.Vec3(*(root_in_ground + sole_point)), osim.Vec3(0),
                          bodies[doc["root"]], osim.Vec3(*sole_point), osim.Vec3(0))
    m.addJoint(weld)
    for j in doc["joints"]:
        add_joint(m, j, bodies)
    # inertial force of the accelerating platform frame on every body
    accel = np.asarray(accel_m_s2, float)
    for b in doc["bodies"]:
        pf = osim.PrescribedForce(f"inertial_{b['name']}", bodies[b["name"]])
        pf.setPointIsInGlobalFrame(False)
        pf.setForceIsInGlobalFrame(True)
        pf.setPointFunctions(osim.Constant(b["com_m"][0]), osim.Constant(b["com_m"][1]), osim.Constant(b["com_m"][2]))
        pf.setForceFunctions(_time_function(accel_times_s, -b["mass_kg"] * accel), osim.Constant(0.0),
                             osim.Constant(0.0))
        m.addForce(pf)
    paths = coordinate_paths(doc)
    for pm in doc["passive_moments"]["coordinates"]:
        c = pm["coordinate"]
        expr = (f"{pm['k1_N_m']}*exp({pm['k2_per_rad']}*(q-({pm['theta2_rad']})))"
                f"+{pm['k3_N_m']}*exp({pm['k4_per_rad']}*(q-({pm['theta1_rad']})))"
                f"-{pm['damping_N_m_s_per_rad']}*qdot")
        f = osim.ExpressionBasedCoordinateForce(c, expr)
        f.setName(f"passive_{c}")
        m.addForce(f)
    mm = doc["muscle_model"]
    for mu in doc["muscles"]:
        fbp = osim.FunctionBasedPath()
        fbp.setName("path")
        coords, exps = mu["coordinates"], mu["path"]["exponents"]
        if not coords:  # constant length (spans only locked joints): OpenSim needs one coordinate
            coords, exps = [doc["joints"][0]["coordinate"]], [[0] for _ in exps]
        fbp.setCoordinatePaths([paths[c] for c in coords])
        fbp.setLengthFunction(path_function(exps, mu["path"]["coefficients_m"]))
        mus = osim.DeGrooteFregly2016Muscle()
        mus.setName(mu["name"])
        mus.set_path(fbp)
        mus.set_max_isometric_force(mu["max_isometric_force_N"])
        mus.set_optimal_fiber_length(mu["optimal_fiber_length_m"])
        mus.set_tendon_slack_length(mu["tendon_slack_length_m"])
        mus.set_pennation_angle_at_optimal(mu["pennation_angle_rad"])
        mus.set_max_contraction_velocity(mu["max_contraction_velocity_lopt_per_s"])
        mus.set_tendon_strain_at_one_norm_force(mm["tendon_strain_at_one_norm_force"])
        mus.set_passive_fiber_strain_at_one_norm_force(mm["passive_fiber_strain_at_one_norm_force"])
        mus.set_activation_time_constant(mm["activation_time_constant_s"])
        mus.set_deactivation_time_constant(mm["deactivation_time_constant_s"])
        mus.set_activation_dynamics_smoothing(mm["activation_smoothing"])
        mus.set_fiber_damping(mm["fiber_damping"])
        mus.set_ignore_tendon_compliance(False)
        mus.set_tendon_compliance_dynamics_mode(tendon_mode)
        m.addForce(mus)
    hat = bodies[doc["hat"]["body"]]
    m.addMarker(osim.Marker("hat_origin", hat, osim.Vec3(0)))
    m.addMarker(osim.Marker("hat_up", hat, osim.Vec3(0, 1, 0)))
    m.finalizeConnections()
    return m


def _custom_joint(osim, j: dict, bodies: dict):
    st = osim.SpatialTransform()
    axis = np.array(j["axis"], float)
    others = [v for v in np.eye(3) if abs(v @ axis) < 0.5]
    rot_axes = [axis, others[0], np.cross(axis, others[0])]
    for k in range(3):
        ta = st.updTransformAxis(k)
        ta.setAxis(osim.Vec3(*[float(x) for x in rot_axes[k]]))
        if k == 0:
            ta.setCoordinateNames(osim.ArrayStr(j["coordinate"], 1))
            ta.set_function(osim.LinearFunction(1.0, 0.0))
        else:
            ta.set_function(osim.Constant(0.0))
    trans = j.get("translation_m")
    for k, ax in enumerate("xyz"):
        ta = st.updTransformAxis(3 + k)
        ta.setAxis(osim.Vec3(*[1.0 if i == k else 0.0 for i in range(3)]))
        if trans is not None:
            ta.setCoordinateNames(osim.ArrayStr(j["coordinate"], 1))
            ta.set_function(osim.PolynomialFunction(_vector(list(reversed(trans[ax])))))  # highest order first
        else:
            ta.set_function(osim.Constant(0.0))
    cj = osim.CustomJoint(j["name"], bodies[j["parent"]], osim.Vec3(*j["parent_offset_m"]), osim.Vec3(0),
                          bodies[j["child"]], osim.Vec3(*j["child_offset_m"]), osim.Vec3(0), st)
    return cj


def add_bodies(model, doc: dict) -> dict:
    """Add the model file's bodies (mass, CoM, inertia about the CoM); returns them by name."""
    osim = _osim()
    bodies = {}
    for b in doc["bodies"]:
        ixx, iyy, izz, ixy, ixz, iyz = b["inertia_kg_m2"]
        body = osim.Body(b["name"], b["mass_kg"], osim.Vec3(*b["com_m"]), osim.Inertia(ixx, iyy, izz, ixy, ixz, iyz))
        model.addBody(body)
        bodies[b["name"]] = body
    return bodies


def add_joint(model, j: dict, bodies: dict) -> None:
    """Add the model file's revolute joint ``j`` as a CustomJoint (rotation about its axis, knee-style
    polynomial translations) with an unrestricted coordinate range."""
    osim = _osim()
    cj = _custom_joint(osim, j, bodies)
    model.addJoint(cj)
    c = cj.updCoordinate()
    c.setRangeMin(-10.0)
    c.setRangeMax(10.0)


def state_paths(doc: dict) -> list[str]:
    """OpenSim state-variable paths in our state order [q, qd, a, ft_n]."""
    cp = coordinate_paths(doc)
    coords = [j["coordinate"] for j in doc["joints"]]
    muscles = [mu["name"] for mu in doc["muscles"]]
    return ([f"{cp[c]}/value" for c in coords] + [f"{cp[c]}/speed" for c in coords]
            + [f"/forceset/{n}/activation" for n in muscles]
            + [f"/forceset/{n}/normalized_tendon_force" for n in muscles])


def _set_state(model, state, paths: list[str], y, e):
    for p, v in zip(paths, y):
        model.setStateVariableValue(state, p, float(v))
    model.realizeVelocity(state)
    model.setControls(state, _vector(e))


def dynamics_at(doc: dict, com0_x_m: float, accel_t, accel_v, points: list[dict]) -> dict:
    """OpenSim's state derivative, weld reaction, CoM and HAT markers at states/excitations/times
    (tendon dynamics in explicit mode, so the derivative of the normalised tendon force exists)."""
    _osim()  # OpenSim loaded (and checked) before the models are built
    out = {}
    for toe in (True, False):
        model = build_balance_model(doc, com0_x_m, accel_t, accel_v, toe_weld=toe, tendon_mode="explicit")
        state = model.initSystem()
        paths = state_paths(doc)
        weld = model.getJointSet().get("root_weld")
        ydot, reac, com, hat_x = [], [], [], []
        for pt in points:
            state.setTime(float(pt["t"]))
            _set_state(model, state, paths, pt["y"], pt["e"])
            model.realizeAcceleration(state)
            ydot.append([model.getStateVariableDerivativeValue(state, p) for p in paths])
            sv = weld.calcReactionOnChildExpressedInGround(state)
            reac.append([sv.get(0).get(i) for i in range(3)] + [sv.get(1).get(i) for i in range(3)])
            c, cv, ca_ = (model.calcMassCenterPosition(state), model.calcMassCenterVelocity(state),
                          model.calcMassCenterAcceleration(state))
            com.append([c.get(0), cv.get(0), ca_.get(0)])
            ms = model.getMarkerSet()
            hat_x.append(ms.get("hat_up").getLocationInGround(state).get(0)
                         - ms.get("hat_origin").getLocationInGround(state).get(0))
        key = "toe" if toe else "heel"
        out[f"ydot_{key}"], out[f"reaction_{key}"] = np.array(ydot), np.array(reac)
        out["com"], out["hat_sin"] = np.array(com), np.array(hat_x)
    return out


def solve_study(inp: dict) -> dict:
    """Build and solve the Moco study; see ``benchmarks/vs_moco.py`` for the inputs."""
    osim = _osim()
    doc = inp["doc"]
    model = build_balance_model(doc, inp["com0_x_m"], inp["accel_t"], inp["accel_v"],
                                toe_weld=inp.get("cop_side", "toe") == "toe", tendon_mode="implicit")
    study = osim.MocoStudy()
    study.setName("balance")
    prob = study.updProblem()
    prob.setModelAsCopy(model)
    t0, t1 = inp["t_window_s"]
    prob.setTimeBounds(t0, t1)
    paths = state_paths(doc)
    _set_bounds(prob, inp, doc, paths)
    scale = float(inp.get("objective_scale", 1.0))  # Moco passes no Ipopt options: scale the weights
    for name, weight, goal in _goals(osim, inp):
        goal.setName(name)
        goal.setWeight(weight * scale)
        prob.addGoal(goal)
    _add_support_constraints(osim, prob, inp.get("cop_side", "toe"))
    _casadi_solver(osim, study, inp, doc, paths)  # the study owns it
    watcher = _stop_after(float(inp["budget_s"])) if inp.get("budget_s") else None
    start = time.perf_counter()
    sol = study.solve()
    if watcher is not None:
        watcher.kill()
    wall = time.perf_counter() - start
    return _solution_arrays(osim, sol, inp, doc, paths, scale, wall)


def _set_bounds(prob, inp: dict, doc: dict, paths: list[str]) -> None:
    """Every state's bounds and start value (the joint speeds bounded at the last point too, the semi-static end as
    ours) and every excitation's bounds."""
    n_q, n_m = len(doc["joints"]), len(doc["muscles"])
    y0 = inp["y0"]  # the state at the window start
    lo_a, hi_a = inp["activation_bounds"]
    for i, p in enumerate(paths):
        if i < n_q:
            lo, hi = inp["joint_bounds_rad"][i]
        elif i < 2 * n_q:
            lo, hi = -inp["speed_bound_rad_s"], inp["speed_bound_rad_s"]
        elif i < 2 * n_q + n_m:
            lo, hi = lo_a, hi_a
        else:
            lo, hi = inp["tendon_force_bounds"]
        y_start = float(np.clip(y0[i], lo, hi))  # Ipopt may leave 1e-11 outside
        if n_q <= i < 2 * n_q:
            end = inp["end_speed_bound_rad_s"]
            prob.setStateInfo(p, [lo, hi], y_start, [-end, end])
        else:
            prob.setStateInfo(p, [lo, hi], y_start)
    for mu in doc["muscles"]:
        prob.setControlInfo(f"/forceset/{mu['name']}", [lo_a, hi_a])


def _add_support_constraints(osim, prob, side: str) -> None:
    """The support: the CoP on the welded side of the foot (``side``: toe or heel), the vertical force >= 0."""
    weld_out = "/jointset/root_weld|reaction_on_child"
    cop = osim.MocoOutputBoundConstraint()
    cop.setName(f"cop_{side}")
    cop.setOutputPath(weld_out)
    cop.setOutputIndex(2)
    if side == "toe":
        cop.setUpperBound(osim.Constant(0.0))
        cop.setLowerBound(osim.Constant(-1e6))
    else:
        cop.setLowerBound(osim.Constant(0.0))
        cop.setUpperBound(osim.Constant(1e6))
    prob.addPathConstraint(cop)
    fy = osim.MocoOutputBoundConstraint()
    fy.setName("vertical_force")
    fy.setOutputPath(weld_out)
    fy.setOutputIndex(4)
    fy.setLowerBound(osim.Constant(0.0))
    fy.setUpperBound(osim.Constant(1e6))
    prob.addPathConstraint(fy)


def _casadi_solver(osim, study, inp: dict, doc: dict, paths: list[str]):
    """MocoCasADiSolver on our mesh and tolerances, from a guess like ours: the start state held, quiet-standing
    excitations."""
    solver = study.initCasADiSolver()
    solver.set_num_mesh_intervals(int(inp["intervals"]))
    if inp.get("mesh") is not None:
        solver.setMesh(_vector_double(osim, inp["mesh"]))
    solver.set_transcription_scheme("hermite-simpson")
    solver.set_optim_convergence_tolerance(inp.get("tolerance", 1e-6))
    solver.set_optim_constraint_tolerance(inp.get("tolerance", 1e-6))
    solver.set_optim_max_iterations(int(inp.get("max_iterations", 3000)))
    solver.set_parallel(int(inp.get("threads", 2)))
    solver.set_optim_hessian_approximation(inp.get("hessian", "limited-memory"))
    # Moco's default assumes dense derivative blocks; random-point detection finds the true pattern
    solver.set_optim_sparsity_detection(inp.get("sparsity_detection", "random"))
    guess = solver.createGuess("bounds")
    y_guess = np.tile(np.asarray(inp["y0"], float)[:, None], (1, guess.getNumTimes()))
    for i, p in enumerate(paths):
        guess.setState(p, _vector(y_guess[i]))
    for k, mu in enumerate(doc["muscles"]):
        guess.setControl(f"/forceset/{mu['name']}", _vector(np.full(guess.getNumTimes(), inp["e0"][k])))
    solver.setGuess(guess)
    return solver


def _solution_arrays(osim, sol, inp: dict, doc: dict, paths: list[str], scale: float, wall: float) -> dict:
    """The Moco solution as the arrays the worker returns (the cost terms unscaled)."""
    success = bool(sol.success())
    status = sol.getStatus()
    sol.unseal()
    times = np.array(sol.getTime().to_numpy())
    states = np.vstack([np.array(sol.getState(p).to_numpy()) for p in paths])
    controls = np.vstack([np.array(sol.getControl(f"/forceset/{mu['name']}").to_numpy()) for mu in doc["muscles"]])
    terms = {name: sol.getObjectiveTerm(name) / scale for name, _, _ in _goals(osim, inp)}
    return {"times": times, "states": states, "excitations": controls,
            "objective": np.array(sol.getObjective() / scale),
            "iterations": np.array(sol.getNumIterations()), "wall_time_s": np.array(wall),
            "solver_duration_s": np.array(sol.getSolverDuration()), "success": np.array(success),
            "status": np.array(status), "term_names": np.array(list(terms)),
            "term_values": np.array(list(terms.values()))}


STOP_WATCHER = """
import glob, os, sys, time
time.sleep(float(sys.argv[1]))
while True:
    files = glob.glob('delete_this_to_stop_optimization_*.txt')
    for f in files:
        os.remove(f)
    if files or os.getppid() == 1:
        break
    time.sleep(1.0)
"""


def _stop_after(budget_s: float) -> subprocess.Popen:
    """Stop Moco's optimisation after ``budget_s`` of wall time: Moco stops (status
    User_Requested_Stop, current iterate returned) when its stop file in the working directory goes.
    The watcher is a separate process: Moco's solve holds Python's GIL, so a thread would never run."""
    return subprocess.Popen([sys.executable, "-c", STOP_WATCHER, str(budget_s)])


def _vector_double(osim, values):
    v = osim.StdVectorDouble()
    for x in values:
        v.append(float(x))
    return v


def _goals(osim, inp: dict):
    """(name, weight, goal) for the formulation section 6 cost as Moco goals (see the module docstring of
    benchmarks/vs_moco.py for the differences)."""
    w = inp["weights"]
    per_sample = 1000.0  # samples per second
    n_term = inp["terminal_samples"]  # 1 ms samples in the terminal window, lumped at the final time
    goals = []
    if w["k_x"] > 0:
        g = osim.MocoOutputGoal()
        g.setOutputPath("/|com_position")
        g.setOutputIndex(0)
        g.setExponent(2)
        goals.append(("com", w["k_x"] * per_sample * 1e4, g))
    if w["k_theta"] > 0:
        g = osim.MocoOrientationTrackingGoal()
        g.setFramePaths(["/bodyset/" + inp["doc"]["hat"]["body"]])
        table = osim.TimeSeriesTableRotation()
        table.setColumnLabels(["/bodyset/" + inp["doc"]["hat"]["body"]])
        for t in np.linspace(*inp["t_window_s"], 21):  # GCV spline of the reference needs >= 6 rows
            row = osim.RowVectorRotation(1, osim.Rotation())
            table.appendRow(float(t), row)
        g.setRotationReference(table)
        goals.append(("trunk", w["k_theta"] * per_sample, g))
    g = osim.MocoSumSquaredStateGoal()
    g.setPattern(".*activation")
    goals.append(("effort", w["k_mu"] * w["s_mu"] * per_sample, g))
    finals = [("terminal_com", "/|com_position", None, w["k_xf"] * 1e4),
              ("terminal_com_vel", "/|com_velocity", None, w["k_vf"] * 1e4),
              ("terminal_com_acc", "/|com_acceleration", None, w["k_af"] * 1e4),
              ("terminal_trunk", "/markerset/hat_up|location", "/markerset/hat_origin|location", w["k_thetaf"]),
              ("terminal_trunk_vel", f"/bodyset/{inp['doc']['hat']['body']}|angular_velocity", None, w["k_omegaf"])]
    for name, out, second, scale in finals:
        g = osim.MocoFinalOutputGoal()
        g.setOutputPath(out)
        if second:
            g.setSecondOutputPath(second)
            g.setOperation("subtraction")
        g.setOutputIndex(2 if name == "terminal_trunk_vel" else 0)
        g.setExponent(2)
        goals.append((name, scale * n_term, g))
    return goals
