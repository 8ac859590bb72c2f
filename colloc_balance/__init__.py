"""colloc_balance: predictive simulation of standing balance by direct collocation (CasADi + Ipopt).

Importing the package imports nothing heavy; use the submodules:
``colloc_balance.problem.load_problem``, ``colloc_balance.solve.solve``,
``colloc_balance.verify.checks.run_checks`` (the forward checks and verdicts),
``colloc_balance.case.run_case``.
"""
__version__ = "0.1.0"
