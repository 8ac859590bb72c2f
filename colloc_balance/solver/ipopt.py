"""Ipopt on one mesh: options, HSL detection, warm start, status mapping -> ``Solution``."""
from __future__ import annotations

import ctypes.util
import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from colloc_balance.dynamics.state import StateRows
from colloc_balance.problem import cost as cost_mod
from colloc_balance.transcription.mesh import collocation_mesh
from colloc_balance.transcription.ocp import OCP, build_ocp
from colloc_balance.transcription.schemes import SCHEMES
from colloc_balance.problem.problem import Problem

SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: Ipopt defaults chosen by measurement (benchmarks/notes/solver-options.md): METIS ordering for MUMPS; the O(1e4)
#: objective scaled to O(1), which removes inertia corrections that stall the exact-Hessian iterations; MUMPS's own
#: scalings off (the same iterates, less time per iteration).
DEFAULT_IPOPT = {"mumps_pivot_order": 5, "obj_scaling_factor": 1e-4, "mumps_scaling": 0,
                 "mumps_permuting_scaling": 0}
#: Added for a delayed-feedback problem: no gradient-based scaling. A feedback start has gradients far above the
#: optimum's, and scaling by them once, for the whole solve, leaves it crawling to an acceptable level instead of the
#: optimum (benchmarks/notes/solver-options.md).
FEEDBACK_IPOPT = {"nlp_scaling_method": "none"}


class SolverUnavailable(RuntimeError):
    """The requested linear solver is not installed."""


def hsl_available() -> bool:
    """True when an HSL library (libhsl / libcoinhsl) can be loaded by Ipopt."""
    for name in ("hsl", "coinhsl"):
        if ctypes.util.find_library(name):
            return True
    for d in os.environ.get("LD_LIBRARY_PATH", "").split(":"):
        if d and any((Path(d) / f).exists() for f in ("libhsl.so", "libcoinhsl.so")):
            return True
    return False


def ipopt_options(ocp: OCP, warm: bool = False, print_level: int | None = None,
                  mu_init: float | None = None, obj_scaling_factor: float | None = None,
                  max_iterations: int | None = None) -> dict:
    """CasADi's options for Ipopt on ``ocp``; ``obj_scaling_factor`` replaces the configured one (a resumed solve
    holds the objective's scaling of the solve it resumes: ``refinement.resume_solve``); ``max_iterations`` lowers
    the configured cap (a carried start's budget: ``refinement.solve_from_carried``)."""
    s = ocp.problem.solver
    if s.linear_solver != "mumps" and not hsl_available():
        raise SolverUnavailable(
            f"{ocp.problem.file}: solver.linear_solver is '{s.linear_solver}', but no HSL library (libhsl.so or "
            "libcoinhsl.so) is on the library path; install HSL (https://licences.stfc.ac.uk/product/coin-hsl) "
            "and add it to LD_LIBRARY_PATH, or set solver.linear_solver: mumps")
    opts = {
        "ipopt.max_iter": s.max_iterations,
        "ipopt.tol": s.tolerance,
        "ipopt.constr_viol_tol": s.constraint_tolerance,
        "ipopt.linear_solver": s.linear_solver,
        "ipopt.hessian_approximation": s.hessian,
        "ipopt.print_level": s.print_level if print_level is None else print_level,
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if ocp.derivatives is not None:
        opts.update(ocp.derivatives.options())  # exact, structure-exploiting; see the derivatives module
    else:
        opts["expand"] = True  # CasADi differentiates the whole graph expanded to SX
    if warm:
        # at an optimum of this NLP, the barrier parameter a converged solve ends with (~1e-9) and tiny pushes; a
        # start carried from another mesh (mu_init given) is no optimum here: larger pushes (solver-options.md)
        push = 1e-12 if mu_init is None else 1e-6
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": push,
                     "ipopt.warm_start_bound_frac": push, "ipopt.warm_start_slack_bound_push": push,
                     "ipopt.warm_start_slack_bound_frac": push, "ipopt.warm_start_mult_bound_push": push,
                     "ipopt.mu_init": 1e-9 if mu_init is None else mu_init})
    if s.linear_solver != "mumps":
        opts.pop("ipopt.mumps_pivot_order", None)
    for k, v in {**DEFAULT_IPOPT, **(FEEDBACK_IPOPT if ocp.feedback is not None else {}), **s.ipopt}.items():
        if k.startswith("mumps") and s.linear_solver != "mumps":
            continue
        opts[f"ipopt.{k}"] = v
    if obj_scaling_factor is not None:
        opts["ipopt.obj_scaling_factor"] = obj_scaling_factor
    if max_iterations is not None:
        opts["ipopt.max_iter"] = min(int(opts["ipopt.max_iter"]), max(0, int(max_iterations)))
    return opts


def objective_gradient_scaling(ocp: OCP, problem: Problem, w: np.ndarray, opts: dict) -> float | None:
    """The factor (-) Ipopt's gradient-based scaling gives the objective when a solve starts at ``w``, before it
    multiplies ``obj_scaling_factor`` in: min(1, nlp_scaling_max_gradient / max|grad f(w)|), at least
    nlp_scaling_min_value. None when ``opts`` scale otherwise (another method, or a target gradient)."""
    if (opts.get("ipopt.nlp_scaling_method", "gradient-based") != "gradient-based"
            or float(opts.get("ipopt.nlp_scaling_obj_target_gradient", 0.0)) != 0.0):
        return None
    p = ocp.parameters(problem)
    if ocp.derivatives is not None:
        gradient = ocp.derivatives.grad_f(w, p)[1]
    else:
        x = ocp.nlp["x"]
        gradient = ca.Function("grad_f", [x, ocp.nlp["p"]], [ca.gradient(ocp.nlp["f"], x)])(w, p)
    largest = float(np.max(np.abs(np.asarray(gradient, float).ravel()), initial=0.0))
    max_gradient = float(opts.get("ipopt.nlp_scaling_max_gradient", 100.0))
    factor = max_gradient / largest if largest > max_gradient else 1.0
    return max(factor, float(opts.get("ipopt.nlp_scaling_min_value", 1e-8)))


@dataclass
class Solution:
    """One solved case: trajectories at the collocation points (SI) and solver facts."""

    ocp: OCP
    problem: Problem
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    status: str
    success: bool
    iterations: int
    wall_time_s: float
    objective: float
    terms: dict
    times: np.ndarray
    states: np.ndarray   # n_x x n_pts (physical units)
    controls: np.ndarray  # n_u x n_pts
    excitations: np.ndarray  # n_m x n_pts
    signals: dict
    extra: dict
    attempts: list = field(default_factory=list)
    #: Ipopt's per-iteration record: obj (unscaled objective), inf_pr (constraint violation), inf_du
    history: dict = field(default_factory=dict)
    #: mesh convergence (``refinement.solve_converged``): every mesh solved and the verdict; None when off
    mesh_convergence: dict | None = None
    #: a feedback solve's own start (``feedback_start``): the open-loop solve it was fitted to
    start: dict = field(default_factory=dict)
    #: a solution of the whole model read off its symmetric half (``whole_model.on_whole_model``): that half's
    #: own solution, whose vectors warm-start and are stored; None otherwise
    reduced: "Solution | None" = None

    @property
    def rows(self) -> StateRows:
        return StateRows.of(self.ocp.model, self.ocp.elastic)

    @property
    def q(self) -> np.ndarray:
        """Joint coordinates (rad; m for translations), n_q x n_pts."""
        return self.states[self.rows.q]

    @property
    def qd(self) -> np.ndarray:
        """Joint speeds (rad/s; m/s), n_q x n_pts."""
        return self.states[self.rows.qd]

    @property
    def activations(self) -> np.ndarray:
        return self.states[self.rows.a]

    @property
    def tendon_forces(self) -> np.ndarray:
        """Normalised tendon forces (-), n_m x n_pts (no rows with rigid tendons)."""
        return self.states[self.rows.ft]


class Solver:
    """A compiled Ipopt solver for one OCP, reusable across weightings (weights are parameters)."""

    def __init__(self, ocp: OCP, warm: bool = False, print_level: int | None = None, mu_init: float | None = None,
                 obj_scaling_factor: float | None = None, max_iterations: int | None = None):
        """``warm``: start from a guess's primal and dual vectors; ``mu_init`` then sets Ipopt's initial
        barrier parameter (default 1e-9, right for a guess that is the optimum of the same NLP);
        ``obj_scaling_factor`` replaces the configured one; ``max_iterations`` lowers the configured cap."""
        from colloc_balance.solver.live import iteration_callback

        self.ocp = ocp
        self.warm = warm
        opts = ipopt_options(ocp, warm, print_level, mu_init, obj_scaling_factor, max_iterations)
        self.options = opts
        # kept on the solver: Ipopt calls it at every iteration (a sweep worker's progress report, else None)
        self._report = iteration_callback(len(ocp.nodes) - 1, ocp.nlp["x"].numel(), ocp.lbg, ocp.ubg)
        if self._report is not None:
            opts["iteration_callback"] = self._report
        self._solver = ca.nlpsol("balance", "ipopt", ocp.nlp, opts)
        if self._report is not None:
            self._report.attach(self)

    def objective_scaling_at(self, problem: Problem, x0) -> float | None:
        """The factor (-) this solver's Ipopt scales the objective by, started at ``x0``, over the configured
        obj_scaling_factor: its gradient-based factor there times the factor given to this solver, if any, over the
        configured one. None unless the scaling is gradient-based."""
        at_x0 = objective_gradient_scaling(self.ocp, problem, np.asarray(x0, float), self.options)
        if at_x0 is None:
            return None
        configured = float(ipopt_options(self.ocp).get("ipopt.obj_scaling_factor", 1.0))
        return at_x0 * float(self.options.get("ipopt.obj_scaling_factor", 1.0)) / configured

    def eval_times_s(self) -> dict:
        """Wall time (s) of the last solve spent in each NLP function (f, g, grad_f, jac_g, hess_l)."""
        st = self._solver.stats()
        return {k[len("t_wall_nlp_"):]: float(v) for k, v in st.items() if k.startswith("t_wall_nlp_") and v > 0}

    def solve(self, problem: Problem | None = None, guess: "Solution | None" = None) -> Solution:
        ocp = self.ocp
        guess = nlp_solution(guess) if ocp.half is not None else guess  # the start of this very NLP
        problem = problem or ocp.problem
        p = ocp.parameters(problem)
        args = dict(x0=ocp.w0, p=p, lbx=ocp.lbw, ubx=ocp.ubw, lbg=ocp.lbg, ubg=ocp.ubg)
        start: dict = {}
        if guess is not None:
            args["x0"] = guess.w
            if self.warm:
                args["lam_g0"], args["lam_x0"] = guess.lam_g, guess.lam_x
        elif ocp.feedback is not None:
            args["x0"], start = feedback_start(ocp, problem)
        t = time.perf_counter()
        if self._report is not None:
            self._report.restart()
            keeper = self._report.keeper
            if keeper is not None:  # kept with each iterate: what a solve resumed from it must hold
                self._report.objective_scaling = (keeper.objective_scaling if keeper.objective_scaling is not None
                                                  else self.objective_scaling_at(problem, args["x0"]))
        try:
            res = _interruptible(self._solver, args)
        finally:
            if self._report is not None:
                self._report.finished()
        wall = time.perf_counter() - t
        stats = self._solver.stats()
        sol = make_solution(ocp, problem, res, stats, wall + start.get("wall_time_s", 0.0))
        sol.start = start
        return sol


def feedback_start(ocp: OCP, problem: Problem) -> tuple[np.ndarray, dict]:
    """The start vector of a feedback ``ocp`` as ``problem.control.start`` asks, and a record of how it was made
    (its ``wall_time_s`` included): ``open_loop_fit`` (the open-loop optimum on the same mesh, gains fitted),
    ``standing_law`` (the trajectory of the standing law alone) or ``standing`` (the default guess, quiet
    standing held)."""
    t_start = time.perf_counter()
    if problem.control.start == "open_loop_fit":
        from colloc_balance.solver.feedback_start import start_from_open_loop

        ol = open_loop_optimum(problem)
        x0 = start_from_open_loop(ocp, ol)
        start = open_loop_start_record(ol, "open-loop optimum on the same mesh, gains fitted by non-negative least "
                                           "squares")
    elif problem.control.start == "standing_law":
        from colloc_balance.solver.feedback_start import start_from_standing_law

        x0, start = start_from_standing_law(ocp)
    else:
        return np.asarray(ocp.w0, float), {}
    start["wall_time_s"] = time.perf_counter() - t_start
    return x0, start


def open_loop_optimum(problem: Problem) -> Solution:
    """``problem`` solved open loop (``control.mode: open_loop``) on its own mesh: what a feedback start is fitted to."""
    from colloc_balance.solver.feedback_start import open_loop_problem

    open_problem = open_loop_problem(problem)
    return Solver(build_ocp(open_problem), print_level=0).solve(open_problem)


def open_loop_start_record(ol: Solution, how: str) -> dict:
    """The record of a start fitted to the open-loop optimum ``ol`` (``Solution.start``), ``how`` saying how."""
    return {"from": how, "open_loop_status": ol.status, "open_loop_iterations": ol.iterations,
            "open_loop_objective": ol.objective}


def _interruptible(solver, args: dict) -> dict:
    """Call the nlpsol; a Ctrl-C (SIGINT) during the solve stops Ipopt at its next check and is
    raised here as KeyboardInterrupt (CasADi would report it as a failed solve, which a sweep would
    then keep as a finished case)."""
    if threading.current_thread() is not threading.main_thread():
        return solver(**args)
    seen: list[int] = []

    def on_sigint(signum, frame):
        seen.append(signum)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        res = solver(**args)
    finally:
        signal.signal(signal.SIGINT, previous)
    if seen:
        raise KeyboardInterrupt("interrupted during the solve")
    return res


def make_solution(ocp: OCP, problem: Problem, res: dict, stats: dict, wall: float) -> Solution:
    w = np.array(res["x"]).ravel()
    p = ocp.parameters(problem)
    X, U, E, sig, extra, terms, _ = ocp.outputs(w, p)
    sig = np.array(sig)
    extra = np.array(extra)

    status = stats.get("return_status", "unknown")
    return Solution(
        ocp=ocp, problem=problem, w=w, lam_g=np.array(res["lam_g"]).ravel(), lam_x=np.array(res["lam_x"]).ravel(),
        status=status, success=bool(stats.get("success", False)) and status in SUCCESS_STATUSES,
        iterations=int(stats.get("iter_count", -1)), wall_time_s=wall, objective=float(res["f"]),
        terms={k: float(v) for k, v in zip(ocp.term_names, np.array(terms).ravel())},
        times=ocp.times.copy(), states=np.array(X), controls=np.array(U), excitations=np.array(E),
        signals={k: sig[i] for i, k in enumerate(cost_mod.SIGNALS)},
        extra={k: extra[i] for i, k in enumerate(ocp.extra_names)},
        history={k: list(stats.get("iterations", {}).get(k, [])) for k in ("obj", "inf_pr", "inf_du")})


def nlp_solution(sol: "Solution | None") -> "Solution | None":
    """The solution of the NLP that was solved: a whole-model reading's half (``Solution.reduced``), else ``sol``."""
    reduced = getattr(sol, "reduced", None)  # a plain start (vectors only) has none
    return sol if reduced is None else reduced


def start_for(problem: Problem, guess: "Solution | None") -> "Solution | None":
    """The start ``guess`` gives ``problem``'s NLP: a whole-model reading's half when the problem solves on the half
    (``symmetry: sagittal``), the guess itself otherwise (the whole model's NLP starts from the whole reading)."""
    return nlp_solution(guess) if problem.symmetry == "sagittal" else guess


def solution_from_vectors(ocp: OCP, problem: Problem, w, lam_g, lam_x, status: str = "Solve_Succeeded") -> Solution:
    """A Solution of ``ocp`` read from stored primal-dual vectors (e.g. a finished case's solution.npz), to be
    carried to another mesh; its objective is re-evaluated, its iterations and time are 0."""
    terms = np.array(ocp.outputs(w, ocp.parameters(problem))[5]).ravel()
    res = {"x": w, "lam_g": lam_g, "lam_x": lam_x, "f": float(np.sum(terms))}
    return make_solution(ocp, problem, res, {"return_status": status, "success": True, "iter_count": 0}, 0.0)


def solve_on_mesh(problem: Problem, guess: Solution | None = None, print_level: int | None = None) -> Solution:
    """Build and solve one problem on its own mesh (from the default guess, or warm-started from ``guess``).

    The guess's NLP is reused when only the weights differ; a guess of another NLP of the same size (other
    bounds or options) warm-starts this one's; a guess of another size (other mesh, model or control) cannot
    and raises ValueError rather than being dropped."""
    guess = start_for(problem, guess)
    same = (guess is not None and guess.ocp.problem.same_nlp_as(problem)
            and np.array_equal(guess.ocp.nodes, collocation_mesh(problem, SCHEMES[problem.mesh.scheme]).nodes))
    ocp = guess.ocp if same else build_ocp(problem)
    if guess is not None and guess.w.shape != ocp.w0.shape:
        raise ValueError(f"{problem.file}: the start given has {guess.w.size} variables and this problem's NLP "
                         f"{ocp.w0.size}: it comes from another mesh, model or control block and cannot warm-start "
                         "it; solve without that start, or give one of this problem on the same mesh")
    return Solver(ocp, warm=guess is not None, print_level=print_level).solve(problem, guess)
