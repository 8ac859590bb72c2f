"""What a problem is, as one canonical dictionary, and its configuration hash.

The canonical dictionary is derived from the typed ``Problem`` alone, so it cannot get out of step with it: every
field enters, except those that never change the answer (``UNHASHED``, ``UNHASHED_SOLVER``). Referenced files
enter by their content (the model, a trace's samples, a standing law), so the same files at another path give the
same hash. A finished case folder records the hash it was solved under; a sweep skips a case whose folder carries
one of the problem's ``known_hashes``.

Hashes of version 1 were taken of the problem file's own text (its keys as written, defaults absent) rather than
of the typed problem. ``legacy_hashes`` still computes them (with referenced files by content), from the document a problem was read from, so that
folders written then are recognised; ``Problem.known_hashes`` offers them only while the problem is still the one
that document describes.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

#: The version of the canonical dictionary; it enters every hash.
HASH_VERSION = 2
#: Problem fields left out of the canonical dictionary: where the problem was read from (the content enters
#: instead), the raw documents the typed fields were read from, where a family starts (a start, not what is
#: solved) and the version-1 document kept for ``legacy_hashes``.
UNHASHED = frozenset({"file", "model_file", "perturbation_spec", "overrides", "family_start", "legacy"})
#: Solver options that change the speed or the log and never the answer: compiled per-point functions perform the
#: same operations in the same order (the same iterates to the last bit), and Ipopt's print level only its output.
UNHASHED_SOLVER = frozenset({"compile", "print_level"})
#: Fields that name a file by its path, by class: they enter by the file's content instead.
PATH_FIELDS = {"Trace": ("source",), "Control": ("standing_law",)}


def file_digest(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes."""
    return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()


def plain(value):
    """``value`` as JSON-ready data: dataclasses as mappings of their fields, arrays by shape and digest, path fields
    (``PATH_FIELDS``) by their file's digest. Anything else raises TypeError, so a new field of a new type cannot
    slip out of the hash unnoticed."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        paths = PATH_FIELDS.get(type(value).__name__, ())
        return {f.name: (_path_content(getattr(value, f.name)) if f.name in paths else plain(getattr(value, f.name)))
                for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value, dtype=float)
        return {"shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} {value!r}: no canonical form (add one to identity.plain)")


def _path_content(path):
    if path is None or path == "":
        return None
    return file_digest(path) if Path(path).is_file() else str(path)


def canonical(problem, model_text: str | None = None) -> dict:
    """The problem as a JSON-ready mapping: every field but ``UNHASHED`` and ``UNHASHED_SOLVER``, a family's
    profiles by name, motion and start offset, the model by the SHA-256 of its text, and ``hash_version``."""
    out = {f.name: plain(getattr(problem, f.name)) for f in dataclasses.fields(problem)
           if f.name not in UNHASHED | {"family"}}
    out["solver"] = {k: v for k, v in out["solver"].items() if k not in UNHASHED_SOLVER}
    out["family"] = [[name, plain(motion), plain(offset)] for name, motion, _spec, offset in problem.family]
    text = model_text if model_text is not None else Path(problem.model_file).read_text()
    out["model_sha256"] = hashlib.sha256(text.encode()).hexdigest()
    out["hash_version"] = HASH_VERSION
    return out


def digest(mapping: dict) -> str:
    """The 16-hex-digit hash of a JSON-ready mapping."""
    return hashlib.sha256(json.dumps(mapping, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_hash(problem, model_text: str | None = None) -> str:
    """The configuration hash: ``digest`` of the ``canonical`` dictionary."""
    return digest(canonical(problem, model_text))


# --- version 1, kept to recognise folders written before version 2 ----------------------------------------------

#: Version 1 left out the keys that only change the speed, and where a family starts.
_V1_UNHASHED = frozenset({"solver.compile", "family_start"})
#: The files that entered version 1 by their content (the model entered as ``model_sha256``).
_V1_FILE_KEYS = frozenset({"control.standing_law", "perturbation.file"})


def legacy_document(doc: dict, model_file: str, perturbation: dict, weights: dict, effort_measure: str,
                    excitation_weight: float, effort_scale: float, model_overrides: dict, symmetry: str) -> dict:
    """The mapping version 1 hashed: the problem file's keys as written, the model and a trace by name (with the
    trace's digest), the resolved weights and effort, and the symmetry only when the half model is solved."""
    out = {k: v for k, v in doc.items() if k not in ("description",)}
    out["model"] = Path(model_file).name
    if isinstance(out.get("perturbation"), dict) and "file" in out["perturbation"]:
        out["perturbation"] = dict(out["perturbation"])
        out["perturbation"]["file_sha256"] = hashlib.sha256(Path(perturbation["file"]).read_bytes()).hexdigest()
        out["perturbation"]["file"] = Path(perturbation["file"]).name
    if out.get("end_constraints", 0) is None:
        del out["end_constraints"]
    out["weights"] = weights
    out["effort"] = {"measure": effort_measure}
    if excitation_weight > 0:
        out["effort"]["excitation_weight"] = excitation_weight
    out["effort_scale"] = effort_scale
    if model_overrides:
        out["model_overrides"] = model_overrides
    out.pop("symmetry", None)
    if symmetry == "sagittal":
        out["symmetry"] = symmetry
    return out


def legacy_hashes(doc: dict, model_text: str) -> list[str]:
    """The version-1 hash of a ``legacy_document``, with referenced files by their content. (Before that, version 1
    took them by their absolute path; such a hash cannot tell a changed file at the same path from the file it
    was solved with, so it is not offered: those folders are solved again.)"""
    def by_content(key, value):
        if key in _V1_FILE_KEYS and isinstance(value, str) and Path(value).is_file():
            return file_digest(value)
        return value

    resolved = {k: ({kk: by_content(f"{k}.{kk}", vv) for kk, vv in v.items() if f"{k}.{kk}" not in _V1_UNHASHED}
                    if isinstance(v, dict) else v) for k, v in doc.items() if k not in _V1_UNHASHED}
    return [digest({"problem": resolved, "model_sha256": hashlib.sha256(model_text.encode()).hexdigest()})]
