"""Shared fixtures: the shipped model, and the gait2392 .osim from ../shared (skipped when absent)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

#: The environment as the test run found it (before the pinning below), for subprocesses whose output
#: must match files generated outside the tests (the model importer's path fits depend on BLAS's threads).
UNPINNED_ENV = dict(os.environ)
# Each xdist worker gets its share of the cores for OpenMP/BLAS (MUMPS), set before CasADi loads and
# inherited by the command-line subprocesses: two workers of two threads each on two cores spin-wait
# on each other (sweeps measured 502 s oversubscribed against 373 s with one thread per process).
_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // _workers)))
os.environ.setdefault("OMP_DYNAMIC", "FALSE")

from colloc_balance.opensim.bridge import opensim_available

ROOT = Path(__file__).resolve().parent.parent
SHIPPED_MODEL = ROOT / "models" / "gait2392_sagittal.yaml"
SHARED_OSIM = ROOT.parent / "shared" / "data" / "osim" / "gait2392_thelen2003muscle.osim"


@pytest.fixture(scope="session")
def model():
    from colloc_balance.model.schema import load_model

    return load_model(SHIPPED_MODEL)


@pytest.fixture(scope="session")
def dyn(model):
    from colloc_balance.dynamics.system import build_dynamics

    return build_dynamics(model)


@pytest.fixture(scope="session")
def requires_opensim():
    if not opensim_available():
        pytest.skip("the optional 'opensim' package is not installed (pip install 'colloc_balance[test]')")


@pytest.fixture(scope="session")
def gait2392_osim(requires_opensim) -> Path:
    """The one place tests find ../shared: skipped, saying why, in a clone without it."""
    if not SHARED_OSIM.is_file():
        pytest.skip(f"{SHARED_OSIM} is absent (only developer machines and CI have ../shared)")
    return SHARED_OSIM


def assert_page_resolves(page) -> str:
    """Every link and image of a generated ``index.html`` points to an existing file (the static half of
    the browser test, for the pages it does not open); returns the page's text."""
    import re
    from pathlib import Path
    from urllib.parse import unquote

    page = Path(page)
    text = page.read_text()
    targets = re.findall(r'(?:href|src)="([^"]+)"', text)
    assert targets, f"{page}: no link or image"
    missing = [t for t in targets if not (page.parent / unquote(t)).exists()]
    assert not missing, f"{page}: links to missing files {missing}"
    return text
