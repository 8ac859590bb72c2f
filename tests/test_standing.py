"""Quiet standing: the static optimum is in equilibrium, feasible, and the CoM is ahead of the ankle."""
from __future__ import annotations

import numpy as np

from colloc_balance.transcription import standing
from colloc_balance.cli import main


def test_standing_is_in_equilibrium(model, dyn):
    sol = standing.solve_standing(model, dyn=dyn)
    assert sol.success, sol.status
    assert sol.equilibrium_residual_N_m < 1e-8
    q0, z = sol.posture_rad, np.zeros(3)
    l_mt = dyn.paths(q0, z)[0]
    res = np.array(dyn.contraction(sol.activation, sol.tendon_force_n, np.zeros(dyn.n_m), l_mt,
                                   np.zeros(dyn.n_m))[0]).ravel()
    assert np.max(np.abs(res)) < 1e-8
    # total generalized force is zero: muscles + passive balance gravity exactly
    _, need = dyn.inverse_dynamics(q0, z, z, 0, 0, 0)
    total = np.array(dyn.muscle_moments(q0, sol.tendon_force_n) + dyn.passive(q0, z) - need).ravel()
    assert np.max(np.abs(total)) < 1e-8
    assert model.contact.heel_x_m < sol.cop_x_m < model.contact.toe_x_m
    assert 0.0 < sol.com_x_m < 0.08  # ahead of the ankle, as in human quiet standing
    assert np.all(sol.activation >= standing.MIN_ACTIVATION - 1e-9)
    assert any(n in ("soleus", "med_gas", "lat_gas") for n, _ in sol.active_muscles())


def test_rigid_tendon_standing_close_to_elastic(model, dyn):
    elastic = standing.solve_standing(model, dyn=dyn)
    rigid = standing.solve_standing(model, dyn=dyn, rigid_tendon=True)
    assert rigid.success
    # not equal: the elastic tendons stretch under load, so the fibres hold standing at other lengths (measured:
    # sum a^2 10 % lower with rigid tendons, no activation more than 0.009 apart); a wrong rigid model is far off
    assert abs(np.sum(rigid.activation ** 2) - np.sum(elastic.activation ** 2)) < 0.2 * np.sum(elastic.activation ** 2)
    assert np.max(np.abs(rigid.activation - elastic.activation)) < 0.02


def test_stand_cli_prints_summary(capsys):
    assert main(["stand"]) == 0
    out = capsys.readouterr().out
    assert "CoM ahead of the ankle" in out and "active muscles" in out


def test_stand_cli_takes_a_co_contraction_floor_and_reports_an_infeasible_one(capsys):
    assert main(["stand", "--min-activation", "0.1"]) == 0
    assert main(["stand", "--min-activation", "0.3"]) == 1  # measured: no standing solution from 0.25 on
    assert main(["stand", "--min-activation", "1.5"]) == 2
    assert "--min-activation 1.5" in capsys.readouterr().err


def test_import_osim_missing_file_is_a_clear_error(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "colloc_balance.cli", "import-osim", str(tmp_path / "none.osim"),
                           "--out", str(tmp_path / "m.yaml")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "none.osim: no such file" in proc.stderr
