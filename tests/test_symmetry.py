"""The 3D model's mirror symmetry, checked on the full model's own dynamics at random symmetric states: the
equations the symmetric half model drops are zero or equal to the ones it keeps."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from colloc_balance.dynamics.symmetry import PELVIS_LATERAL, sagittal_half
from colloc_balance.model.schema import load_model

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.fixture(scope="module")
def full():
    from colloc_balance.dynamics.system import build_dynamics

    model = load_model(MODELS / "gait2392_3d.yaml")
    return model, build_dynamics(model), sagittal_half(model)


def _symmetric_states(model, half, rng, spread_rad: float = 0.2):
    """(q, qd, qdd) of the full model on the symmetric motion: random half columns expanded."""
    q0 = np.asarray(model.default_posture_rad(), float)
    q_h = q0[half.kept_q_rows] + rng.normal(0.0, spread_rad, half.n_q)
    return tuple(half.expand_q @ v for v in (q_h, rng.normal(0.0, 1.0, half.n_q), rng.normal(0.0, 3.0, half.n_q)))


def _left_rows(model, half):
    """(left leg rows, their right mates' rows) of the full model's coordinates."""
    coords = list(model.coordinates)
    right = [c for c in half.coordinates if c.endswith("_r")]
    return [coords.index(c[:-2] + "_l") for c in right], [coords.index(c) for c in right]


def test_the_half_has_the_pelvis_sagittal_coordinates_one_leg_its_muscles_and_one_foot(full):
    model, _, half = full
    assert half.coordinates[:3] == ("pelvis_tx", "pelvis_ty", "pelvis_tilt") and half.n_q == 10
    assert half.n_m == 46 and all(m.endswith("_r") for m in half.muscles)
    assert half.expand_lam.shape == (14, 7) and half.expand_q.shape == (20, 10) and half.expand_m.shape == (92, 46)
    sagittal = load_model(MODELS / "gait2392_sagittal.yaml")
    with pytest.raises(ValueError, match="3D models"):
        sagittal_half(sagittal)


def test_dropped_equations_vanish_or_repeat_the_kept_ones_on_symmetric_motion(full):
    """Inverse dynamics (N m, N): the lateral pelvis rows are zero and every left leg row equals its right mate's,
    to rounding (1e-9 of the largest moment); so are the constraint residuals' and the feet forces' rows, the left
    foot's multipliers mirrored by ``expand_lam``."""
    model, dyn, half = full
    coords = list(model.coordinates)
    left, right = _left_rows(model, half)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, qd, qdd = _symmetric_states(model, half, rng)
        _, tau = dyn.inverse_dynamics(q, qd, qdd, 0.01, 0.2, 3.0)
        tau = np.array(tau).ravel()
        scale = np.abs(tau).max()
        assert np.abs(tau[[coords.index(c) for c in PELVIS_LATERAL]]).max() < 1e-9 * scale
        np.testing.assert_allclose(tau[left], tau[right], atol=1e-9 * scale)

        phi, jac = (np.array(v) for v in dyn.constraints(q))
        phi = phi.ravel()
        n_r = len(half.kept_c_rows)
        np.testing.assert_allclose(phi[n_r:], np.diag(half.expand_lam[n_r:]) * phi[:n_r], atol=1e-12)

        lam_r = rng.normal(0.0, 300.0, n_r)  # any right-foot wrench, the left one its mirror
        forces = jac.T @ (half.expand_lam @ lam_r)
        fscale = np.abs(forces).max()
        assert np.abs(forces[[coords.index(c) for c in PELVIS_LATERAL]]).max() < 1e-9 * fscale
        np.testing.assert_allclose(forces[left], forces[right], atol=1e-9 * fscale)
        # without the mirror signs the left foot's wrench would push the pelvis sideways
        wrong = jac.T @ np.concatenate([lam_r, lam_r])
        assert np.abs(wrong[[coords.index(c) for c in PELVIS_LATERAL]]).max() > 1e-3 * fscale


def test_left_muscle_paths_are_their_right_mates_within_the_path_fits(full):
    """Musculotendon lengths (m) and moment arms: each left muscle's equals its right mate's to the per-leg path
    fits' difference. Measured worst over 20 postures: 0.02 mm at standing, 0.03 mm within 0.05 rad of it, 0.12 mm
    within 0.2 rad (beyond the fits' box, 0.4 rad, the polynomials part). Limit 0.1 mm within 0.1 rad; moment arms
    (the paths' derivatives) 0.28 mm measured there, limit 0.5 mm (arms are 10-60 mm)."""
    model, dyn, half = full
    left_m = [list(m.name for m in model.muscles).index(n[:-2] + "_l") for n in half.muscles]
    left, right = _left_rows(model, half)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, qd, _ = _symmetric_states(model, half, rng, spread_rad=0.1)
        l_mt, _, arms = (np.array(v) for v in dyn.paths(q, qd))
        l_mt = l_mt.ravel()
        assert np.abs(l_mt[left_m] - l_mt[half.kept_m_rows]).max() < 1e-4
        # a left muscle's arm about a left coordinate is its mate's about the right one
        np.testing.assert_allclose(arms[np.ix_(left, left_m)], arms[np.ix_(right, half.kept_m_rows)], atol=5e-4)
