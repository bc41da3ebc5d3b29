"""The one error type of the problem layer: a key path and a one-line message."""

from __future__ import annotations


class ProblemError(ValueError):
    """Invalid problem input, reported as ``key.path: message`` (CLI exit status 2)."""

    def __init__(self, path: str, message: str):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)


def format_path(parts: list | tuple) -> str:
    """``('springs', 1, 'nodes')`` -> ``springs[1].nodes``."""
    out = ""
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out
