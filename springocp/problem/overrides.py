"""``--set key.path=value`` overrides applied to the raw YAML mapping before validation."""

from __future__ import annotations

import re
from typing import Any

from springocp.problem.errors import ProblemError, format_path
from springocp.problem.yaml_reader import load_yaml_text

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_key_path(key: str) -> list[str | int]:
    """``springs[1].lambda`` -> ``['springs', 1, 'lambda']``."""
    parts: list[str | int] = []
    pos = 0
    for match in _TOKEN.finditer(key):
        gap = key[pos : match.start()].strip(".")
        if gap:
            raise ProblemError(f"--set {key}", "malformed key path")
        name, index = match.groups()
        parts.append(int(index) if index is not None else name)
        pos = match.end()
    if not parts or key[pos:].strip("."):
        raise ProblemError(f"--set {key}", "malformed key path")
    return parts


def apply_override(data: dict, assignment: str) -> None:
    """Apply one ``key.path=value`` (value parsed as YAML: numbers, lists, booleans) in place."""
    if "=" not in assignment:
        raise ProblemError(f"--set {assignment}", "expected key.path=value")
    key, text = assignment.split("=", 1)
    parts = parse_key_path(key.strip())
    value: Any = load_yaml_text(text, f"--set {key.strip()}") if text.strip() else ""
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        nxt = parts[depth + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or part >= len(node):
                raise ProblemError(format_path(parts[: depth + 1]), "index out of range")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise ProblemError(format_path(parts[: depth + 1]), "is not a mapping")
            if part not in node or node[part] is None:
                node[part] = [] if isinstance(nxt, int) else {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last > len(node):
            raise ProblemError(format_path(parts), "index out of range")
        if last == len(node):
            node.append(value)
        else:
            node[last] = value
    else:
        if not isinstance(node, dict):
            raise ProblemError(format_path(parts[:-1]), "is not a mapping")
        node[last] = value
