"""Every bad input of the corpus (tests/bad_inputs/corpus.yaml) ends in exit status 2 and one line
``error: ...`` naming the file and the key, with no traceback, in under 10 s (before any solve)."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from colloc_balance.cli import main

HERE = Path(__file__).resolve().parent / "bad_inputs"
CORPUS = yaml.safe_load((HERE / "corpus.yaml").read_text())["cases"]


def _argv(case: dict, out: Path) -> list[str]:
    f = str(HERE / case["file"])
    return [case["command"], f] + (["--out", str(out)] if case["command"] in ("solve", "sweep") else [])


@pytest.mark.parametrize("case", CORPUS, ids=[c["file"] for c in CORPUS])
def test_bad_input_gives_one_clear_error(case, tmp_path, capsys):
    t = time.perf_counter()
    code = main(_argv(case, tmp_path / "out"))
    elapsed = time.perf_counter() - t
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert case["file"] in err[0] and f"'{case['key']}'" in err[0], err[0]
    assert elapsed < 10.0
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing solved or written


def test_the_small_model_of_the_corpus_is_valid():
    """The model corruptions start from a valid file: each error is the corruption's own."""
    from colloc_balance.model.schema import load_model

    assert load_model(HERE / "valid_small_model.yaml").n_muscles == 1


@pytest.mark.parametrize("name", ["p_window_inf.yaml", "m_binary.yaml", "s_truncated.yaml"])
def test_bad_input_through_the_installed_command(name, tmp_path):
    """The same in a process of its own: no traceback reaches the user."""
    case = next(c for c in CORPUS if c["file"] == name)
    proc = subprocess.run([sys.executable, "-m", "colloc_balance.cli"] + _argv(case, tmp_path / "out"),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.strip().startswith("error: "), proc.stderr
