"""The animation's geometry against the dynamics' own functions, and the GIF of a sagittal and a 3D
case (quiet standing carried by the moving platform: the NLP's initial guess, no solve needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from colloc_balance.dynamics.system import build_dynamics
from colloc_balance.model.schema import load_model
from colloc_balance.output.animation import frames, stick_figure, write_animation

MODELS = Path(__file__).resolve().parents[1] / "models"
PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.mark.parametrize("name", ["gait2392_sagittal.yaml", "gait2392_3d.yaml"])
def test_stick_figure_com_and_soles_match_the_dynamics(name):
    """The figure's CoM is the dynamics' CoM (1e-12 m: the same expressions, summed in another order);
    the soles' heel and toe points lie on the platform (y = 0 within 3 mm: the imported default posture
    puts the soles there to the importer's rounding) and move with it."""
    model = load_model(MODELS / name)
    dyn = build_dynamics(model)
    fig = stick_figure(model)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = np.array([j.default_rad for j in model.joints]) + 0.05 * rng.standard_normal(model.n_q)
        xp = float(rng.uniform(-0.1, 0.1))
        pts = np.asarray(fig.points(q, xp))
        com = np.asarray(dyn.com(q, np.zeros(model.n_q), np.zeros(model.n_q), xp, 0.0, 0.0)[0]).ravel()
        np.testing.assert_allclose(pts[:, fig.com_index], com, atol=1e-12)
    assert all(0 <= a < pts.shape[1] and 0 <= b < pts.shape[1] for a, b in fig.segments)
    standing = np.array([j.default_rad for j in model.joints])
    soles = [k for k, n in enumerate(fig.names) if n.endswith(("_heel", "_toe"))]
    assert len(soles) == 2 * max(len(model.feet), 1)
    at_0, at_10cm = np.asarray(fig.points(standing, 0.0)), np.asarray(fig.points(standing, 0.1))
    np.testing.assert_allclose(at_0[1, soles], 0.0, atol=3e-3)
    np.testing.assert_allclose(at_10cm[0] - at_0[0], 0.1, atol=1e-12)  # everything rides the platform
    assert len(fig.segments) >= len(model.bodies)


def _standing_solution(problem_file: Path, overrides: dict):
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.solver.ipopt import solution_from_vectors
    from colloc_balance.transcription.ocp import build_ocp

    from colloc_balance.solver.whole_model import on_whole_model

    problem = load_problem(problem_file, overrides)
    ocp = build_ocp(problem)  # the 3D case: the symmetric half, read on the whole model as results are
    return on_whole_model(solution_from_vectors(ocp, problem, ocp.w0, np.zeros(ocp.lbg.size), np.zeros(ocp.lbw.size)))


@pytest.mark.parametrize("problem_file, overrides, views", [
    (PROBLEMS / "set1_com.yaml", {"mesh.intervals": 10, "mesh.convergence.enabled": False}, 1),
    (PROBLEMS / "3d" / "set1_com.yaml", {"mesh.intervals": 6}, 2),
])
def test_gif_of_the_standing_start(tmp_path, problem_file, overrides, views):
    sol = _standing_solution(problem_file, overrides)
    f = frames(sol)
    assert f["points"].shape[0] == f["time"].size == 39  # the whole window, 0 to 1.5 s at 25 frames/s
    assert f["time"][0] == sol.times[0] and abs(f["time"][-1] - sol.times[-1]) < 1e-12
    # the platform drawn is the problem's own motion at the collocation points, linear between them as every frame
    on_points = sol.problem.perturbation.evaluate(sol.times)[0]
    np.testing.assert_allclose(f["platform_x"], np.interp(f["time"], sol.times, on_points), rtol=0, atol=1e-12)
    # the standing guess rides the platform: every heel and toe point keeps its place on it in every frame ...
    names = f["figure"].names
    ends = [names.index(n) for n in names if n.endswith(("_heel", "_toe"))]
    assert len(ends) == 2 * views
    axis = np.asarray(sol.ocp.model.platform_axis)
    on_platform = f["points"][:, :, ends] - f["platform_x"][:, None, None] * axis[None, :, None]
    np.testing.assert_allclose(on_platform, np.broadcast_to(on_platform[:1], on_platform.shape), rtol=0, atol=1e-9)
    # ... and in quiet standing, the first frame, the CoP lies between the heels and the toes (later the guess,
    # held still on an accelerating platform, is no motion and its CoP leaves the feet: drawn, not checked)
    along = f["points"][0, 0, ends]
    assert np.all(np.isfinite(f["cop"])) and along.min() < f["cop"][0, 0] < along.max()
    path = write_animation(sol, tmp_path / "motion.gif")
    from PIL import Image

    with Image.open(path) as gif:
        assert gif.n_frames == f["time"].size
        assert gif.size[0] > 300 * views  # one panel per view
        first = np.asarray(gif.convert("RGB"), dtype=float)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=float)
    assert np.abs(first - last).max() > 100  # the platform has moved
    # every frame shares the first frame's palette: the last one still shows the segments (tab:blue) and the
    # centre of mass (tab:red) in their own colours, within 12 of 255 per channel
    for colour in ((31, 119, 180), (214, 39, 40)):
        assert np.abs(last - np.array(colour)).max(axis=-1).min() <= 12, colour
