"""colloc_balance: predictive simulation of standing balance by direct collocation (CasADi + Ipopt).

The flow, one folder per step (each may import only the folders before it):

    model/          the model description: schema, overrides, muscle-path fits
    dynamics/       multibody, muscle, activation, contact, passive and constraint dynamics
    problem/        problem files, the platform perturbation, the cost
    transcription/  collocation schemes, the OCP (one NLP), derivatives, quiet standing, reported peaks
    verify/         forward simulation, the stabilised replay and the verdicts
    solver/         Ipopt on one mesh, mesh refinement to convergence, post-optimal sensitivity
    output/         case folders, figures, animations, web pages, study reports
    studies/        one case, sweeps, continuation, sensitivity, populations
    opensim/        everything that talks to OpenSim (import, check-model, Moco), in its own process
    cli.py          the ``colloc-balance`` command

The public API is importable from here; importing the package imports nothing heavy (each name is
loaded on first use):

    import colloc_balance as cb
    problem = cb.load_problem("problems/set1_com.yaml")
    sol = cb.solve(problem)
    checks = cb.run_checks(sol)
    cb.write_case("results", sol, checks, problem.config_hash())
"""
from __future__ import annotations

from importlib import import_module

from colloc_balance.version import __version__

#: public name -> the module that defines it
_API = {
    "load_model": "colloc_balance.model.schema",
    "Model": "colloc_balance.model.model",
    "load_problem": "colloc_balance.problem.problem_file",
    "Problem": "colloc_balance.problem.problem",
    "build_ocp": "colloc_balance.transcription.ocp",
    "peaks": "colloc_balance.transcription.outcomes",
    "solve": "colloc_balance.solver.solve",
    "Solution": "colloc_balance.solver.ipopt",
    "forward_simulate": "colloc_balance.verify.simulate",
    "run_checks": "colloc_balance.verify.checks",
    "write_case": "colloc_balance.output.results",
    "format_summary": "colloc_balance.output.terminal",
    "make_report": "colloc_balance.output.report",
    "run_case": "colloc_balance.studies.case",
    "load_sweep": "colloc_balance.studies.sweep_file",
    "run_sweep": "colloc_balance.studies.sweep",
    "run_continuation": "colloc_balance.studies.continuation",
}
__all__ = ["__version__", *_API]


def __getattr__(name: str):
    if name in _API:
        value = getattr(import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'colloc_balance' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
