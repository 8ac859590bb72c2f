"""A solved case's folder (formulation section 9): summary.json, trajectories CSV, OpenSim .sto/.mot, a figure,
the animation of the motion (motion.gif) and a page to look at it all (index.html).

Folders are written atomically: everything goes to a temporary sibling that is renamed
into place at the end, so a killed run never leaves a half-written case.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from colloc_balance.output.animation import write_animation
from colloc_balance.output.html import write_case_page
from colloc_balance.output.summary import finite, summary, summary_json
from colloc_balance.output.tables import (joint_of, opensim_coordinates, opensim_speeds, trajectory_columns, write_csv,
                                          write_knots_csv, write_sto)
from colloc_balance.output.trajectory_figure import plot
from colloc_balance.verify.checks import Checks, require_whole_model


#: The environment variable that turns the per-case figures (trajectories.png, motion.gif and a feedback case's
#: gains.png and feedback_contributions.png) off: ``none``; ``all`` (or unset) draws them. The command line's
#: ``--no-figures`` sets it, so a sweep's worker processes inherit it. Drawing is ~40 % of a small case's time.
FIGURES_ENV = "COLLOC_BALANCE_FIGURES"


def figures_wanted() -> bool:
    """Whether case folders get their figures (``COLLOC_BALANCE_FIGURES``: ``all``, the default, or ``none``)."""
    value = os.environ.get(FIGURES_ENV, "all").strip().lower()
    if value not in ("all", "none"):
        raise ValueError(f"environment variable {FIGURES_ENV}={value!r}: expected all or none "
                         "(none: no per-case figures or animation, as --no-figures)")
    return value == "all"


def write_case(out_dir: str | Path, sol, checks: Checks, config_hash: str = "",
               attempts: list | None = None, extra_files: dict | None = None,
               figures: bool | None = None) -> dict:
    """Write ``<out_dir>/<case>/`` atomically; returns the summary dict. ``figures`` (default
    :func:`figures_wanted`): draw the figures and the animation; without them every data file is still written."""
    require_whole_model(sol, "write_case")
    figures = figures_wanted() if figures is None else figures
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    final = out_dir / sol.problem.case
    tmp = Path(tempfile.mkdtemp(prefix=f".{sol.problem.case}.", dir=out_dir))
    try:
        summ = summary(sol, checks, config_hash, attempts)
        summ["animation"] = (_animate(sol, tmp / "motion.gif") if figures else
                             {"file": "motion.gif", "written": False, "skipped": "figures off (--no-figures)"})
        (tmp / "summary.json").write_text(summary_json(summ))
        names, data = trajectory_columns(sol, checks)
        write_csv(tmp / "trajectories.csv", names, data)
        if sol.ocp.knot_times is not None:
            write_knots_csv(tmp / "excitation_knots.csv", sol)
        onames, odata = opensim_coordinates(sol, sol.states)
        write_sto(tmp / "joint_angles.mot",
                  ["time"] + onames,
                  np.vstack([sol.times, np.vstack([np.degrees(r) if not n.endswith(("_tx", "_ty", "_tz")) else r
                                                   for n, r in zip(onames, odata)])]),
                  True, "joint_angles")
        snames = [f"/jointset/{joint_of(n)}/{n}/{kind}" for kind in ("value", "speed") for n in onames]
        if sol.ocp.model.is_3d:  # every muscle is OpenSim's own
            acts = [f"/forceset/{m.name}/activation" for m in sol.ocp.model.muscles]
            act_rows = list(sol.activations)
        else:
            acts = [f"/forceset/{m.name}_{side}/activation" for m in sol.ocp.model.muscles for side in ("r", "l")]
            act_rows = [a for a in sol.activations for _ in range(2)]
        write_sto(tmp / "states.sto", ["time"] + snames + acts,
                  np.vstack([sol.times, odata, opensim_speeds(sol), np.vstack(act_rows)]), False, "states")
        if figures:
            plot(sol, checks, tmp / "trajectories.png")
        if sol.ocp.feedback is not None:
            from colloc_balance.output.feedback_figures import write_feedback_files

            write_feedback_files(tmp, sol, figures)
        for name, arrays in (extra_files or {}).items():
            np.savez(tmp / name, **arrays)
        write_case_page(tmp, finite(summ))
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return finite(summ)


def _animate(sol, path: Path) -> dict:
    """Write the motion's GIF; a failure to draw it is recorded, never the loss of a solved case."""
    try:
        write_animation(sol, path)
        return {"file": path.name, "written": True}
    except Exception as exc:  # noqa: BLE001 - any drawing failure
        return {"file": path.name, "written": False, "error": f"{type(exc).__name__}: {exc}"}


