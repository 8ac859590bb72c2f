"""The one entry point for solving a problem: its own mesh, refined until converged when asked."""
from __future__ import annotations

from colloc_balance.problem.problem import Problem
from colloc_balance.solver.ipopt import Solution, solve_on_mesh, start_for
from colloc_balance.solver.refinement import solve_converged
from colloc_balance.solver.whole_model import on_whole_model


def solve(problem: Problem, guess: Solution | None = None, print_level: int | None = None,
          converge: bool | None = None, log=print, checkpoint=None) -> Solution:
    """Build and solve one problem (from the default guess, or warm-started from ``guess``).

    With ``mesh.convergence`` on (or ``converge=True``) the mesh is refined until two successive meshes
    agree (``refinement.solve_converged``); ``converge=False`` solves the problem's mesh only
    (``ipopt.solve_on_mesh``: the guess's NLP is reused when only the weights differ; a guess of another
    size cannot warm-start it and raises ValueError). ``checkpoint`` (``checkpoint.Checkpoint``): the mesh
    loop saves every mesh there and resumes from it. A problem solved on the model's symmetric half
    (``symmetry: sagittal``) is returned read on the whole model (``whole_model.on_whole_model``), the half's own
    solution as its ``reduced``; a guess of either kind starts it."""
    guess = start_for(problem, guess)
    if converge or (converge is None and problem.mesh.convergence.enabled):
        sol = solve_converged(problem, guess=guess, print_level=print_level, log=log, checkpoint=checkpoint)
    else:
        sol = solve_on_mesh(problem, guess, print_level)
    return on_whole_model(sol)
