"""Call the OpenSim worker in a subprocess and exchange arrays (JSON in, NPZ out).

OpenSim 4.6 from PyPI bundles its own libcasadi, so OpenSim and CasADi never share a process.
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


PACKAGE_PARENT = Path(__file__).resolve().parent.parent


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


def run_task(task: str, inputs: dict, timeout_s: float = 600.0, stream: bool = False) -> dict[str, np.ndarray]:
    """Run ``colloc_balance.osim_worker TASK`` and return its output arrays; ``stream``: let the
    worker print to this terminal (progress of long tasks) instead of capturing its output."""
    if not opensim_available():
        raise OpenSimUnavailable("this needs the optional 'opensim' package: pip install 'colloc_balance[opensim]'")
    with tempfile.TemporaryDirectory() as tmp:
        inp, out = Path(tmp) / "in.json", Path(tmp) / "out.npz"
        inp.write_text(json.dumps(_jsonable(inputs)))
        # run in the temporary folder: Moco and OpenSim write log and stop files into the working directory
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_PARENT)] + [p for p in [env.get("PYTHONPATH")] if p])
        proc = subprocess.run([sys.executable, "-m", "colloc_balance.osim_worker", task, str(inp), str(out)],
                              capture_output=not stream, text=True, timeout=timeout_s, cwd=tmp, env=env)
        if proc.returncode != 0 or not out.exists():
            tail = "(see the output above)" if stream else "\n".join(proc.stderr.strip().splitlines()[-15:])
            raise RuntimeError(f"OpenSim worker task '{task}' failed (exit {proc.returncode}):\n{tail}")
        with np.load(out) as data:
            return {k: data[k] for k in data.files}
