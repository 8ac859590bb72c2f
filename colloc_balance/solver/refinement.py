"""Mesh convergence: solve, find the intervals that do not resolve the optimum, refine them, re-solve
warm-started from the previous optimum carried onto the new mesh, until two successive meshes agree.

Why not a GPOPS-style error estimate: the optimum is bang-bang right after the neural delay (effort is
paid on activations, so excitation switches are nearly free), and what a coarse mesh gets wrong is
*where the excitations switch*, not the integration of the dynamics under given excitations (each
interval integrated alone is accurate to ~0.04 deg on the default mesh while the objective is 30 % off).
The indicator is therefore the excitations' own resolution: on interval k,

    I_k = h_k * max_m |e_m(t_{k+1}) - e_m(t_k)|        (s; e in [0, 1])

which is ~h_k for an interval that holds a switch (first-order error there) and ~h_k^2 |de/dt| where
the excitations are smooth. Each round splits every interval with I_k above ``max(I) / split`` into
``ceil(I_k / (max(I) / split))`` equal parts (at most ``split``, never below ``min_interval_s``), so
the worst intervals shrink ``split``-fold and the indicator is equidistributed over rounds; the threshold
is lowered where needed so that each round splits at least ``min_refined_fraction`` (25 %) of the
intervals, so that two successive meshes differ over a good part of the window, not in one interval. The
states get their own test: each interval integrated alone from its first node under the collocated
excitations (``simulate.interval_check``); where it misses the next node by more than
``state_tol_deg``, the interval is split enough for the scheme's fourth order to bring it below.

That is the rule for free excitations (``mesh.convergence.refine_by: excitations``). The study's spline
(``parameterisation: spline``) has no switches to chase: its variables, the B-spline coefficients, do not
depend on the mesh, and only the state trajectory needs resolving. Its rule (``auto`` = ``uniform``) halves
every interval, so two successive meshes differ everywhere and their agreement puts the whole window to the
test; ``states`` instead splits the intervals whose per-interval integration error (deg) is largest (at least
``min_refined_fraction`` of them).

A round's start (``refined_start``) is the previous optimum on the new mesh (``carry_over``): states by the
scheme's own interpolant, controls linearly (under the spline: such that every point's own rows hold),
excitations as the transcription holds them, and the multipliers as densities (per unit time) carried over and
re-weighted by the new quadrature weights. Under the spline its objective is scaled as at the default guess, its
splines are projected into the excitation bounds (``spline_within_bounds``), and it may take as many iterations as
a cold solve of the new mesh would at most (``solve_from_carried``, ``carried_budget``).

An interval already shorter than twice ``min_interval_s`` cannot be split. When the indicator asks for it, it
counts as resolved (``resolved_at_min_interval``, default): an excitation switch inside it is placed to within
``min_interval_s`` (0.1 ms), and the activations that the cost and the dynamics see filter the excitations with
time constants of 15 ms (activation) and 60 ms (deactivation), so a switch that moves by 0.1 ms moves them by
less than 1 % of the switch for a few ms. Such intervals are counted in each mesh's record
(``blocked_intervals``) and in the convergence record. With ``resolved_at_min_interval: false`` two agreeing
meshes say nothing about those intervals and the loop ends *not converged*, saying so.

Convergence (``mesh.convergence`` in the problem file): two successive meshes agree when the
objective differs by at most ``objective_rel_tol`` and every reported peak (the maxima over the
collocation points, as reported) by at most ``peak_deg_tol`` (angles) / ``peak_cm_tol`` (CoM). The
limit and the observed order are estimated from the last three meshes (Aitken's extrapolation of a
geometric sequence of differences).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from colloc_balance.problem.problem import Problem
from colloc_balance.solver.carry_over import carry_over
from colloc_balance.solver.refinement_rules import (cap_refinement, next_mesh, parts_of, refined_regions, refined_start,
                                                    refinement_rule, split_share)
from colloc_balance.transcription.outcomes import PEAK_KEYS


# ----------------------------------------------------------------------------- where to refine


# ----------------------------------------------------------------------------- carrying a solution over


# ----------------------------------------------------------------------------- the loop

def agreement(prev: dict, cur: dict, conv) -> tuple[bool, dict]:
    """(agree, differences) of two meshes' objective (relative) and peaks (deg | cm)."""
    d_obj = abs(cur["objective"] - prev["objective"]) / max(abs(cur["objective"]), 1e-12)
    d_peaks = {k: abs(cur["peaks"][k] - prev["peaks"][k]) for k in PEAK_KEYS}
    ok = d_obj <= conv.objective_rel_tol and all(
        v <= (conv.peak_cm_tol if k == "com_cm" else conv.peak_deg_tol) for k, v in d_peaks.items())
    return ok, {"objective_rel": d_obj, **{f"{k}": v for k, v in d_peaks.items()}}


def extrapolate(values: list[float], intervals: list[int]) -> dict:
    """Estimated limit, observed order (in the interval count) and remaining error of the last value of
    a sequence that converges geometrically: Aitken's extrapolation of the last three values. None where
    the last differences do not shrink (not yet in the asymptotic range) or fewer than 3 values."""
    if len(values) < 3:
        return {"limit": None, "order": None, "remaining_error": None}
    v0, v1, v2 = values[-3:]
    d1, d2 = v1 - v0, v2 - v1
    if d1 == 0 or d2 == 0:
        return {"limit": float(v2), "order": None, "remaining_error": 0.0}
    rho = d2 / d1
    if not 0 < rho < 1:
        return {"limit": None, "order": None, "remaining_error": None}
    limit = v2 + d2 * rho / (1 - rho)
    n0, n1, n2 = intervals[-3:]
    order = math.log(rho) / math.log(n1 / n2) if n2 != n1 and n1 != n0 else None
    return {"limit": float(limit), "order": None if order is None else float(order),
            "remaining_error": float(abs(limit - v2))}


def mesh_totals(sol) -> tuple[int, float]:
    """(iterations, wall time s) of a solution summed over every mesh its convergence loop solved (its
    own when there was none)."""
    if sol.mesh_convergence is None:
        return sol.iterations, sol.wall_time_s
    hist = sol.mesh_convergence["history"]
    return int(sum(r["iterations"] for r in hist)), float(sum(r["wall_time_s"] for r in hist))


def mesh_record(sol, peaks: dict, refined: list, wall_s: float, start: str) -> dict:
    h = np.diff(sol.ocp.nodes)
    return {"intervals": int(len(h)), "refined": refined, "objective": float(sol.objective), "peaks": peaks,
            "iterations": int(sol.iterations), "wall_time_s": float(wall_s), "status": sol.status,
            "success": bool(sol.success), "min_interval_s": float(h.min()), "max_interval_s": float(h.max()),
            "start": start, "nodes_s": [float(t) for t in sol.ocp.nodes]}


def solve_converged(problem: Problem, guess=None, print_level: int | None = None, log=print,
                    label: str | None = None, start_solution=None, checkpoint=None,
                    default_guess_iterations: int | None = None):
    """Solve ``problem`` and refine its mesh until two successive meshes agree (``mesh.convergence``).

    The first mesh is the problem's, or that of ``guess`` (a Solution of the same problem, e.g. another
    weighting's converged optimum), which then warm-starts it on exactly its nodes; or ``start_solution``,
    an already solved first mesh (the best of a sweep's starts) from which the loop goes on. Returns the
    final mesh's solution with ``mesh_convergence`` set (every mesh solved, the verdict, the estimated
    limits).

    ``checkpoint`` (a ``checkpoint.Checkpoint``): every mesh solved is saved there, and a loop that was
    interrupted resumes from the last one saved (``guess`` and ``start_solution`` are then not used).

    ``default_guess_iterations``: the iterations a solve from the default guess took on ``start_solution``'s mesh
    when another start won it (a sweep's neighbour); kept in the first mesh's record, it sets the refined meshes'
    carried budget (``carried_budget``)."""
    from colloc_balance.solver.ipopt import start_for

    guess, start_solution = start_for(problem, guess), start_for(problem, start_solution)
    conv = problem.mesh.convergence
    sol, history, resumed_after, ended = _first_mesh(problem, guess, print_level, log, label, start_solution,
                                                     checkpoint)
    if resumed_after is None and start_solution is not None and default_guess_iterations is not None:
        history[0]["default_guess_iterations"] = int(default_guess_iterations)
    converged, reason = (checkpoint.final["converged"], checkpoint.final["reason"]) if ended else (False, "")
    saved = resumed_after  # the index of the mesh the checkpoint holds
    while not ended:
        if checkpoint is not None and len(history) - 1 != saved:
            checkpoint.save_mesh(sol, history)  # the loop goes on from here: what a resumed loop needs
            saved = len(history) - 1
        if not sol.success:
            reason = f"the solve on {history[-1]['intervals']} intervals failed ({sol.status})"
            break
        if len(history) > conv.max_rounds:
            reason = f"{conv.max_rounds} refinements (max_rounds) without agreement"
            break
        nodes, indicator, blocked, capped, reason = _next_nodes(sol, problem, log)
        if reason:
            break
        previous_nodes = sol.ocp.nodes
        budget = carried_budget(history, len(nodes) - 1)
        sol, record = _solve_refined(problem, sol, nodes, print_level, log, checkpoint, budget)
        ok, diffs = agreement(history[-1], record, conv)
        record.update(difference_to_previous=diffs, blocked_intervals=blocked,
                      **({"capped_intervals": capped} if capped else {}))
        history.append(record)
        log(_round_line(record, diffs) + (f"; {blocked} interval(s) at min_interval_s not split" if blocked else ""))
        if ok and sol.success:
            reason = _why_agreement_does_not_count(previous_nodes, nodes, indicator, capped, blocked, conv)
            converged = not reason
            break
    if isinstance(sol, RecordedMesh):  # the loop ends on the mesh it resumed after, whose vectors were not kept
        sol, history, why = _solve_recorded_mesh_again(problem, sol, history, print_level, log)
        if why:
            converged, reason = False, why
    if checkpoint is not None:
        if len(history) - 1 != saved and not ended:  # the mesh the loop ends on (an agreement ends it unsaved)
            checkpoint.save_mesh(sol, history)
        checkpoint.save_final(converged, reason, history)
    sol.mesh_convergence = {**convergence_record(problem, history, converged, reason), "history": history}
    if resumed_after is not None:
        sol.mesh_convergence["resumed_after_mesh"] = resumed_after
    return sol


def _solve_recorded_mesh_again(problem: Problem, recorded: "RecordedMesh", history: list[dict], print_level,
                               log) -> tuple:
    """(solution, history, "" or why the loop cannot count as converged): the mesh the loop ends on, whose vectors
    were not kept, solved again from the default guess (whatever its first start). Its record counts both solves;
    a solve that does not reproduce the record within the loop's tolerances is said so, and the record becomes
    the new solve's."""
    from colloc_balance.solver.ipopt import solve_on_mesh
    from colloc_balance.transcription.outcomes import peaks

    rec = history[-1]
    log(f"  the loop ends on its {rec['intervals']}-interval mesh, whose vectors were not kept: solving it again from "
        "the default guess")
    t = time.perf_counter()
    sol = solve_on_mesh(problem.with_nodes(recorded.ocp.nodes), print_level=print_level)
    again = {"objective": float(sol.objective), "peaks": peaks(sol)}
    same, diffs = agreement(rec, again, problem.mesh.convergence)
    why = "" if same and bool(sol.success) == bool(rec["success"]) else (
        f"the {rec['intervals']}-interval mesh, solved again because its vectors were not kept, did not reproduce its "
        f"record ({sol.status}; objective {sol.objective:.6g} against {rec['objective']:.6g})")
    record = {**rec, "iterations": int(rec["iterations"]) + int(sol.iterations),
              "wall_time_s": float(rec["wall_time_s"]) + time.perf_counter() - t, "solved_again": True,
              **({} if not why else {"objective": again["objective"], "peaks": again["peaks"], "status": sol.status,
                                     "success": bool(sol.success)})}
    return sol, history[:-1] + [record], why


class _Nodes(NamedTuple):
    nodes: np.ndarray  # s


@dataclass
class RecordedMesh:
    """A mesh the loop resumes after whose vectors were not kept (``Checkpoint.vectors_kept``): its nodes and solver
    facts from its history record, which is all that refining it needs when every interval is halved
    (``resumable_without_vectors``); the refined mesh then starts from the default guess."""

    ocp: _Nodes
    objective: float
    success: bool
    status: str

    @classmethod
    def of(cls, record: dict) -> "RecordedMesh":
        return cls(_Nodes(np.asarray(record["nodes_s"], float)), float(record["objective"]), bool(record["success"]),
                   str(record["status"]))


def _first_mesh(problem: Problem, guess, print_level, log, label, start_solution, checkpoint) -> tuple:
    """(solution, mesh history, index of the mesh resumed after or None, whether the loop had ended already): the
    loop's first mesh solved (or given), or the checkpoint's last mesh when there is one."""
    from colloc_balance.transcription.outcomes import peaks
    from colloc_balance.solver.ipopt import solve_on_mesh

    if checkpoint is not None and checkpoint.has_mesh:
        ended = checkpoint.final is not None  # the loop had ended; only its result was not written
        log(checkpoint.describe())
        history = checkpoint.history
        if checkpoint.vectors_kept:
            sol = checkpoint.last_solution(problem)
            if not ended:  # the next mesh is compared with this one: its peaks as this version defines them
                history[-1] = {**history[-1], "peaks": peaks(sol)}
        else:
            log("  its last mesh's vectors are not in the checkpoint: the loop goes on from its recorded nodes and "
                "figures (the next mesh starts from the default guess)")
            sol = RecordedMesh.of(history[-1])
        for rec in history:
            log(_round_line(rec, rec.get("difference_to_previous")))
        return sol, history, len(history) - 1, ended
    t = time.perf_counter()
    if start_solution is not None:
        sol = start_solution
    else:
        first = problem
        if guess is not None and not np.array_equal(guess.ocp.nodes, own_nodes(problem)):
            first = problem.with_nodes(guess.ocp.nodes)  # start on the guess's own mesh
        sol = solve_on_mesh(first, guess=guess, print_level=print_level)
    label = label or ("default guess" if guess is None else "given guess")
    history = [mesh_record(sol, peaks(sol), [], sol.wall_time_s if start_solution is not None
                           else time.perf_counter() - t, label)]
    log(_round_line(history[-1], None))
    return sol, history, None, False


def _next_nodes(sol, problem: Problem, log) -> tuple:
    """(next mesh's nodes, the indicator per interval, intervals at min_interval_s not split, intervals capped by
    max_intervals, the reason the loop must stop here or ""): the refinement rule's next mesh, within the cap."""
    conv = problem.mesh.convergence
    indicator, nodes, blocked = next_mesh(sol, conv, refinement_rule(problem))
    capped = 0
    if len(nodes) - 1 > conv.max_intervals:  # split the neediest intervals only, up to the cap
        asked = len(nodes) - 1
        nodes, capped = cap_refinement(sol.ocp.nodes, nodes, indicator, conv.max_intervals)
        if len(nodes) == len(sol.ocp.nodes):
            return nodes, indicator, blocked, capped, (f"the mesh has max_intervals ({conv.max_intervals}) intervals "
                                                       f"and the next one would have {asked}")
        log(f"mesh: the refinement asked for {asked} intervals; {capped} interval(s) split less or not at all to "
            f"stay within max_intervals ({conv.max_intervals})")
    if len(nodes) == len(sol.ocp.nodes):
        return nodes, indicator, blocked, capped, "no interval left to refine (min_interval_s reached where the " \
                                                  "indicator points)"
    return nodes, indicator, blocked, capped, ""


#: A carried start's budget, per halving of the intervals since the last mesh solved from the default guess, as a
#: multiple of that solve's iterations: a cold solve of a mesh twice as fine takes a median 1.36x as many on the 3D
#: model (0.89-1.69x) and 1.28x on the sagittal one (benchmarks/cold_growth.py), so a carried start within 1.5x per
#: halving still pays.
CARRIED_BUDGET_FACTOR = 1.5


def carried_budget(history: list[dict], intervals: int | None = None) -> int | None:
    """The iterations a carried start onto a mesh of ``intervals`` may take under the spline: the last mesh solved
    from the default guess took n on N intervals, so ``CARRIED_BUDGET_FACTOR`` ** d times n with d = log2(intervals
    / N), at least one halving (d >= 1; d = 1 when either size is unknown). That counts a sweep's first mesh whose
    default-guess solve lost to the neighbour's start (``default_guess_iterations``); None, the configured cap, when
    no mesh was solved from there (a sweep's ``--starts continuation``). A carried start that needs more than a cold
    solve of the finer mesh would take has stopped paying off; it is abandoned for the default guess. Coarse meshes are
    where that happens: a 6-interval optimum 14x off the 12-interval one took 617 iterations from the carried start,
    46 from the default guess (benchmarks/README.md). Free excitations' carried starts have no budget (measured
    without one)."""
    cold = [(rec.get("intervals"), n) for rec in history if (n := _cold_iterations(rec)) is not None]
    if not cold:
        return None
    cold_intervals, iterations = cold[-1]
    halvings = max(1.0, math.log2(intervals / cold_intervals)) if intervals and cold_intervals else 1.0
    return math.ceil(iterations * CARRIED_BUDGET_FACTOR ** halvings - 1e-9)  # 1e-9: a power's rounding error


def other_starts(rec: dict) -> list[dict]:
    """The records of a mesh's starts besides the one it names (a failed carried start, or a carried one retried
    cold after a rise)."""
    return [rec[k] for k in ("failed_start", "other_start") if isinstance(rec.get(k), dict)]


def own_iterations(rec: dict) -> int:
    """The iterations of the start a mesh record names, without those of its other starts (``rec["iterations"]``
    counts them all)."""
    return int(rec["iterations"]) - sum(int(o["iterations"]) for o in other_starts(rec))


def solved_from_default_guess(rec: dict) -> bool:
    """Whether a mesh record's own start is the default guess (also on a neighbour's mesh, a sweep's first)."""
    return str(rec.get("start", "")).startswith("default guess")


def _cold_iterations(rec: dict) -> int | None:
    """The iterations of a mesh record's solve from the default guess (None: it had none), without those of its
    other starts."""
    if solved_from_default_guess(rec):
        return own_iterations(rec)
    if rec.get("default_guess_iterations") is not None:  # a sweep's first mesh, won by another start
        return int(rec["default_guess_iterations"])
    cold = [o for o in other_starts(rec) if o.get("start") == "default guess"]
    return int(cold[0]["iterations"]) if cold else None


def _solve_refined(problem: Problem, sol, nodes: np.ndarray, print_level, log, checkpoint=None,
                   budget: int | None = None) -> tuple:
    """(solution, mesh record) of the refined mesh ``nodes``, from the start ``refined_start`` chooses; a carried
    start that fails or has not converged within ``budget`` iterations is solved again from the default guess,
    and one that rose above the previous mesh's objective too (``retry_on_rise``); the record sums what every
    start cost. With a ``checkpoint``, the solve's iterate is kept every few minutes, and a solve of this mesh that
    was interrupted goes on from the last one kept (within what is left of the budget)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.transcription.outcomes import peaks

    conv = problem.mesh.convergence
    t = time.perf_counter()
    new_problem = problem.with_nodes(nodes)
    ocp = build_ocp(new_problem)
    start, label, kept, given_up = _refined_start_and_kept_iterate(problem, sol, ocp, nodes, checkpoint, log)
    spline = problem.excitation.parameterisation == "spline"
    if start == "default" or not spline:  # measured under the spline only (benchmarks/README.md)
        budget = None
    with _keeping_iterates(checkpoint, nodes, label, kept, log):
        new = _solve_from(ocp, new_problem, sol, start, kept, budget, spline, print_level, log)
    record = mesh_record(new, peaks(new), refined_regions(sol.ocp.nodes, nodes), time.perf_counter() - t, label)
    if kept is not None:  # the record counts the interrupted solve's iterations and time too
        record.update(iterations=record["iterations"] + kept["iteration"],
                      wall_time_s=record["wall_time_s"] + kept["elapsed_s"], resumed_at_iteration=kept["iteration"])
    if given_up is not None:  # that start's own iterations were lost with the process
        record["given_up_start"] = given_up
    if not new.success and (kept is not None or record["start"].startswith("previous mesh")):
        new, record = _solved_again_from_default(ocp, new_problem, new, record, budget, kept, checkpoint, nodes,
                                                 print_level, log)
    previous_objective = sol.objective
    rose = new.objective > previous_objective * (1 + conv.objective_rel_tol)
    # free excitations only: there refinement lowers the objective, so a rise means another basin; under the
    # spline the objective rises with the mesh (a coarse mesh is optimistic), and a rise says nothing
    if new.success and conv.retry_on_rise and not spline and record["start"] == "previous mesh" and rose:
        new, record = _cold_if_lower(new, record, ocp, new_problem, print_level, previous_objective, log)
    return new, record


def _refined_start_and_kept_iterate(problem: Problem, sol, ocp, nodes: np.ndarray, checkpoint, log) -> tuple:
    """(start, its record label, the kept iterate to resume or None, the start given up before or None) of the
    refined mesh ``nodes``: ``refined_start``'s choice, the default guess when the previous mesh's vectors are gone,
    and, when a checkpoint kept an iterate of this mesh, the start that iterate belongs to (a carried start's, or
    the default guess's that followed a carried start given up before the process stopped)."""
    start = refined_start(problem)
    if isinstance(sol, RecordedMesh) and start != "default":
        log("    the previous mesh's vectors were not kept: this mesh starts from the default guess")
        start = "default"
    label = {"default": "default guess", "primal": "previous mesh, primal"}.get(start, "previous mesh")
    kept = None if checkpoint is None else checkpoint.iterate_for(nodes, label, ocp.w0.size, len(ocp.lbg))
    if kept is None and checkpoint is not None and label != "default guess":
        kept = checkpoint.iterate_for(nodes, "default guess", ocp.w0.size, len(ocp.lbg))
        if kept is not None:  # a solve from the default guess stopped: after a carried start given up, or chosen
            given_up = kept.get("after")  # by a version whose auto meant the default guess
            log("    " + ("this mesh's carried start was given up before the process stopped: " if given_up else
                          "this mesh was being solved from the default guess when the process stopped: ")
                + "its solve from the default guess goes on")
            return "default", "default guess", kept, given_up
    return start, label, kept, None


def _solve_from(ocp, problem: Problem, sol, start: str, kept: dict | None, budget: int | None, spline: bool,
                print_level, log):
    """``problem`` on ``ocp``'s mesh: resumed from the ``kept`` iterate (within what is left of ``budget``), from
    the default guess, or from ``sol`` carried over (``start`` ``previous`` or ``primal``)."""
    from colloc_balance.solver.ipopt import Solver

    if kept is not None:
        return resume_solve(ocp, problem, kept, print_level, log,
                            None if budget is None else budget - int(kept["iteration"]))
    if start == "default":
        return Solver(ocp, print_level=print_level).solve(problem)
    return solve_from_carried(ocp, problem, carry_over(sol, ocp), start, print_level, budget, hold_scaling=spline)


def _solved_again_from_default(ocp, problem: Problem, failed_sol, record: dict, budget: int | None,
                               kept: dict | None, checkpoint, nodes: np.ndarray, print_level, log) -> tuple:
    """(solution, mesh record) of the mesh solved once more from the default guess after the start of ``record``
    failed or ran out of its ``budget``; the record keeps that start (``failed_start``) and counts both solves."""
    from colloc_balance.solver.ipopt import Solver
    from colloc_balance.transcription.outcomes import peaks

    over = budget is not None and failed_sol.status == "Maximum_Iterations_Exceeded"
    log(f"    the start from the {record['start']} " + (f"had not converged within {budget} iterations (the "
                                                        "last cold solve's)" if over else f"failed ({failed_sol.status})")
        + ": solving this mesh from the default guess")
    t = time.perf_counter()  # once more from the default guess (a resumed solve: from its own start's iteration 0)
    with _keeping_iterates(checkpoint, nodes, "default guess", None, log, after=record["start"]):
        new = Solver(ocp, print_level=print_level).solve(problem)
    failed = {k: record[k] for k in ("start", "status", "iterations", "wall_time_s")}
    if over:
        failed["budget"] = budget
    if kept is not None:
        failed["resumed_at_iteration"] = kept["iteration"]
    again = {**mesh_record(new, peaks(new), record["refined"], time.perf_counter() - t, "default guess"),
             "failed_start": failed}
    again["iterations"] += failed["iterations"]  # the mesh cost both solves
    again["wall_time_s"] += failed["wall_time_s"]
    return new, again


def _keeping_iterates(checkpoint, nodes: np.ndarray, start: str, kept: dict | None, log, after: str | None = None):
    """The context in which a refined mesh is solved from ``start`` (``after`` the start given up for it, if any):
    its iterates kept in ``checkpoint`` every ``checkpoint.ITERATE_EVERY_S`` (counted on from ``kept``, the iterate
    it resumes from); nothing without one."""
    from contextlib import nullcontext

    from colloc_balance.solver import checkpoint as checkpoint_mod
    from colloc_balance.solver.live import IterateKeeper, keeping_iterates

    if checkpoint is None:
        return nullcontext()

    def keep(iterate: dict) -> None:
        try:
            checkpoint.save_iterate(nodes, start, iterate, after)
        except OSError as exc:  # the solve goes on; the iterate kept before (if any) stays where it was
            log(f"    could not keep the running solve's iterate {iterate['iteration']} in {checkpoint.folder} "
                f"({exc}); the solve goes on")

    first, before, scaling = (0, 0.0, None) if kept is None else (kept["iteration"], kept["elapsed_s"],
                                                                 kept.get("objective_scaling"))
    return keeping_iterates(IterateKeeper(keep, checkpoint_mod.ITERATE_EVERY_S, first, before, scaling))


def resume_solve(ocp, problem: Problem, kept: dict, print_level, log, budget: int | None = None):
    """The interrupted solve of ``ocp`` resumed from its kept iterate: warm, at the barrier parameter it had, and
    with the objective scaled as it was. Ipopt scales the objective by its gradient at the start point; at an
    iterate that gradient is 100-1000x the start's, and a solve scaled there trades the objective for feasibility
    and wanders far from the interrupted path (benchmarks/README.md)."""
    from types import SimpleNamespace

    from colloc_balance.solver.ipopt import Solver

    log(f"    resuming this mesh's solve at iteration {kept['iteration']} (kept {kept['saved_at']}, "
        f"{kept['elapsed_s']:.0f} s into it; barrier parameter {kept['mu']:.2g})")
    guess = SimpleNamespace(w=kept["w"], lam_g=kept["lam_g"], lam_x=kept["lam_x"])
    mu = kept["mu"] if math.isfinite(kept["mu"]) and kept["mu"] > 0 else RESUME_MU_FALLBACK
    return Solver(ocp, warm=True, print_level=print_level, mu_init=mu, max_iterations=budget,
                  obj_scaling_factor=held_objective_scaling(ocp, problem, kept)).solve(problem, guess)


def solve_from_carried(ocp, problem: Problem, carried, start: str, print_level=None, budget: int | None = None,
                       hold_scaling: bool = True):
    """``problem`` on ``ocp``'s mesh solved from ``carried`` (the previous optimum carried over) within ``budget``
    iterations (None: the configured cap): warm, at ``warm_mu_init``, for ``previous``; at Ipopt's cold barrier
    for ``primal``. With ``hold_scaling`` (the spline's loop) the objective is scaled as from the default guess
    (``guess_objective_scaling``); without it, as Ipopt scales it at the carried point (free excitations, as
    measured there)."""
    from colloc_balance.solver.ipopt import Solver

    scaling = guess_objective_scaling(ocp, problem, carried.w) if hold_scaling else None
    if start == "primal":
        return Solver(ocp, print_level=print_level, obj_scaling_factor=scaling,
                      max_iterations=budget).solve(problem, carried)
    return Solver(ocp, warm=True, print_level=print_level, mu_init=problem.mesh.convergence.warm_mu_init,
                  obj_scaling_factor=scaling, max_iterations=budget).solve(problem, carried)


def guess_objective_scaling(ocp, problem: Problem, w: np.ndarray) -> float | None:
    """The obj_scaling_factor under which Ipopt, starting at ``w``, scales the objective as it would starting at
    the default guess. Its gradient-based factor is taken at the start point; at an optimum the objective's
    gradient is ~1000x the default guess's, and a solve scaled there trades the objective for feasibility: at
    a small barrier it creeps (benchmarks/README.md). The scaling belongs to the NLP, not to the start. None
    where the default start is not ``ocp.w0`` (feedback laws) or Ipopt scales otherwise."""
    from colloc_balance.solver.ipopt import ipopt_options, objective_gradient_scaling

    if ocp.feedback is not None:
        return None
    opts = ipopt_options(ocp)
    return _scaled_as_at(opts, objective_gradient_scaling(ocp, problem, ocp.w0, opts),
                         objective_gradient_scaling(ocp, problem, np.asarray(w, float), opts))


def held_objective_scaling(ocp, problem: Problem, kept: dict) -> float | None:
    """The obj_scaling_factor under which Ipopt, starting at the kept iterate, scales the objective as the
    interrupted solve did from its own start (None: nothing to hold, Ipopt's own scaling stays)."""
    from colloc_balance.solver.ipopt import ipopt_options, objective_gradient_scaling

    at_start = kept.get("objective_scaling")
    if at_start is None or not math.isfinite(at_start):
        return None
    opts = ipopt_options(ocp)
    return _scaled_as_at(opts, at_start, objective_gradient_scaling(ocp, problem, np.asarray(kept["w"], float), opts))


def _scaled_as_at(opts: dict, wanted: float | None, here: float | None) -> float | None:
    """The configured obj_scaling_factor of ``opts`` times ``wanted`` / ``here`` (the gradient-based factor wanted
    and Ipopt's own at the start point); None when either is None (Ipopt's scaling is not gradient-based)."""
    if here is None or wanted is None:
        return None
    return float(opts.get("ipopt.obj_scaling_factor", 1.0)) * wanted / here


#: the barrier parameter a resumed solve starts with when its kept iterate has none (Ipopt's stats were unreadable)
RESUME_MU_FALLBACK = 1e-2


def _why_agreement_does_not_count(previous_nodes, nodes, indicator, capped: int, blocked: int, conv) -> str:
    """"" when two agreeing meshes converge the loop; else why their agreement says too little: max_intervals let
    too few of the intervals the indicator points at be split, or some of those are at min_interval_s."""
    share = split_share(parts_of(previous_nodes, nodes), indicator) if capped else 1.0
    if share < conv.min_refined_fraction:  # too few intervals put to the test for the agreement to count
        return (f"the last two meshes agree, but max_intervals ({conv.max_intervals}) let the last round "
                f"split only {100 * share:.0f} % of the intervals the indicator points at (less than "
                f"min_refined_fraction, {100 * conv.min_refined_fraction:.0f} %)")
    if blocked and not conv.resolved_at_min_interval:  # the agreement says nothing about those intervals
        return (f"the last two meshes agree, but {blocked} interval(s) that the indicator points at are "
                f"already at min_interval_s ({1e3 * conv.min_interval_s:g} ms) and could not be tested")
    return ""


def _cold_if_lower(new, record: dict, ocp, new_problem: Problem, print_level, previous_objective: float, log):
    """A refined mesh whose optimum from the previous mesh's start lies above the previous mesh's objective
    (beyond the tolerance) most likely slid into another basin: solve the same mesh from the default guess
    too and keep the lower optimum. Both starts are recorded (``other_start``) and their cost summed."""
    from colloc_balance.solver.ipopt import Solver
    from colloc_balance.transcription.outcomes import peaks

    log(f"    the objective rose {100 * (new.objective / previous_objective - 1):.2f} % above the previous mesh's: "
        "solving this mesh from the default guess too")
    t = time.perf_counter()
    cold = Solver(ocp, print_level=print_level).solve(new_problem)
    wall = time.perf_counter() - t
    cold_rec = mesh_record(cold, peaks(cold), record["refined"], wall, "default guess")
    keep_cold = cold.success and cold.objective < new.objective
    kept, other = (cold_rec, record) if keep_cold else (record, cold_rec)
    kept = {**kept, "other_start": {k: other[k] for k in ("start", "status", "objective", "peaks", "iterations",
                                                          "wall_time_s")}}
    kept["iterations"] = record["iterations"] + cold_rec["iterations"]  # the mesh cost both solves
    kept["wall_time_s"] = record["wall_time_s"] + cold_rec["wall_time_s"]
    return (cold if keep_cold else new), kept


def own_nodes(problem: Problem) -> np.ndarray:
    """The node times (s) of a problem's own mesh."""
    from colloc_balance.transcription.mesh import collocation_mesh
    from colloc_balance.transcription.schemes import SCHEMES

    return collocation_mesh(problem, SCHEMES[problem.mesh.scheme]).nodes


def convergence_record(problem: Problem, history: list[dict], converged: bool, reason: str) -> dict:
    """summary.json's ``mesh.convergence``: the verdict, the tolerances, the estimated limits."""
    conv = problem.mesh.convergence
    ns = [h["intervals"] for h in history]
    est = {"objective": extrapolate([h["objective"] for h in history], ns)}
    for k in PEAK_KEYS:
        est[k] = extrapolate([h["peaks"][k] for h in history], ns)
    last_diff = history[-1].get("difference_to_previous") or {}
    remaining = {}
    for k in ("objective",) + PEAK_KEYS:
        r = est[k]["remaining_error"]
        # without an extrapolation, the last difference between meshes bounds what is left (order >= 1, the
        # meshes' resolution at least doubling where it matters)
        if r is None and last_diff:
            r = last_diff["objective_rel"] * abs(history[-1]["objective"]) if k == "objective" else last_diff[k]
        remaining[k] = r
    return {"converged": converged, "reason": "" if converged else reason,
            # intervals the indicator pointed at on the last refinement that were already min_interval_s long
            "intervals_at_min_interval": int(history[-1].get("blocked_intervals", 0)),
            "tolerances": {"objective_rel": conv.objective_rel_tol, "peak_deg": conv.peak_deg_tol,
                           "peak_cm": conv.peak_cm_tol},
            "rounds": len(history), "estimate": est, "remaining_error": remaining}


def _round_line(rec: dict, diffs: dict | None) -> str:
    p = rec["peaks"]
    s = (f"mesh {rec['intervals']} intervals (h {1e3 * rec['min_interval_s']:.2f}-{1e3 * rec['max_interval_s']:.1f} ms): "
         f"{rec['status']}, {rec['iterations']} it, {rec['wall_time_s']:.1f} s, objective {rec['objective']:.6g}, "
         f"CoM {p['com_cm']:.3f} cm, trunk {p['trunk_deg']:.2f}, hip {p['hip_flexion_deg']:.2f}, "
         f"knee {p['knee_flexion_deg']:.2f} deg")
    if diffs:
        worst = max((v for k, v in diffs.items() if k not in ("objective_rel", "com_cm")), default=0.0)
        s += (f"; change {100 * diffs['objective_rel']:.2f} %, peaks <= {worst:.3f} deg, "
              f"CoM {diffs['com_cm']:.3f} cm")
    return s
