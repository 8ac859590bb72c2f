"""Call the OpenSim worker in a subprocess and exchange arrays (JSON in, NPZ out).

OpenSim 4.6 from PyPI bundles its own libcasadi, so OpenSim and CasADi never share a process.
"""
from __future__ import annotations

import collections
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np


PACKAGE_PARENT = Path(__file__).resolve().parents[2]  # the folder holding colloc_balance/


class OpenSimUnavailable(RuntimeError):
    """The optional ``opensim`` package is not installed."""


def opensim_available() -> bool:
    """True when ``import opensim`` would find the package (checked without importing it)."""
    return importlib.util.find_spec("opensim") is not None


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def _run_streaming(cmd: list[str], cwd: str, env: dict, timeout_s: float, keep: int = 400):
    """Run ``cmd`` echoing its output lines; returns (exit code, the last ``keep`` lines)."""
    tail: collections.deque[str] = collections.deque(maxlen=keep)
    proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    timer = threading.Timer(timeout_s, proc.kill)
    timer.start()
    try:
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            tail.append(line.rstrip("\n"))
        return proc.wait(), list(tail)
    finally:
        timer.cancel()


def run_task(task: str, inputs: dict, timeout_s: float = 600.0, stream: bool = False) -> dict[str, np.ndarray]:
    """Run ``colloc_balance.opensim.worker TASK`` and return its output arrays; ``stream``: echo the
    worker's output here as it comes (progress of long tasks) and return its last lines as the
    extra output ``log_tail``."""
    if not opensim_available():
        raise OpenSimUnavailable("this needs the optional 'opensim' package: pip install 'colloc_balance[opensim]'")
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = Path(tmp) / "in.json", Path(tmp) / "out.npz"
        inp.write_text(json.dumps(_jsonable(inputs)))
        # run in the temporary folder: Moco and OpenSim write log and stop files into the working directory
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_PARENT)] + [p for p in [env.get("PYTHONPATH")] if p])
        cmd = [sys.executable, "-m", "colloc_balance.opensim.worker", task, str(inp), str(out)]
        if stream:
            code, lines = _run_streaming(cmd, tmp, env, timeout_s)
            tail = "\n".join(lines[-15:])
        else:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, cwd=tmp, env=env)
            code, lines, tail = proc.returncode, [], "\n".join(proc.stderr.strip().splitlines()[-15:])
        if code != 0 or not out.exists():
            raise RuntimeError(f"OpenSim worker task '{task}' failed (exit {code}):\n{tail}")
        with np.load(out) as data:
            result = {k: data[k] for k in data.files}
        if stream:
            result["log_tail"] = np.array(lines)
        return result
