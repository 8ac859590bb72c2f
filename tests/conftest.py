"""Shared fixtures: the shipped model, and the gait2392 .osim from ../shared (skipped when absent)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

#: The environment as the test run found it (before the pinning below), for subprocesses whose output
#: must match files generated outside the tests (the model importer's path fits depend on BLAS's threads).
_PINNED_HERE = os.environ.get("_COLLOC_BALANCE_TESTS_PINNED") == "1"  # by this file, in the controlling process
UNPINNED_ENV = {k: v for k, v in os.environ.items()
                if not (_PINNED_HERE and k in ("OMP_NUM_THREADS", "_COLLOC_BALANCE_TESTS_PINNED"))}
# Each xdist worker gets its share of the cores for OpenMP/BLAS (MUMPS), set before CasADi loads and
# inherited by the command-line subprocesses: two workers of two threads each on two cores spin-wait
# on each other (sweeps measured 502 s oversubscribed against 373 s with one thread per process).
# The controlling process imports this file too, before it knows how many workers it will start, and the
# workers inherit its environment: a value pinned here (marked so) is replaced in each worker, a value the
# user set is kept.
_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
if _PINNED_HERE or "OMP_NUM_THREADS" not in os.environ:
    os.environ["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // _workers))
    os.environ["_COLLOC_BALANCE_TESTS_PINNED"] = "1"
os.environ.setdefault("OMP_DYNAMIC", "FALSE")
# No per-case figures or animation (drawing is ~40 % of a small case's time) unless a test is marked
# ``@pytest.mark.figures``: those draw and check them. Inherited by the command-line subprocesses.
os.environ.setdefault("COLLOC_BALANCE_FIGURES", "none")

from colloc_balance.opensim.bridge import opensim_available


def pytest_collection_modifyitems(config, items):
    """The long tests first, longest first (``@pytest.mark.slow(seconds=N)``, N a rough figure on 2 cores):
    the parallel workers then end together instead of one of them starting a four-minute test last."""
    def expected_s(item) -> float:
        m = item.get_closest_marker("slow")
        return 0.0 if m is None else float(m.kwargs.get("seconds", 10.0))
    items.sort(key=lambda item: -expected_s(item))  # stable: the order of collection otherwise

@pytest.fixture(autouse=True)
def _figures_where_marked(request, monkeypatch):
    """``@pytest.mark.figures``: this test's case folders get their figures (the run's default is none)."""
    if request.node.get_closest_marker("figures") is not None:
        monkeypatch.setenv("COLLOC_BALANCE_FIGURES", "all")

#: Relative tolerance for a re-imported model file against the shipped one. The importer's own arithmetic is the
#: same on every machine (``model.least_squares``: no BLAS or LAPACK), so the re-import is byte for byte the
#: shipped file wherever OpenSim and the C library's trigonometric functions give the same numbers; a difference is
#: reported as a warning. What this tolerance still allows is those numbers differing in their last bits on another
#: machine, which may flip the last of the 12 written digits (at most 1e-11 relative), far below anything the model
#: checks resolve (their tolerances are 1e-6 and looser). A coefficient near zero needs an absolute floor: 1e-12
#: in the file's SI units, which moves a path length (a sum of ~30 such terms times powers of angles under 2 rad)
#: by < 1e-9 m.
REIMPORT_RTOL = 1e-11
REIMPORT_ATOL = 1e-12


def assert_same_model_file(new_text: str, shipped_text: str, rtol: float = REIMPORT_RTOL,
                           atol: float = REIMPORT_ATOL) -> None:
    """The two model files say the same: identical comments and keys, identical strings, numbers within
    ``rtol`` relative plus ``atol`` absolute (SI units of the file)."""
    import yaml

    comments = [[ln for ln in t.splitlines() if ln.lstrip().startswith("#")] for t in (new_text, shipped_text)]
    assert comments[0] == comments[1], "the header comments differ"

    def same(a, b, where: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
            for k in a:
                same(a[k], b[k], f"{where}.{k}")
        elif isinstance(a, list) and isinstance(b, list):
            assert len(a) == len(b), f"{where}: {len(a)} != {len(b)} entries"
            for i, (x, y) in enumerate(zip(a, b)):
                same(x, y, f"{where}[{i}]")
        elif isinstance(a, float) or isinstance(b, float):
            assert not isinstance(a, (bool, str)) and not isinstance(b, (bool, str)), f"{where}: {a!r} != {b!r}"
            assert abs(a - b) <= rtol * max(abs(a), abs(b)) + atol, f"{where}: {a!r} != {b!r}"
        else:
            assert a == b, f"{where}: {a!r} != {b!r}"

    same(yaml.safe_load(new_text), yaml.safe_load(shipped_text), "model")
    if new_text != shipped_text:
        import warnings

        from itertools import zip_longest

        lines = sum(a != b for a, b in zip_longest(new_text.splitlines(), shipped_text.splitlines()))
        warnings.warn(f"the re-imported model equals the shipped one within tolerance, not byte for byte ({lines} "
                      "lines differ): OpenSim's or the C library's numbers differ in their last bits on this machine")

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
