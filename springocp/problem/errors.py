"""The problem layer's error type (:class:`springocp.errors.ProblemError`, re-exported) and its key paths."""

from __future__ import annotations

import re

from springocp.errors import ProblemError

__all__ = ["ProblemError", "format_path"]

_PLAIN_KEY = re.compile(r"[A-Za-z0-9_\-]{1,80}")


def format_path(parts: list | tuple) -> str:
    """``('springs', 1, 'nodes')`` -> ``springs[1].nodes``."""
    out = ""
    for part in parts:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + _key_text(str(part))
    return out


def _key_text(key: str) -> str:
    """A key as printed in a path: as written when plain, else quoted with escapes (a key from an untrusted
    file may hold a newline or control characters, and the error must stay one line)."""
    return key if _PLAIN_KEY.fullmatch(key) else ascii(key[:80])
