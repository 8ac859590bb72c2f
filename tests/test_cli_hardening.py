"""The CLI as a user runs it: relative paths from any directory, output folders checked before any
solve, a full disk or Ctrl-C that keep every finished case, runs that reproduce bit for bit."""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
INTERVALS = "10"  # 0.15 s intervals: set1_trunk solves in ~3 s; the commands are under test, not the answers
FIXED_MESH = {"mesh.convergence.enabled": False}  # one mesh: mesh convergence has its own tests (test_refinement.py)


def _cli(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "colloc_balance.cli"] + args, cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


def _mini_sweep(folder: Path, *names: str) -> Path:
    """A sweep file in ``folder`` naming shipped problems by paths relative to itself."""
    rel = os.path.relpath(PROBLEMS, folder)
    lines = [f"  - {{problem: {rel}/{n}.yaml}}" for n in names]
    f = folder / "mini.yaml"
    f.write_text("format: colloc_balance.sweep/1\ncases:\n" + "\n".join(lines) + "\n")
    return f


@pytest.mark.slow(seconds=50)
def test_every_command_works_from_another_directory_with_relative_paths(tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    rel = lambda p: os.path.relpath(p, work)  # noqa: E731
    model = rel(ROOT / "models" / "gait2392_sagittal.yaml")
    r = _cli(["stand", model], work)
    assert r.returncode == 0, r.stderr
    r = _cli(["solve", rel(PROBLEMS / "set1_trunk.yaml"), "--out", "out", "--intervals", INTERVALS,
              "--print-level", "0", "--set", "mesh.convergence.enabled=false"], work)
    assert r.returncode in (0, 1), r.stderr  # 1: a verdict rejected the coarse optimum; it still ran
    assert (work / "out" / "set1_trunk" / "summary.json").is_file()
    assert "iter    objective" not in r.stdout  # --print-level 0
    r = _cli(["continue", rel(PROBLEMS / "set1_trunk.yaml"), "--param", "k_x", "--values", "0,10",
              "--out", "path", "--intervals", INTERVALS, "--set", "mesh.convergence.enabled=false",
              "--print-level", "5"], work)
    assert r.returncode in (0, 1), r.stderr
    assert (work / "path" / "set1_trunk_k_x_10").is_dir()
    assert "iter    objective" in r.stdout  # Ipopt's own lines, asked for
    (work / "sweeps").mkdir()
    _mini_sweep(work / "sweeps", "set1_trunk")
    r = _cli(["sweep", "sweeps/mini.yaml", "--out", "swept", "--intervals", INTERVALS, "--set", "mesh.convergence.enabled=false"], work)
    assert r.returncode in (0, 1), r.stderr
    assert (work / "swept" / "sweep.csv").is_file()
    assert "iter    objective" not in r.stdout  # a batch shows its progress lines alone by default
    r = _cli(["report", "swept"], work)
    assert r.returncode == 0, r.stderr
    assert (work / "swept" / "report" / "cases.md").is_file()


@pytest.mark.opensim
def test_opensim_commands_from_another_directory(tmp_path, gait2392_osim):
    work = tmp_path / "elsewhere"
    work.mkdir()
    osim = os.path.relpath(gait2392_osim, work)
    r = _cli(["check-model", os.path.relpath(ROOT / "models" / "gait2392_sagittal.yaml", work), "--osim", osim,
              "--samples", "5"], work)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    assert not (gait2392_osim.parent / "opensim.log").exists() or \
        (gait2392_osim.parent / "opensim.log").stat().st_mtime < time.time() - 60  # OpenSim's log is off


def test_unwritable_output_fails_before_solving(tmp_path):
    t = time.perf_counter()
    r = _cli(["solve", str(PROBLEMS / "set1_com.yaml"), "--out", "/proc/forbidden"], tmp_path)
    assert r.returncode == 2 and time.perf_counter() - t < 20
    assert r.stderr.strip().startswith("error: /proc/forbidden") and "--out" in r.stderr
    assert "Ipopt" not in r.stdout


def test_too_little_space_fails_before_solving(tmp_path, monkeypatch):
    from collections import namedtuple

    from colloc_balance.output import folders as output_folder
    from colloc_balance.studies.case import run_case

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(output_folder.shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(output_folder.OutputFolderError, match="MB free"):
        run_case(PROBLEMS / "set1_com.yaml", tmp_path / "out")


@pytest.mark.slow(seconds=40)
def test_full_disk_stops_the_sweep_and_keeps_finished_cases(tmp_path, monkeypatch):
    """The second case's write meets a full disk: the sweep stops with an error naming the folder
    and the first case stays, resumable."""
    from colloc_balance.output import results
    from colloc_balance.studies import sweep

    real = results.write_case
    calls = []

    def write_case(out_dir, sol, *a, **k):
        calls.append(sol.problem.case)
        if sol.problem.case == "set2_cond7":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(out_dir, sol, *a, **k)

    monkeypatch.setattr(results, "write_case", write_case)  # worker processes fork from here and inherit it
    f = _mini_sweep(tmp_path, "set1_trunk", "set2_cond7")
    out = tmp_path / "out"
    with pytest.raises(sweep.OutputFolderError, match="No space left.*resume"):
        sweep.run_sweep(f, out, intervals=int(INTERVALS), log=lambda *_: None, overrides=FIXED_MESH)
    assert (out / "set1_trunk" / "summary.json").is_file() and not (out / "set2_cond7").exists()
    assert not list(out.glob(".set2_cond7.*"))
    monkeypatch.setattr(results, "write_case", real)
    logs = []
    sweep.run_sweep(f, out, intervals=int(INTERVALS), log=logs.append, overrides=FIXED_MESH)
    assert any("resuming: 1 case" in line for line in logs)
    assert (out / "set2_cond7" / "summary.json").is_file()


@pytest.mark.slow(seconds=30)
def test_a_crashed_case_fails_the_sweep_and_a_summary_of_another_configuration_is_not_counted(tmp_path, monkeypatch,
                                                                                               capsys):
    """A case that raises is reported (its error file, the exit status 1) and is not shown by a summary another
    configuration left in its folder; once it finishes, the error file goes."""
    from colloc_balance.cli import main
    from colloc_balance.output import results

    real = results.write_case

    def write_case(out_dir, sol, *a, **k):
        if sol.problem.case == "set2_cond7":
            raise RuntimeError("a bug in the writer")
        return real(out_dir, sol, *a, **k)

    monkeypatch.setattr(results, "write_case", write_case)  # worker processes fork from here and inherit it
    f = _mini_sweep(tmp_path, "set1_trunk", "set2_cond7")
    out = tmp_path / "out"
    (out / "set2_cond7").mkdir(parents=True)
    stale = {"case": "set2_cond7", "config_hash": "another configuration", "solver": {"success": True}}
    (out / "set2_cond7" / "summary.json").write_text(json.dumps(stale))
    args = ["sweep", str(f), "--out", str(out), "--intervals", INTERVALS, "--set", "mesh.convergence.enabled=false"]
    assert main(args) == 1
    assert "1/2 cases solved" in capsys.readouterr().out
    assert "a bug in the writer" in (out / "set2_cond7.error.txt").read_text()
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 2 and ",set1_trunk," in rows[1]  # the header and the one finished case
    assert json.loads((out / "set2_cond7" / "summary.json").read_text()) == stale  # not ours to delete
    monkeypatch.setattr(results, "write_case", real)
    assert main(args) == 0
    assert not (out / "set2_cond7.error.txt").exists() and len((out / "sweep.csv").read_text().splitlines()) == 3


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    """The CLI in a child whose SIGINT has its default disposition: a test run started in the
    background of a non-interactive shell inherits SIGINT ignored, and Python keeps an ignored SIGINT
    (no KeyboardInterrupt), which is right for the product but not what these tests exercise."""
    return subprocess.Popen([sys.executable, "-m", "colloc_balance.cli"] + args, cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def test_ctrl_c_stops_solve_within_seconds(tmp_path):
    proc = _start(["solve", str(PROBLEMS / "set1_com.yaml"), "--out", "out", "--print-level", "5"], tmp_path)
    for line in proc.stdout:  # wait until Ipopt iterates
        if line.strip().startswith("5 "):
            break
    t = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.perf_counter() - t < 10.0
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err, err
    assert not (tmp_path / "out" / "set1_com").exists()  # an interrupted solve is not a finished case


@pytest.mark.slow(seconds=35)
def test_ctrl_c_stops_a_sweep_and_its_workers_and_the_rerun_resumes(tmp_path):
    # two cases on 16 intervals: the second (set1_com, ~8 s of Ipopt) is still being solved 1 s after the first
    # is written, and the rerun has one case left to solve
    f = _mini_sweep(tmp_path, "set1_trunk", "set1_com")
    proc = _start(["sweep", str(f), "--out", "out", "--intervals", "16", "--workers", "1", "--set", "mesh.convergence.enabled=false"], tmp_path)
    deadline = time.time() + 300
    while time.time() < deadline and not (tmp_path / "out" / "set1_trunk" / "summary.json").is_file():
        time.sleep(0.2)
    time.sleep(1.0)  # the second case is being solved
    t = time.perf_counter()
    proc.send_signal(signal.SIGINT)  # to the main process only: it must stop its workers itself
    _, err = proc.communicate(timeout=60)
    assert time.perf_counter() - t < 10.0
    assert proc.returncode == 130 and "1/2 cases finished and kept" in err and "Traceback" not in err, err
    time.sleep(1.0)
    ps = subprocess.run(["pgrep", "-f", f"sweep {f}"], capture_output=True, text=True)
    assert ps.stdout.strip() == "", "worker processes outlived the sweep"
    done = json.loads((tmp_path / "out" / "set1_trunk" / "summary.json").read_text())
    r = _cli(["sweep", str(f), "--out", "out", "--intervals", "16", "--set", "mesh.convergence.enabled=false"], tmp_path)
    assert "resuming: 1 case(s)" in r.stdout, r.stdout[-2000:]
    assert json.loads((tmp_path / "out" / "set1_trunk" / "summary.json").read_text()) == done  # not re-solved


@pytest.mark.slow(seconds=25)
def test_two_runs_give_the_same_answer(tmp_path):
    """Same iterations, objective to 1e-12 and summary apart from times (threads pinned by the CLI)."""
    summaries = []
    for k in range(2):
        r = _cli(["solve", str(PROBLEMS / "set1_trunk.yaml"), "--out", f"run{k}", "--intervals", INTERVALS,
                  "--print-level", "0", "--set", "mesh.convergence.enabled=false"], tmp_path)
        assert r.returncode in (0, 1), r.stderr
        summaries.append(json.loads((tmp_path / f"run{k}" / "set1_trunk" / "summary.json").read_text()))
    a, b = summaries
    assert a["solver"]["iterations"] == b["solver"]["iterations"]
    assert abs(a["solver"]["objective"] - b["solver"]["objective"]) <= 1e-12 * abs(a["solver"]["objective"])

    def strip(s):
        s = json.loads(json.dumps(s))
        s["solver"].pop("wall_time_s"), s.pop("check_wall_time_s"), s.pop("problem_file")
        for att in s["attempts"]:
            att.pop("wall_time_s")
        return s
    assert strip(a) == strip(b)


def _children(pid: int) -> list[int]:
    r = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(x) for x in r.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (dead, not yet reaped by its new parent) counts as gone
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow(seconds=40)
def test_sigkilled_sweep_takes_its_workers_with_it_and_the_rerun_resumes(tmp_path):
    """SIGKILL (as the OOM killer sends) gives the main process no chance to stop its workers: they must
    notice and end by themselves within a few seconds, and the same command then resumes."""
    f = _mini_sweep(tmp_path, "set1_trunk", "set1_com", "set2_cond7")
    args = ["sweep", str(f), "--out", "out", "--intervals", INTERVALS, "--workers", "2", "--set",
            "mesh.convergence.enabled=false"]
    proc = _start(args, tmp_path)
    deadline = time.time() + 120
    workers: list[int] = []
    while time.time() < deadline and len(workers) < 2:
        time.sleep(0.2)
        workers = _children(proc.pid)
    assert len(workers) >= 2, "the sweep never started its workers"
    time.sleep(2.0)  # both are solving
    proc.kill()
    proc.wait(timeout=10)
    t = time.perf_counter()
    while time.perf_counter() - t < 10 and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), f"workers {workers} outlived their killed sweep"
    assert time.perf_counter() - t < 5.0
    r = _cli(args, tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    for case in ("set1_trunk", "set1_com", "set2_cond7"):
        assert (tmp_path / "out" / case / "summary.json").is_file()


@pytest.mark.parametrize("flag, value", [("--workers", "0"), ("--workers", "-1"), ("--workers", "two"),
                                         ("--intervals", "2"), ("--multistart", "-1")])
def test_numbers_on_the_command_line_are_validated(flag, value, capsys):
    from colloc_balance.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["sweep", str(PROBLEMS / "table2.yaml"), flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert flag in err and "expected an integer >=" in err


@pytest.mark.parametrize("argv, expected", [
    (["robustness", "results/set1_com", "--variation", "-0.2"], "a fraction between 0 and 1"),
    (["robustness", "results/set1_com", "--variation", "1.5"], "a fraction between 0 and 1"),
    (["check-model", "m.yaml", "--osim", "m.osim", "--samples", "0"], "an integer >= 1"),
    (["import-osim", "m.osim", "--out", "m.yaml", "--toe-length-m", "-0.05"], "a length in m between 0 and 0.5"),
    (["import-osim", "m.osim", "--out", "m.yaml", "--lean-deg", "45"], "an angle in deg between -30 and 30"),
])
def test_other_numbers_are_validated_before_any_work(argv, expected, capsys):
    from colloc_balance.cli import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and expected in capsys.readouterr().err


def test_a_negative_cost_weight_is_refused_before_solving(tmp_path):
    r = _cli(["continue", str(PROBLEMS / "set2_cond1.yaml"), "--param", "k_theta", "--values", "10,-5"], tmp_path)
    assert r.returncode == 2 and "a cost weight is >= 0" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "results").exists()


def test_version_and_examples_in_help(capsys):
    from colloc_balance import __version__
    from colloc_balance.cli import main

    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"colloc-balance {__version__}"
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "Versteeg et al. 2016" in out and "colloc-balance sweep problems/table2.yaml" in out


@pytest.mark.slow(seconds=45)
def test_stabilise_writes_a_standing_law_the_problem_then_reads(tmp_path, capsys):
    """``stabilise`` on a feedback problem that names the very file it writes (one short round on 3 nodes: the
    command's path, not the search's result, which the search tests check): the file holds the gains and the
    context, and the problem then builds with it. An open-loop problem and an --out that is no .npz are errors."""
    import numpy as np

    from colloc_balance.cli import main
    from colloc_balance.problem.problem_file import load_problem
    from colloc_balance.transcription.ocp import build_ocp

    law = tmp_path / "law.npz"
    prob = tmp_path / "p.yaml"
    prob.write_text(f"extends: {PROBLEMS / 'set1_trunk.yaml'}\ncontrol: {{mode: delayed_feedback, "
                    f"signals: [com_velocity, joint_angles], standing_law: {law}, start: standing_law, "
                    f"gain_signals: [com_velocity]}}\nexcitation: {{parameterisation: mesh}}\n")  # gain_signals needs the standing law the search leaves out
    code = main(["stabilise", str(prob), "--out", str(law), "--rounds", "1", "--nodes", "3"])
    out = capsys.readouterr().out
    assert code in (0, 1) and law.is_file() and "rightmost root" in out and "wrote" in out
    with np.load(law) as d:
        assert d["gains"].shape == (46, 4) and list(d["signals"])[0] == "com_velocity"
        assert str(d["context_standing_min_activation"]) == "None"
    ocp = build_ocp(load_problem(prob).with_intervals(4))
    assert ocp.feedback.k_standing.shape == (46, 4) and ocp.layout.n_gains == 46 * 2
    assert main(["stabilise", str(PROBLEMS / "set1_trunk.yaml"), "--out", str(tmp_path / "x.npz")]) == 2
    assert "control.mode" in capsys.readouterr().err
    assert main(["stabilise", str(prob), "--out", str(tmp_path / "x.txt")]) == 2
    # --from goes on from the law just written: its first line is that law's root, and here the round lowers it
    code = main(["stabilise", str(prob), "--out", str(tmp_path / "more.npz"), "--rounds", "1", "--nodes", "3",
                 "--from", str(law)])
    out = capsys.readouterr().out
    first = float(out.split("going on from a law whose rightmost root is ")[1].split()[0])
    with np.load(tmp_path / "more.npz") as d:
        assert code in (0, 1) and d["gains"].shape == (46, 4)
    import re

    assert float(re.search(r"round  1/1: rightmost root ([-+.0-9]+)", out).group(1)) <= first + 1e-9
    # a law of other signals is refused, naming the file
    other = tmp_path / "other.npz"
    np.savez(other, gains=np.zeros((46, 2)), signals=np.array(["com_velocity", "trunk_angle"]))
    assert main(["stabilise", str(prob), "--out", str(tmp_path / "y.npz"), "--from", str(other)]) == 2
    assert "--from" in capsys.readouterr().err


@pytest.mark.slow(seconds=25)
def test_solve_starts_from_a_finished_case_and_refuses_one_of_another_nlp(tmp_path, capsys):
    """``solve --start-from CASE_DIR``: the same problem restarted from its own optimum needs at most 3 Ipopt
    iterations (from the default guess it needs 47) and reaches the same objective; a case of another mesh (loop
    off) or of another NLP is refused with exit 2, saying what differs; so are two folders for one case."""
    from colloc_balance.cli import main

    prob = str(PROBLEMS / "set1_trunk.yaml")
    base = ["--intervals", INTERVALS, "--print-level", "0", "--set", "mesh.convergence.enabled=false"]
    assert main(["solve", prob, "--out", str(tmp_path / "a"), *base]) in (0, 1)
    first = json.loads((tmp_path / "a" / "set1_trunk" / "summary.json").read_text())
    assert first["solver"]["iterations"] > 10
    case = str(tmp_path / "a" / "set1_trunk")
    assert main(["solve", prob, "--out", str(tmp_path / "b"), "--start-from", case, *base]) in (0, 1)
    again = json.loads((tmp_path / "b" / "set1_trunk" / "summary.json").read_text())
    assert again["solver"]["iterations"] <= 3 and again["attempts"][0]["start"] == "warm from the given solution"
    assert again["solver"]["objective"] == pytest.approx(first["solver"]["objective"], rel=1e-8)
    capsys.readouterr()
    assert main(["solve", prob, "--out", str(tmp_path / "c"), "--start-from", case, "--intervals", "12",
                 "--print-level", "0", "--set", "mesh.convergence.enabled=false"]) == 2
    assert "10 intervals" in capsys.readouterr().err
    feedback = str(PROBLEMS / "feedback" / "set1_trunk.yaml")
    assert main(["solve", feedback, "--out", str(tmp_path / "d"), "--start-from", case, *base]) == 2
    assert "another model, control or options" in capsys.readouterr().err
    assert main(["solve", prob, "--out", str(tmp_path / "e"), "--start-from", case, "--start-from", case, *base]) == 2
    assert "a single case starts from one folder" in capsys.readouterr().err


def test_a_file_without_format_says_it_is_not_a_problem_on_its_own(capsys):
    """The shared feedback law (extended by every feedback case, no ``format`` of its own) given to ``solve``: the
    error names the file and the key and says to solve a file that extends it."""
    from colloc_balance.cli import main

    assert main(["solve", str(ROOT / "problems" / "feedback" / "law.yaml")]) == 2
    err = capsys.readouterr().err
    assert "law.yaml: key 'format'" in err and "not a problem on its own" in err and "extends" in err


def test_stdout_is_line_buffered_so_a_log_file_follows_the_solve(monkeypatch):
    import io

    from colloc_balance import cli

    stream = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")
    monkeypatch.setattr(cli.sys, "stdout", stream)
    assert not stream.line_buffering
    cli.follow_in_a_log_file()
    assert stream.line_buffering
    monkeypatch.setattr(cli.sys, "stdout", io.StringIO())  # no reconfigure (a capture): left alone
    cli.follow_in_a_log_file()


def test_a_ctrl_c_the_command_cannot_act_on_ends_the_process_after_the_grace(tmp_path):
    """The main thread stuck in a call that never returns to Python (here: SIGINT blocked for it, a Python-level
    handler that does nothing, standing for one that never gets to run, and a long sleep, as inside one long
    compiled call): the watcher sees the Ctrl-C through the wake-up pipe and ends the process with 130 once the
    grace has passed, saying it was interrupted. (With the default handler the test raced: a SIGINT that came
    while the main thread was still finishing its 'ready' line raised KeyboardInterrupt there.)"""
    script = tmp_path / "stuck.py"
    script.write_text(
        "import argparse, signal, time\n"
        "from colloc_balance import cli\n"
        "cli.stop_outright_after_interrupt(argparse.Namespace(command='solve'), grace_s=1.0)\n"
        "signal.signal(signal.SIGINT, lambda *_: None)\n"
        "signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})\n"
        "print('ready', flush=True)\n"
        "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stdout.readline().strip() == "ready"
    t = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err, err
    assert 1.0 <= time.perf_counter() - t < 20.0
