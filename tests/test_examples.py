"""The examples run as a user runs them (from another directory, on a coarse mesh) and write what they say."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.slow(seconds=25)
@pytest.mark.parametrize("script,written", [
    ("one_case.py", ["set1_com/summary.json", "set1_com/index.html"]),
    ("small_sweep.py", ["set2_cond4/summary.json", "report/cases.md", "sweep.csv"]),
    ("sensitivity_walk.py", ["sensitivity.csv", "sensitivity.png"]),
    ("feedback_case.py", ["set1_com_feedback/summary.json", "set1_com_feedback/index.html"]),
    # sideways_3d.py, the 3D example, is run by test_solve_3d_e2e.py, which checks what it writes
])
def test_example_runs_and_writes_its_files(tmp_path, script, written):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), "--intervals", "6", "--out", str(out)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    for f in written:
        assert (out / f).is_file(), f
    summaries = sorted(out.rglob("summary.json"))
    assert summaries
    for f in summaries:  # every case the example solved, solved (its verdicts on 6 intervals are not the point)
        assert json.loads(f.read_text())["solver"]["success"], f
    for f in (f for f in written if f.endswith(".csv")):
        rows = list(csv.DictReader((out / f).open()))
        assert rows and all(any(v not in ("", None) for v in r.values()) for r in rows), f
    if script == "small_sweep.py":
        assert len(list(csv.DictReader((out / "sweep.csv").open()))) == 3  # its three cases
