"""The importers' pure helpers, without OpenSim: the mass properties of joined parts, an inertia in a rotated
frame, the path fit's target flag, the switch-band mask of the 3D path fits and the 3D check's coordinate map.
(The importers themselves, which need OpenSim and gait2392, are tested in test_opensim_checks.py.)"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from colloc_balance.model import path_fit
from colloc_balance.opensim.osim_import import combined_mass, misses_target, rotated_inertia

MODEL_3D = Path(__file__).resolve().parent.parent / "models" / "gait2392_3d.yaml"
EXACT = 1e-14  # a few operations on numbers of order 1: round-off only


def test_two_point_masses_follow_the_parallel_axis_theorem():
    mass, com, inertia = combined_mass([(1.0, np.zeros(3), np.zeros((3, 3))),
                                        (3.0, np.array([1.0, 0.0, 0.0]), np.zeros((3, 3)))])
    assert mass == 4.0
    np.testing.assert_allclose(com, [0.75, 0.0, 0.0], atol=EXACT)
    # about the centre of mass: 1 kg at 0.75 m and 3 kg at 0.25 m, nothing about the line joining them
    np.testing.assert_allclose(inertia, np.diag([0.0, 0.75, 0.75]), atol=EXACT)


def test_one_part_is_its_own_combination_and_own_inertias_add():
    i_c = np.array([[0.2, 0.01, 0.0], [0.01, 0.3, 0.02], [0.0, 0.02, 0.1]])
    mass, com, inertia = combined_mass([(2.5, np.array([0.1, -0.2, 0.3]), i_c)])
    assert mass == 2.5
    np.testing.assert_allclose(com, [0.1, -0.2, 0.3], atol=EXACT)
    np.testing.assert_allclose(inertia, i_c, atol=EXACT)
    _, _, both = combined_mass([(1.0, np.zeros(3), i_c), (1.0, np.zeros(3), i_c)])  # at one point: the sum
    np.testing.assert_allclose(both, 2 * i_c, atol=EXACT)


def test_a_quarter_turn_swaps_two_moments_and_a_mirror_flips_a_product_of_inertia():
    quarter_z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(rotated_inertia(quarter_z, np.diag([1.0, 2.0, 3.0])), np.diag([2.0, 1.0, 3.0]),
                               atol=EXACT)
    i_c = np.array([[1.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 3.0]])
    mirrored = rotated_inertia(np.diag([1.0, 1.0, -1.0]), i_c)  # the left leg's z = -z: Ixy unchanged
    np.testing.assert_allclose(mirrored, i_c, atol=EXACT)
    mirrored = rotated_inertia(np.diag([1.0, -1.0, 1.0]), i_c)
    assert mirrored[0, 1] == pytest.approx(-0.1) and np.trace(mirrored) == pytest.approx(6.0)


def test_a_path_fit_is_flagged_only_when_it_misses_a_target():
    length, arm = path_fit.LENGTH_RMS_TARGET_MM, path_fit.MOMENT_ARM_RMS_TARGET_MM
    assert misses_target([0.5 * length, 9.0, 0.5 * arm, 9.0]) == ""  # the max errors are not the targets
    assert "MISSES TARGET" in misses_target([1.5 * length, 0.0, 0.5 * arm, 0.0])
    assert "MISSES TARGET" in misses_target([0.5 * length, 0.0, 1.5 * arm, 0.0])


def test_the_switch_band_masks_only_that_muscles_postures_near_its_switches():
    from colloc_balance.opensim.paths_3d import away_from_switches

    postures = np.array([[0.0, 0.45], [0.0, 0.55], [0.0, 0.7], [0.05, 0.3]])
    switches = [(0, 1, 0.5), (1, 0, 0.0)]  # (muscle, coordinate column, switch angle rad)
    np.testing.assert_array_equal(away_from_switches(postures, switches, 0, band=0.1), [False, False, True, True])
    np.testing.assert_array_equal(away_from_switches(postures, switches, 1, band=0.1), [False, False, False, False])
    np.testing.assert_array_equal(away_from_switches(postures, switches, 2, band=0.1), [True] * 4)  # no switch


def test_the_3d_checks_coordinate_map_names_every_joint_and_refuses_one_without_its_opensim_name():
    from colloc_balance.model.schema import load_model
    from colloc_balance.opensim.check_model_3d import coordinate_map

    model = load_model(MODEL_3D)
    rows = coordinate_map(model)
    assert [r[0] for r in rows] == [j.coordinate for j in model.joints]
    assert all(sign in (-1, 1) for _, _, sign in rows) and len({r[1] for r in rows}) == len(rows)
    assert ["knee_flexion_r", "knee_angle_r", -1.0] in rows  # ours is flexion +, OpenSim's knee angle is not
    unnamed = replace(model, joints=(replace(model.joints[0], opensim_coordinate=""),) + tuple(model.joints[1:]))
    with pytest.raises(ValueError, match=f"joint '{model.joints[0].name}' has no opensim_coordinate"):
        coordinate_map(unnamed)
