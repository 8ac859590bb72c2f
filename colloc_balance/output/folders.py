"""Output folders: checked before any solve (creatable, writable, enough free space), and cleared
of the temporary folders a killed run left behind. Case folders themselves are written
atomically by ``results.write_case`` (a temporary sibling renamed into place)."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

#: Size of one case folder (bytes) = fixed + per collocation point; measured 1.07 MB at 101 points
#: and 0.60 MB at 41 (summary, CSV, .sto/.mot, PNG, solution.npz), rounded up.
CASE_BYTES_FIXED, CASE_BYTES_PER_POINT = 400_000, 10_000


class OutputFolderError(RuntimeError):
    """An output folder cannot be created, written, or has too little free space."""


def check_output_folder(out_dir: str | Path, n_cases: int = 1, n_points: int = 101) -> Path:
    """The absolute output folder, created, after checking that it is writable and holds ``n_cases``
    case folders of ``n_points`` collocation points twice over (a folder is written next to the
    one it replaces). Raises ``OutputFolderError`` naming the folder and the fix."""
    out = Path(out_dir).expanduser().resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write_check.") as fh:
            fh.write(b"x")
            fh.flush()
    except OSError as exc:
        raise OutputFolderError(f"{out}: cannot write the output folder ({exc.strerror or exc}); "
                                "give another --out") from exc
    need = 2 * n_cases * (CASE_BYTES_FIXED + CASE_BYTES_PER_POINT * n_points)
    free = shutil.disk_usage(out).free
    if free < need:
        raise OutputFolderError(f"{out}: {free / 1e6:.1f} MB free, {need / 1e6:.1f} MB needed for {n_cases} case "
                                "folder(s); free some space or give another --out")
    return out


def remove_partial_folders(out: Path) -> list[str]:
    """Remove the temporary folders (``.<case>.*``) of case writes that a killed run left behind."""
    removed = []
    for d in Path(out).glob(".*.*"):
        if d.is_dir():
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d.name)
    return removed
