"""The one error type of the problem layer: a key path and a one-line message."""

from __future__ import annotations

import re

_PLAIN_KEY = re.compile(r"[A-Za-z0-9_\-]{1,80}")


class ProblemError(ValueError):
    """Invalid problem input, reported as ``key.path: message`` (CLI exit status 2)."""

    def __init__(self, path: str, message: str):
        # one line, whatever the input put into the message (a name with a newline, a cell of a file)
        self.path = " ".join(str(path).splitlines())
        self.message = " ".join(str(message).splitlines())
        path, message = self.path, self.message
        super().__init__(f"{path}: {message}" if path else message)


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
