"""Where a running solve stands, for whoever watches it: a sweep worker's Ipopt iterations written to a small JSON
file (``OUT/.live/<case>.json``) that the sweep's progress line reads. A mesh of a 3D case can take most of an hour,
and the checkpoints only say which meshes have finished.

The file is written from Ipopt's iteration callback, at most every ``MIN_INTERVAL_S`` (the progress line is printed
every 10 s), and atomically, so a reader never sees half a file. The same callback hands the iterate itself, at most
every few minutes, to whoever keeps it (``keeping_iterates``: the mesh loop's checkpoint, so that a mesh interrupted
after hours resumes near where it stopped). The callback only reads the iterate: the solve's path and result are the
same with it or without it."""
from __future__ import annotations

import contextvars
import json
import os
import time
import weakref
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

#: the least time (s) between two writes of the file
MIN_INTERVAL_S = 2.0

#: the file the solves of this thread report to (a context variable: a Dask worker may run cases as threads)
_target: contextvars.ContextVar[Path | None] = contextvars.ContextVar("live_report", default=None)


@dataclass(frozen=True)
class IterateKeeper:
    """Who keeps the iterates of the solves built in a block (``keeping_iterates``): ``keep`` is called with a dict
    (``w``, ``lam_g``, ``lam_x``: the primal-dual iterate; ``iteration``; ``mu``: Ipopt's barrier parameter;
    ``elapsed_s``: the solve's wall time so far, both counted from ``first_iteration`` / ``elapsed_before_s``, what
    a resumed solve had done before; ``objective_scaling``: the factor the objective was scaled by at the start of
    the solve the iterate belongs to, over the configured one (``Solver.objective_scaling_at``), so that a solve
    resumed from it can hold it: the resumed solve's
    keeper carries the interrupted one's, and a new solve's is found at its start) at most every ``every_s``
    seconds of solving."""

    keep: Callable[[dict], None]
    every_s: float
    first_iteration: int = 0
    elapsed_before_s: float = 0.0
    objective_scaling: float | None = None


_keeper: contextvars.ContextVar[IterateKeeper | None] = contextvars.ContextVar("iterate_keeper", default=None)


@contextmanager
def keeping_iterates(keeper: IterateKeeper):
    """Within the block, every Solver built in this thread hands its iterates to ``keeper``."""
    token = _keeper.set(keeper)
    try:
        yield
    finally:
        _keeper.reset(token)


def live_file(out_dir: str | Path, case: str) -> Path:
    """The file the running solve of ``case`` in the sweep folder ``out_dir`` reports to."""
    return Path(out_dir) / ".live" / f"{case}.json"


@contextmanager
def reporting_to(path: str | Path):
    """Within the block, every Solver built in this thread reports its iterations to ``path``; the file is removed
    when the block ends (and by each solve when it returns)."""
    path = Path(path)
    path.unlink(missing_ok=True)  # a killed worker's last report
    token = _target.set(path)
    try:
        yield
    finally:
        _target.reset(token)
        clear(path)


def clear(path: str | Path) -> None:
    """Remove the report in ``path`` (and a half-written one): no solve is running now."""
    for p in (Path(path), Path(path).with_suffix(".json.tmp")):
        p.unlink(missing_ok=True)


def read_live(path: str | Path) -> dict | None:
    """The last report in ``path`` (``intervals``, ``iteration``, ``objective``, ``infeasibility``), None when there
    is none or it cannot be read."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def iteration_callback(intervals: int, n_x: int, lbg: np.ndarray, ubg: np.ndarray) -> "IterationReport | None":
    """The callback a Solver passes to Ipopt when this process reports (``reporting_to``) or keeps iterates
    (``keeping_iterates``), else None."""
    target, keeper = _target.get(), _keeper.get()
    return None if target is None and keeper is None else IterationReport(target, intervals, n_x, lbg, ubg, keeper)


class IterationReport(ca.Callback):
    """Ipopt's iteration callback: counts the iterations and writes the count, the objective (the cost's units) and
    the largest constraint violation of the iterate to the report file (when there is one), and hands the iterate to
    the keeper (when there is one)."""

    def __init__(self, path: Path | None, intervals: int, n_x: int, lbg: np.ndarray, ubg: np.ndarray,
                 keeper: IterateKeeper | None = None):
        ca.Callback.__init__(self)
        self.path, self.intervals, self.n_x, self.keeper = path, intervals, n_x, keeper
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        self._solver_stats: Callable[[], dict] | None = None
        #: the running solve's objective scaling factor at its start (``IterateKeeper.objective_scaling``)
        self.objective_scaling: float | None = None
        self.restart()
        self.construct("iteration_report", {})

    def attach(self, solver) -> None:
        """The CasADi solver this callback reports for (its stats give the barrier parameter of the iterate); held
        weakly: the solver holds this callback."""
        ref = weakref.ref(solver)
        self._solver_stats = lambda: ref()._solver.stats()

    def restart(self) -> None:
        """A new solve with the same solver: count from iteration 0 (or the keeper's first) again."""
        first = 0 if self.keeper is None else self.keeper.first_iteration
        self.iteration, self._written = first - 1, -np.inf
        self._started, self._kept = time.monotonic(), time.monotonic()

    def finished(self) -> None:
        """The solve has returned: its report is no longer the running solve's."""
        if self.path is not None:
            clear(self.path)

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(len(self.lbg))
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.iteration += 1
        now = time.monotonic()
        if self.path is not None and (self._written == -np.inf or now - self._written >= MIN_INTERVAL_S):
            self._written = now
            try:
                self._write(arg)
            except Exception:  # noqa: BLE001 - a report that cannot be made must not stop the solve (0: go on)
                pass
        if self.keeper is not None and now - self._kept >= self.keeper.every_s:
            self._kept = now
            try:
                self._keep(arg, now)
            except Exception:  # noqa: BLE001 - the keeper says itself what it could not keep; the solve goes on
                pass
        return [0]

    def _keep(self, arg, now: float) -> None:
        names = ca.nlpsol_out()
        stats = self._solver_stats() if self._solver_stats is not None else {}
        mu = (stats.get("iterations") or {}).get("mu") or [float("nan")]
        self.keeper.keep({"w": np.asarray(arg[names.index("x")], float).ravel().copy(),
                          "lam_g": np.asarray(arg[names.index("lam_g")], float).ravel().copy(),
                          "lam_x": np.asarray(arg[names.index("lam_x")], float).ravel().copy(),
                          "iteration": self.iteration, "mu": float(mu[-1]),
                          "elapsed_s": self.keeper.elapsed_before_s + now - self._started,
                          "objective_scaling": self.objective_scaling})

    def _write(self, arg) -> None:
        names = ca.nlpsol_out()
        g = np.asarray(arg[names.index("g")], float).ravel()
        violation = float(np.max(np.maximum(self.lbg - g, 0.0) + np.maximum(g - self.ubg, 0.0), initial=0.0))
        report = {"intervals": self.intervals, "iteration": self.iteration,
                  "objective": float(arg[names.index("f")]), "infeasibility": violation}
        self.path.parent.mkdir(parents=True, exist_ok=True)  # the folder is shared by the workers' reports
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(report))
        os.replace(tmp, self.path)


def describe(report: dict) -> str:
    """``"400 intervals: iteration 87, objective 71,822.1, infeasibility 3.1e-07"``."""
    return (f"{report['intervals']} intervals: iteration {report['iteration']}, objective {report['objective']:,.1f}, "
            f"infeasibility {report['infeasibility']:.1e}")
