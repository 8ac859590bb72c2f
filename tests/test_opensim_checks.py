"""Against OpenSim (subprocess): check-model rows, and the importer reproduces the shipped file."""
from __future__ import annotations

import numpy as np
import pytest

from colloc_balance.opensim import bridge as opensim_bridge
from colloc_balance.opensim import check_model

from conftest import SHIPPED_MODEL, UNPINNED_ENV, assert_same_model_file


def test_curves_and_reduced_dynamics_match_opensim(requires_opensim, model, dyn):
    rows = check_model.check_curves(model) + check_model.check_dynamics(model, dyn, np.random.default_rng(0), 20)
    bad = [r for r in rows if not r.ok]
    assert not bad, check_model.format_rows(bad)


def test_worker_builds_small_opensim_model_in_test(requires_opensim, tmp_path):
    """A two-link pendulum written in our format: OpenSim's inverse dynamics equals ours."""
    import yaml

    from colloc_balance.dynamics.system import build_dynamics
    from colloc_balance.model.schema import model_from_dict

    doc = yaml.safe_load(SHIPPED_MODEL.read_text())
    doc["bodies"] = doc["bodies"][:3]
    doc["joints"] = doc["joints"][:2]
    doc["muscles"] = []
    doc["hat"]["body"] = "femur"
    doc["passive_moments"]["coordinates"] = doc["passive_moments"]["coordinates"][:2]
    f = tmp_path / "two_link.yaml"
    f.write_text(yaml.safe_dump(doc))
    m = model_from_dict(doc, f)
    d = build_dynamics(m)
    rng = np.random.default_rng(1)
    states = np.hstack([rng.uniform(-1, 1, (5, 6)), rng.normal(size=(5, 3))])
    ref = opensim_bridge.run_task("reduced_id", {"model": str(f), "states": states})
    for s, t in zip(states, ref["tau"]):
        _, tau = d.inverse_dynamics(s[0:2], s[2:4], s[4:6], s[6], s[7], s[8])
        np.testing.assert_allclose(np.array(tau).ravel(), t[1:], rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_check_model_passes(gait2392_osim, capsys):
    assert check_model.run(SHIPPED_MODEL, gait2392_osim, n_samples=30, seed=11)
    assert "PASS" in capsys.readouterr().out


@pytest.mark.slow(seconds=30)
def test_import_reproduces_shipped_model_on_one_thread(gait2392_osim, tmp_path):
    """An import with one BLAS/OpenMP thread writes the shipped file (``assert_same_model_file``: byte for byte, or a
    warning and 1e-11 where OpenSim's own numbers differ on this CPU). The 3D import (test_model_3d.py) runs on two
    threads against its own shipped file, so each thread count is checked against a committed file, one import each
    (an import is ~25 s of OpenSim's moment arms); no two imports of one model on different thread counts are
    compared byte for byte."""
    import subprocess
    import sys

    env = {**UNPINNED_ENV, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = tmp_path / "again.yaml"
    proc = subprocess.run([sys.executable, "-m", "colloc_balance.cli", "import-osim", str(gait2392_osim), "--out",
                           str(out)], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "MISSES TARGET" not in proc.stdout
    assert_same_model_file(out.read_text(), SHIPPED_MODEL.read_text())
