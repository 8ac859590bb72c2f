"""The models and problems that ship with colloc_balance, wherever it is installed: the checkout's top-level
``models/`` and ``problems/`` (an editable install), or their copy inside the installed package (a wheel, whose
build puts them under ``colloc_balance/_shipped``). A shipped problem, sweep or population file can be named
without a path: ``set1_com``, ``3d/set1_com``, ``feedback/table2``, ``table2``."""
from __future__ import annotations

from pathlib import Path

CHECKOUT = Path(__file__).resolve().parents[2]
PACKAGED = Path(__file__).resolve().parents[1] / "_shipped"


def shipped_root() -> Path:
    """The folder holding ``models/`` and ``problems/``: the checkout's when there is one, else the package's."""
    for root in (CHECKOUT, PACKAGED):
        if (root / "problems" / "base.yaml").is_file() and (root / "models").is_dir():
            return root
    raise FileNotFoundError("the shipped models and problems are missing from this installation of colloc_balance; "
                            "reinstall it (pip install colloc_balance, or pip install -e . in a checkout)")


def shipped_model(name: str = "gait2392_sagittal.yaml") -> Path:
    """A shipped model file by name."""
    return shipped_root() / "models" / name


def find_shipped(text: str) -> Path | None:
    """The shipped problem, sweep or population file that ``text`` names (``set1_com``, ``3d/set1_com.yaml``,
    ``table2``); None when there is none, or when ``text`` is a path to an existing file."""
    if Path(text).expanduser().exists() or Path(text).is_absolute():
        return None
    name = text if text.endswith((".yaml", ".yml")) else text + ".yaml"
    try:
        path = shipped_root() / "problems" / name
    except FileNotFoundError:
        return None
    return path if path.is_file() else None


def shipped_names() -> list[str]:
    """Every shipped problem, sweep and population file, as ``find_shipped`` accepts it (without .yaml)."""
    problems = shipped_root() / "problems"
    return sorted(str(p.relative_to(problems).with_suffix("")) for p in problems.rglob("*.yaml"))
