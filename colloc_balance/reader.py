"""Reading the YAML files the product takes (models, problems, sweeps, populations): one reader, one error format.

Every error a file earns names the file, the key (dotted, list entries as ``cases[2]``), what was found and what
was expected: ``FILE: key 'mesh.intervals': found 'fifty'; expected an integer``. ``FileKeyError`` is that error;
each kind of file has its own subclass (``ModelFileError``, ``ProblemFileError``) so that callers can tell them
apart. ``Reader`` checks typed values against that format; ``read_yaml_mapping`` reads a file's top level.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


def shown_value(found: Any, limit: int = 160, text_limit: int = 1000) -> str:
    """``found`` for an error message: a string (a path, a name) whole up to ``text_limit`` characters, another value
    up to ``limit``; past that cut in its middle, so the end (a file's name, a list's last items) still shows."""
    txt = repr(found)
    keep = text_limit if isinstance(found, str) else limit
    if len(txt) <= keep:
        return txt
    return f"{txt[:keep - 40]} ... {txt[-30:]}"


class FileKeyError(ValueError):
    """A key of a file is wrong: the message names the file, the key, what was found and what was expected."""

    def __init__(self, file: str | Path, key: str, found: Any, expected: str):
        self.file, self.key, self.found, self.expected = str(file), key, found, expected
        super().__init__(f"{file}: key '{key}': found {shown_value(found)}; expected {expected}")


def _full(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


class Reader:
    """Typed values of one file's mappings; every failure is an ``error`` (a ``FileKeyError`` subclass) naming the
    file and the key's full path (``path`` is the mapping's own, "" at the top level)."""

    def __init__(self, file: str | Path, error: type[FileKeyError] = FileKeyError):
        self.file, self.error = file, error

    def err(self, key: str, found: Any, expected: str) -> FileKeyError:
        return self.error(self.file, key, found, expected)

    def mapping(self, d: Any, key: str) -> dict:
        """``d`` itself, which must be a mapping (``key`` names it)."""
        if not isinstance(d, dict):
            raise self.err(key, d, "a mapping (key: value)")
        return d

    def section(self, d: dict, key: str) -> dict:
        """The mapping at ``d[key]`` ({} when absent)."""
        v = d.get(key, {})
        if not isinstance(v, dict):
            raise self.err(key, v, "a mapping")
        return v

    def get(self, d: dict, key: str, path: str, default: Any = ...) -> Any:
        """``d[key]``, or ``default`` when absent (no default: the key must be there)."""
        if key not in d:
            if default is ...:
                raise self.err(_full(path, key), "<missing>", "this key to be present")
            return default
        return d[key]

    def number(self, d: dict, key: str, path: str, *, default: Any = ..., lo: float = -math.inf,
               hi: float = math.inf, strict_lo: bool = False, integer: bool = False) -> float | int:
        """A finite number in [lo, hi] (``strict_lo``: > lo), an int when ``integer``. YAML 1.1 reads ``1.0e4`` (no
        exponent sign) as a string: such a string is read as its number."""
        if key not in d and default is not ...:
            return default
        v = self.get(d, key, path)
        if isinstance(v, str):
            try:
                v = float(v)
            except ValueError:
                pass
        full = _full(path, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(full, v, "an integer" if integer else "a finite number")
        if integer and int(v) != v:
            raise self.err(full, v, "an integer")
        if v < lo or v > hi or (strict_lo and v <= lo):
            raise self.err(full, v, f"a value {'>' if strict_lo else '>='} {lo}"
                           + (f" and <= {hi}" if hi < math.inf else ""))
        return int(v) if integer else float(v)

    def choice(self, d: dict, key: str, path: str, options, default: Any = ...) -> Any:
        """One of ``options``."""
        v = d.get(key, default)
        if v is ... or v not in options:
            raise self.err(_full(path, key), "<missing>" if v is ... else v, f"one of {list(options)}")
        return v

    def flag(self, d: dict, key: str, path: str, default: Any = ...) -> bool:
        """true or false."""
        v = self.get(d, key, path, default)
        if not isinstance(v, bool):
            raise self.err(_full(path, key), v, "true or false")
        return v

    def string(self, d: dict, key: str, path: str, default: Any = ...) -> str:
        """A non-empty string."""
        v = self.get(d, key, path, default)
        if not isinstance(v, str) or not v:
            raise self.err(_full(path, key), v, "a non-empty string")
        return v

    def vector(self, d: dict, key: str, path: str, n: int, default: Any = ...) -> tuple[float, ...]:
        """A list of ``n`` finite numbers."""
        v = self.get(d, key, path, default)
        full = _full(path, key)
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.err(full, v, f"a list of {n} numbers")
        return self.number_list(v, full)

    def number_list(self, v: Any, key: str) -> tuple[float, ...]:
        """``v`` itself, which must be a non-empty list of finite numbers (``key`` names it)."""
        if not isinstance(v, (list, tuple)) or len(v) == 0:
            raise self.err(key, v, "a non-empty list of numbers")
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise self.err(f"{key}[{i}]", x, "a finite number")
        return tuple(float(x) for x in v)

    def unknown(self, d: dict, path: str, allowed) -> None:
        """Refuse any key of ``d`` not in ``allowed``."""
        for k in d:
            if k not in allowed:
                raise self.err(_full(path, k), d[k], f"only the keys {sorted(allowed)} here")


#: PyYAML's safe loader on libyaml's parser where PyYAML was built with it (the same constructors and implicit
#: types, so the same values; ~8x faster on the 3D model file). A syntax error's first line is in libyaml's words.
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str):
    """``yaml.safe_load(text)``, on libyaml's parser when it is there."""
    return yaml.load(text, Loader=SAFE_LOADER)


def read_yaml_mapping(path: str | Path, what: str, error: type[FileKeyError] = FileKeyError,
                      format_id: str | None = None, empty_ok: bool = False) -> dict:
    """The top-level mapping of a YAML file (``what``: "a sweep YAML file", ...), with its ``format`` checked
    when ``format_id`` is given; every failure an ``error`` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise error(path, "<file>", "no such file", f"an existing {what}")
    try:
        doc = safe_load(path.read_text())
    except UnicodeDecodeError as exc:
        raise error(path, "<file>", "binary data", f"{what} (UTF-8 text)") from exc
    except yaml.YAMLError as exc:
        raise error(path, "<yaml>", str(exc).splitlines()[0], "valid YAML") from exc
    if doc is None and empty_ok:
        doc = {}
    if format_id is not None and (not isinstance(doc, dict) or doc.get("format") != format_id):
        raise error(path, "format", doc.get("format") if isinstance(doc, dict) else doc, f"'{format_id}'")
    if not isinstance(doc, dict):
        raise error(path, "<top level>", doc, "a mapping")
    return doc
