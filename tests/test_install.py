"""An installed package (a wheel, outside the checkout) carries the shipped models and problems and finds
them by name; a checkout finds its own."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from colloc_balance.problem.shipped import find_shipped, shipped_names, shipped_root

ROOT = Path(__file__).resolve().parent.parent


def test_shipped_files_are_found_by_name_and_paths_pass_through(tmp_path):
    assert shipped_root() == ROOT  # in a checkout: its own folders
    assert find_shipped("set1_com") == ROOT / "problems" / "set1_com.yaml"
    assert find_shipped("3d/set1_com.yaml") == ROOT / "problems" / "3d" / "set1_com.yaml"
    assert find_shipped("table2") == ROOT / "problems" / "table2.yaml"
    assert find_shipped("no_such_case") is None
    mine = tmp_path / "set1_com.yaml"
    mine.write_text("x")
    assert find_shipped(str(mine)) is None  # a path to a file of the user's is theirs
    names = shipped_names()
    assert "set1_com" in names and "3d/table2" in names and "feedback/law" in names


@pytest.mark.slow(seconds=30)
def test_a_wheel_solves_a_shipped_case_by_name_from_another_directory(tmp_path):
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(wheels)],
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = wheels.glob("colloc_balance-*.whl")
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)  # what pip install puts in site-packages
    assert (site / "colloc_balance" / "_shipped" / "problems" / "set1_trunk.yaml").is_file()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "COLLOC_BALANCE_FIGURES": "none"}
    where = subprocess.run([sys.executable, "-c", "import colloc_balance.problem.shipped as s; print(s.shipped_root())"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, timeout=60)
    assert Path(where.stdout.strip()) == site / "colloc_balance" / "_shipped", where.stderr
    run = subprocess.run([sys.executable, "-m", "colloc_balance.cli", "solve", "set1_trunk", "--intervals", "10",
                          "--set", "mesh.convergence.enabled=false", "--print-level", "0", "--out", "out"],
                         cwd=elsewhere, env=env, capture_output=True, text=True, timeout=600)
    summ = json.loads((elsewhere / "out" / "set1_trunk" / "summary.json").read_text())
    assert summ["solver"]["success"], run.stdout[-2000:] + run.stderr[-2000:]
    assert summ["problem_file"].startswith(str(site))
