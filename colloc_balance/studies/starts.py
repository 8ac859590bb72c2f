"""A sweep case's starts on its first mesh: the continuation from its warm-start neighbour (on the neighbour's
mesh or its own), the default guess and random starts, solved and the best kept."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from colloc_balance.problem.problem import Problem
from colloc_balance.studies.case import attempt_record


#: Which starts a sweep tries for each case: ``both`` (the continuation from the sweep file's
#: warm_start case and the default guess, the lower objective kept), ``continuation`` (the warm start,
#: the default guess only when it fails), ``cold`` (the default guess only).
STARTS = ("both", "continuation", "cold")


#: On which mesh a warm-started case's starts are solved when its mesh converges: ``own`` (the problem's own
#: first mesh, e.g. 50 uniform intervals; the default) or ``neighbour`` (the coarser of the two meshes on which its
#: ``warm_start`` case's loop ended, so the loop goes on from a mesh that already resolves the response).
FIRST_MESHES = ("own", "neighbour")


def neighbour_start_nodes(folder: Path) -> np.ndarray | None:
    """Node times (s) of the coarser of the two meshes on which a finished case's mesh loop ended (its only
    mesh when it solved one); None when its summary does not record them (a loop off, an older folder)."""
    try:
        history = json.loads((folder / "summary.json").read_text())["mesh"]["history"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return None
    rec = history[-2] if len(history) >= 2 else (history[-1] if history else None)
    if not rec or "nodes_s" not in rec:
        return None
    return np.asarray(rec["nodes_s"], float)


def starting_mesh_problem(problem: Problem, guess_dir: str | None) -> Problem:
    """``problem`` on the mesh its starts are solved on: its ``warm_start`` neighbour's (``neighbour_start_nodes``)
    when there is one that fits this problem's window and delay, its own mesh otherwise."""
    from colloc_balance.solver.refinement import own_nodes

    if guess_dir is None:
        return problem
    nodes = neighbour_start_nodes(Path(guess_dir))
    if nodes is None:
        return problem
    on_it = problem.with_nodes(nodes)
    try:
        own_nodes(on_it)  # raises when the nodes miss this problem's window ends, delay end or terminal window
    except ValueError:
        return problem
    return on_it


def best_first_mesh(problem: Problem, guess_dir: str | None, starts: str, multistart: int, print_level: int = 0):
    """(the lowest successful optimum on the problem's first mesh, every attempt's record, the chosen start's
    label): the continuation from the ``warm_start`` case's optimum carried onto it, the default guess, and
    ``multistart`` random starts, as ``starts`` asks."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.ipopt import Solver

    ocp = build_ocp(problem)
    attempts, candidates = [], []
    if guess_dir is not None and starts != "cold" and not (Path(guess_dir) / "solution.npz").is_file():
        attempts.append({"start": f"warm from {Path(guess_dir).name}", "status": "skipped: its solution is not kept "
                         "(a summary only)", "success": False, "iterations": 0, "wall_time_s": 0.0})
    elif guess_dir is not None and starts != "cold":
        label = f"warm from {Path(guess_dir).name}"
        sol = _continuation_start(problem, ocp, Path(guess_dir), print_level)
        if sol is None:
            attempts.append({"start": label, "status": "skipped: other NLP size", "success": False, "iterations": 0,
                             "wall_time_s": 0.0})
        else:
            candidates.append(sol)
            attempts.append(attempt_record(label, sol))
    if starts != "continuation" or not any(c.success for c in candidates):
        sol = Solver(ocp, print_level=print_level).solve(problem)
        candidates.append(sol)
        attempts.append(attempt_record("default guess", sol))
    for k in range(multistart):
        w0 = random_start(ocp, k + 1)
        sol = Solver(ocp, print_level=print_level).solve(problem, GuessSolution(w0, np.zeros(len(ocp.lbg)), np.zeros(len(ocp.lbw))))
        candidates.append(sol)
        attempts.append(attempt_record(f"random start {k + 1} (seed {k + 1})", sol))
    ok = [i for i, c in enumerate(candidates) if c.success]
    best = min(ok, key=lambda i: candidates[i].objective) if ok else len(candidates) - 1
    tried = [a for a in attempts if "objective" in a]
    for i, a in enumerate(tried):
        a["chosen"] = i == best
    return candidates[best], attempts, tried[best]["start"]


def load_guess(folder: Path):
    """(primal-dual solution, mesh nodes (s) or None) of a finished case folder."""
    data = np.load(folder / "solution.npz")
    nodes = data["nodes_s"] if "nodes_s" in data.files else None
    return GuessSolution(data["w"], data["lam_g"], data["lam_x"]), nodes


def _continuation_start(problem: Problem, ocp, folder: Path, print_level: int = 0):
    """The case solved on its first mesh from the optimum in ``folder`` (a neighbouring case): used as it is
    when it is of the same mesh, carried over (primal and dual) from its own mesh otherwise. None when it
    fits no NLP of this problem (another model or formulation)."""
    from colloc_balance.transcription.ocp import build_ocp
    from colloc_balance.solver.carry_over import carry_over
    from colloc_balance.solver.ipopt import Solver, solution_from_vectors

    guess, nodes = load_guess(folder)
    if nodes is None or (len(nodes) == len(ocp.nodes) and np.allclose(nodes, ocp.nodes)):
        if guess.w.shape != ocp.w0.shape:
            return None
        return Solver(ocp, warm=True, print_level=print_level).solve(problem, guess)
    own = problem.with_nodes(nodes)
    own_ocp = build_ocp(own)
    if guess.w.shape != own_ocp.w0.shape:
        return None
    neighbour = solution_from_vectors(own_ocp, own, guess.w, guess.lam_g, guess.lam_x)
    mu = problem.mesh.convergence.warm_mu_init
    return Solver(ocp, warm=True, print_level=print_level, mu_init=mu).solve(problem, carry_over(neighbour, ocp))


def random_start(ocp, seed: int) -> np.ndarray:
    """The default guess with the free excitations drawn uniformly in [lower activation bound, 0.5]; a feedback
    law's gains drawn uniformly in [0, 1] per signal scale instead (its excitations follow from them)."""
    rng = np.random.default_rng(seed)
    x, u, e, ec = ocp.layout.split(ocp.w0.copy())
    gains = np.asarray(ocp.layout.gains(ocp.w0))
    if ocp.layout.n_gains:
        gains = rng.uniform(0.0, 1.0, size=gains.shape)
    else:
        e = rng.uniform(ocp.problem.bounds.activation[0], 0.5, size=np.shape(e))
    return ocp.layout.pack(x, u, e, ec if ocp.layout.free_constant else None, gains, ocp.layout.sensed(ocp.w0),
                           ocp.layout.feedforward(ocp.w0))


@dataclass
class GuessSolution:
    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
