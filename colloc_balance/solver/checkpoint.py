"""Mesh-loop checkpoints: every mesh the convergence loop has solved, kept on disk, so that an interrupted
solve (a killed process, a full session, Ctrl-C) resumes at the mesh it had reached instead of starting over.

A checkpoint is a folder holding ``state.json`` (what it belongs to, the starts tried on the first mesh, the
mesh history so far, the verdict once the loop has ended) and the primal-dual vectors of the last mesh
solved (``mesh_NN.npz``). Both are written atomically (a temporary file renamed into place), the vectors
first, so a process killed while writing leaves the previous checkpoint intact. Resuming rebuilds the last
mesh's NLP from its nodes and goes on exactly as the uninterrupted loop would have: the next refinement and
its start are functions of that solution alone.

Where the next mesh's nodes depend on the last one's nodes alone (every interval halved: the spline's loop),
``state.json`` is enough to go on: a checkpoint opened with ``vectors_optional`` whose vectors file is missing (its
state copied to another machine without it, as the reference tables keep their unfinished cases) is kept, and the
loop solves the next mesh on the recorded nodes' refinement, from the default guess. Where the uninterrupted loop
would have carried the last optimum over (the sagittal spline), that next mesh is thus solved from another start.

A mesh in progress is kept too: every ``ITERATE_EVERY_S`` of its solve, Ipopt's iterate (primal-dual vectors and
barrier parameter) is written to ``iterate.npz`` with the mesh's nodes and start. A loop resumed on that mesh starts
its solve there, warm, instead of from the iteration 0 of its start: a 3D mesh of several hours survives a killed
process with at most a few minutes lost. The resumed solve is not the uninterrupted one to the bit (Ipopt's internal
state, such as its filter, starts afresh), so its record says where it was resumed (``resumed_at_iteration``); it is
checked like every other mesh. The file goes when the mesh is solved.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

FORMAT = "colloc_balance.checkpoint/1"
#: the least solving time (s) between two saves of a running mesh's iterate: a 3D iterate is a few MB
ITERATE_EVERY_S = 300.0
#: the file of the running mesh's last iterate
ITERATE_NAME = "iterate.npz"


class Checkpoint:
    """The checkpoint folder of one solve; ``key`` identifies what it may resume (configuration hash and how
    the solve was started): a folder written for another key is discarded, never resumed. ``also``: other keys of
    the same solve it may resume (the same problem under an earlier version of the configuration hash); what it
    saves carries ``key``."""

    def __init__(self, folder: str | Path, key: str, also: tuple[str, ...] = (), vectors_optional: bool = False):
        self.folder = Path(folder)
        self.key, self.also = key, tuple(also)
        self._state: dict | None = None
        self.discarded = False
        state = self._read_state()
        #: False when the last mesh's vectors file is missing and ``vectors_optional`` kept the state anyway
        self.vectors_kept = not (state is not None and vectors_optional and state.get("last")
                                 and not (self.folder / state["last"]).exists() and _repeatable_without_vectors(state))
        if state is not None and (state.get("format") != FORMAT or state.get("key") not in (key, *also)
                                  or not VECTORS_NAME.fullmatch(str(state.get("last") or "mesh_00.npz"))
                                  or (self.vectors_kept and not self._vectors_readable(state))):
            self.remove()  # another configuration's (or an older format's) loop, or damaged: nothing to resume
            self.discarded = True
            state = None
        self._state = state

    def _vectors_readable(self, state: dict) -> bool:
        """False when the state names a vectors file that is missing or cannot be read whole."""
        if not state.get("last"):
            return True
        try:
            with np.load(self.folder / state["last"], allow_pickle=False) as data:
                return all(data[k].size >= 0 for k in ("w", "lam_g", "lam_x", "nodes_s", "meta"))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return False

    def _read_state(self) -> dict | None:
        try:
            return json.loads((self.folder / "state.json").read_text())
        except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
            return None

    # -- what a resumed solve reads ------------------------------------------------------------------------------
    @property
    def attempts(self) -> list | None:
        """The starts tried on the first mesh (summary.json ``attempts``), None when not yet saved."""
        return None if self._state is None else self._state.get("attempts")

    @property
    def has_mesh(self) -> bool:
        """True when at least one mesh of the loop has been saved (a state whose vectors cannot be read was
        discarded when the checkpoint was opened)."""
        return self._state is not None and bool(self._state.get("history")) and bool(self._state.get("last"))

    @property
    def history(self) -> list[dict]:
        return [] if self._state is None else list(self._state.get("history") or [])

    @property
    def final(self) -> dict | None:
        """The loop's verdict ({converged, reason}) when it had ended, else None."""
        return None if self._state is None else self._state.get("final")

    def describe(self) -> str:
        """One line for the log: where a resumed loop goes on from."""
        h = self.history
        last = h[-1]
        return (f"resuming the mesh loop from its checkpoint ({self.folder}): {len(h)} mesh(es) solved, the last on "
                f"{last['intervals']} intervals (objective {last['objective']:.6g}), saved {self._state['saved_at']}")

    def last_solution(self, problem):
        """The last saved mesh's Solution of ``problem`` (its NLP rebuilt on the saved nodes), with the solver
        facts (status, iterations, time, objective, Ipopt's per-iteration record) as they were."""
        from colloc_balance.solver.ipopt import solution_from_vectors
        from colloc_balance.transcription.ocp import build_ocp

        with np.load(self.folder / self._state["last"], allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
        meta = json.loads(str(data["meta"]))
        on_mesh = problem.with_nodes(data["nodes_s"])
        sol = solution_from_vectors(build_ocp(on_mesh), on_mesh, data["w"], data["lam_g"], data["lam_x"],
                                    meta["status"])
        sol.success, sol.iterations, sol.wall_time_s = bool(meta["success"]), int(meta["iterations"]), \
            float(meta["wall_time_s"])
        sol.objective, sol.history, sol.start = float(meta["objective"]), meta["history"], meta["start"]
        return sol

    # -- what a running solve writes -----------------------------------------------------------------------------
    def iterate_for(self, nodes_s: np.ndarray, start: str, n_w: int, n_g: int) -> dict | None:
        """The saved iterate of the mesh on ``nodes_s`` (s) solved from ``start``, as ``save_iterate`` got it (with
        ``saved_at``), when there is one of that mesh, start and size that can be read whole; else None."""
        try:
            with np.load(self.folder / ITERATE_NAME, allow_pickle=False) as npz:
                data = {k: npz[k] for k in ("w", "lam_g", "lam_x", "nodes_s", "meta")}
            meta = json.loads(str(data["meta"]))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        nodes = np.asarray(nodes_s, float)
        if (meta.get("key") not in (self.key, *self.also) or meta.get("start") != start or data["nodes_s"].shape != nodes.shape
                or not np.array_equal(data["nodes_s"], nodes) or data["w"].size != n_w or data["lam_x"].size != n_w
                or data["lam_g"].size != n_g):
            return None
        return {"w": data["w"], "lam_g": data["lam_g"], "lam_x": data["lam_x"], "iteration": int(meta["iteration"]),
                "mu": float(meta["mu"]), "elapsed_s": float(meta["elapsed_s"]), "saved_at": meta["saved_at"],
                "objective_scaling": meta.get("objective_scaling"), "after": meta.get("after")}

    def save_iterate(self, nodes_s: np.ndarray, start: str, iterate: dict, after: str | None = None) -> None:
        """Keep the running solve's ``iterate`` (``live.IterateKeeper``'s dict) of the mesh on ``nodes_s`` (s) solved
        from ``start`` (``after`` the start given up for it, if any); it replaces the one before, atomically."""
        self.folder.mkdir(parents=True, exist_ok=True)
        meta = {"key": self.key, "start": start, "after": after, "iteration": int(iterate["iteration"]),
                "mu": float(iterate["mu"]),
                "elapsed_s": float(iterate["elapsed_s"]), "objective_scaling": iterate.get("objective_scaling"),
                "saved_at": time.strftime("%Y-%m-%d %H:%M:%S")}
        _atomic(self.folder / ITERATE_NAME,
                lambda fh: np.savez(fh, w=iterate["w"], lam_g=iterate["lam_g"], lam_x=iterate["lam_x"],
                                    nodes_s=np.asarray(nodes_s, float), meta=np.array(json.dumps(meta))))

    def drop_iterate(self) -> None:
        """The mesh whose iterate was kept is solved: the iterate is no longer where a resumed loop goes on."""
        (self.folder / ITERATE_NAME).unlink(missing_ok=True)

    def save_attempts(self, attempts: list) -> None:
        self._write_state({**(self._state or {}), "attempts": attempts})

    def save_mesh(self, sol, history: list[dict]) -> None:
        """Save ``sol`` (the last mesh solved, the one the loop goes on from) and the history so far."""
        self.folder.mkdir(parents=True, exist_ok=True)
        name = f"mesh_{len(history) - 1:02d}.npz"
        meta = {"status": sol.status, "success": bool(sol.success), "iterations": int(sol.iterations),
                "wall_time_s": float(sol.wall_time_s), "objective": float(sol.objective),
                "history": {k: [float(v) for v in vals] for k, vals in (sol.history or {}).items()},
                "start": sol.start or {}}
        _atomic(self.folder / name, lambda fh: np.savez(fh, w=sol.w, lam_g=sol.lam_g, lam_x=sol.lam_x,
                                                        nodes_s=np.asarray(sol.ocp.nodes, float),
                                                        meta=np.array(json.dumps(meta, default=_plain))))
        previous = None if self._state is None else self._state.get("last")
        self._write_state({**(self._state or {}), "history": history, "last": name, "final": None})
        if previous and previous != name:
            (self.folder / previous).unlink(missing_ok=True)
        self.drop_iterate()

    def save_final(self, converged: bool, reason: str, history: list[dict]) -> None:
        """The loop has ended: its verdict, so a process killed before the result is written need not
        decide it again."""
        self._write_state({**(self._state or {}), "history": history, "final": {"converged": bool(converged),
                                                                                "reason": reason}})

    def remove(self) -> None:
        """Delete the checkpoint (the result it led to is written)."""
        shutil.rmtree(self.folder, ignore_errors=True)
        if self.folder.parent.name == ".checkpoints":  # (checkpoint_folder) once no case has one, that folder too
            try:
                self.folder.parent.rmdir()
            except OSError:
                pass
        self._state = None

    def _write_state(self, state: dict) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        state = {**state, "format": FORMAT, "key": self.key, "saved_at": time.strftime("%Y-%m-%d %H:%M:%S")}
        text = json.dumps(state, indent=1, default=_plain)
        _atomic(self.folder / "state.json", lambda fh: fh.write(text.encode()))
        self._state = state


def _repeatable_without_vectors(state: dict) -> bool:
    """True when the last mesh's record gives what resuming without its vectors needs: its nodes (increasing, one
    more than its intervals). Should the loop end on that mesh, it is solved again from the default guess and
    checked against its record (``refinement._solve_recorded_mesh_again``)."""
    history = state.get("history") or []
    rec = history[-1] if history and isinstance(history[-1], dict) else {}
    nodes = rec.get("nodes_s")
    try:
        t = np.asarray(nodes, float)
        ok = t.ndim == 1 and len(t) == int(rec.get("intervals", -1)) + 1 and bool(np.all(np.diff(t) > 0))
    except (TypeError, ValueError):
        ok = False
    return ok


#: the only name ``state.json`` may give the vectors file (the checkpoint deletes the one it replaces)
VECTORS_NAME = re.compile(r"mesh_\d+\.npz")


def _plain(v):
    """numpy scalars and arrays as JSON values."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _atomic(path: Path, write) -> None:
    """Write ``path`` through a temporary sibling renamed into place (never a half-written file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())  # on disk before it replaces the previous file (a power cut keeps one of them)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def checkpoint_folder(out_dir: str | Path, case: str) -> Path:
    """Where the checkpoint of ``case`` solved into ``out_dir`` lives: ``out_dir/.checkpoints/<case>``."""
    return Path(out_dir) / ".checkpoints" / case
