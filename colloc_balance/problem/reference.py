"""docs/reference/problem-file.md: every key of the shipped defaults with its default and meaning, read from the
commented default files themselves (``problems/base.yaml``, ``problems/3d/base.yaml``,
``problems/feedback/law.yaml``), so the reference cannot drift from them (``tests/test_docs_reference.py``).

A key's meaning is its inline comment and the comment lines that continue it; a comment block just above a key
introduces it; a commented-out key (``# refine_by: auto``) is an optional key, shown with its example value."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from colloc_balance.problem.shipped import shipped_root

#: (file, what it is) in the order the reference gives them
SOURCES = (("base.yaml", "every case on the sagittal model `extends` it"),
           ("3d/base.yaml", "the 3D model's cases extend it (over base.yaml)"),
           ("feedback/law.yaml", "the delayed-feedback cases extend it (over a case file)"))

_KEY = re.compile(r"^(?P<indent>\s*)(?P<hash>#\s*)?(?P<key>[A-Za-z_][\w]*):(?:\s+(?P<value>[^#]*?))?\s*"
                  r"(?:#\s?(?P<comment>.*))?$")


@dataclass
class Entry:
    path: str
    value: str
    optional: bool
    comment: list[str] = field(default_factory=list)


def _indent(m: re.Match) -> int:
    """A key's depth column: a commented-out key's counts from after its '# '."""
    col = m.start("key")
    return col - 2 if m.group("hash") else col


def entries(text: str) -> tuple[list[str], list[Entry]]:
    """(the file's opening comment, its keys in order with their dotted paths, raw default values and comments)."""
    out: list[Entry] = []
    header: list[str] = []
    stack: list[tuple[int, str]] = []
    pending: list[str] = []
    key_col, continuing = -1, False
    for raw in text.splitlines():
        line = raw.rstrip()
        if not line.strip():
            pending, continuing = [], False
            continue
        stripped = line.strip()
        hash_col = line.find("#")
        if stripped.startswith("#") and continuing and hash_col > key_col + 2:
            out[-1].comment.append(stripped.lstrip("#").strip())  # an inline comment continued below its key
            continue
        m = _KEY.match(line)
        if m and (not m.group("hash") or m.group("value") or _looks_like_section(line)):
            col = _indent(m)
            while stack and stack[-1][0] >= col:
                stack.pop()
            path = ".".join([k for _, k in stack] + [m.group("key")])
            stack.append((col, m.group("key")))
            if not out and pending:
                header, pending = pending, []
            comment = pending + ([m.group("comment").strip()] if m.group("comment") else [])
            out.append(Entry(path, (m.group("value") or "").strip(), bool(m.group("hash")), comment))
            pending, key_col, continuing = [], col, bool(m.group("comment"))
            continue
        if stripped.startswith("#"):
            pending.append(stripped.lstrip("#").strip())
            continuing = False
    return header, out


def _looks_like_section(line: str) -> bool:
    """A commented-out section header (``# model_overrides:``) rather than a sentence ending in a colon."""
    return bool(re.match(r"^\s*#\s*[A-Za-z_]\w*:\s*$", line))


def problem_file_reference() -> str:
    """The reference page (Markdown)."""
    out = ["# Problem-file reference", "",
           "Generated from the commented default files (`python -c \"from colloc_balance.problem.reference import "
           "problem_file_reference; print(problem_file_reference(), end='')\" > docs/reference/problem-file.md`). "
           "A problem file `extends` one of them and overrides keys; `--set KEY=VALUE` overrides a key for one run. "
           "Units follow the key names (cm, cm/s, g, s, deg; SI inside the code); the cost's weights are in its own "
           "units (formulation section 6). Keys marked *optional* are absent by default.", ""]
    for name, what in SOURCES:
        f = shipped_root() / "problems" / name
        header, keys = entries(f.read_text())
        out += [f"## problems/{name}", "", f"{what[0].upper()}{what[1:]}." + (" " + " ".join(header) if header else ""),
                "", "| key | default | meaning |", "|---|---|---|"]
        for e in keys:
            default = "*optional*" + (f" (e.g. `{e.value}`)" if e.value else "") if e.optional else \
                (f"`{e.value}`" if e.value else "")
            meaning = " ".join(e.comment).replace("|", "\\|")
            out.append(f"| `{e.path}` | {default} | {meaning} |")
        out.append("")
    return "\n".join(out)
