"""Problem documents: merging them (``extends``), and dotted keys (``weights.k_theta``, ``bounds.activation.1``): how the command line, sensitivity walks and
populations name one key of a problem document, and how they read and set it."""
from __future__ import annotations

from typing import Any

import yaml


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"weights.k_theta=10"`` -> ("weights.k_theta", 10): a dotted key and a YAML value."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"{text!r}: expected KEY=VALUE with a dotted key, e.g. effort_scale=81000 or "
                         "model_overrides.strength_scale=0.7")
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise ValueError(f"{text!r}: the value is not valid YAML ({str(exc).splitlines()[0]})") from exc


def get_dotted(doc: dict, key: str) -> Any:
    """The value at ``key`` (dotted, a number indexes a list) in ``doc``, or None when absent."""
    node: Any = doc
    for part in key.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def set_dotted(doc: dict, key: str, value: Any) -> dict:
    """A copy of ``doc`` with ``key`` (dotted; a number indexes a list, e.g. ``bounds.activation.1``)
    set to ``value``; missing mappings are created (the validation then names unknown keys)."""
    import copy

    out = copy.deepcopy(doc)
    parts = key.split(".")
    node: Any = out
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[:i]) or "<top level>"
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ValueError(f"key '{key}': '{where}' is a list of {len(node)}; index it with 0..{len(node) - 1}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ValueError(f"key '{key}': '{where}' holds {node!r}, not a mapping or a list")
    return out


def merge_documents(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``, mapping by mapping (``extends``); a mapping of another ``type`` (say, a trace
    perturbation over a ramp) replaces the base's."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and v.get("type", out[k].get("type")) == \
                out[k].get("type"):  # a mapping of another type (e.g. a trace perturbation) replaces the base
            out[k] = merge_documents(out[k], v)
        else:
            out[k] = v
    return out
