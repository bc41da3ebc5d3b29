"""Untrusted text files read with a size bound and strict UTF-8 (problem, sweep and gait files)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["UnreadableText", "read_utf8"]


class UnreadableText(ValueError):
    """A file that cannot be read as bounded UTF-8 text; ``message`` says why in one line (the caller keys it)."""

    def __init__(self, message: str):
        self.message = message
        super().__init__(message)


def read_utf8(path: str | Path, max_bytes: int, encoding: str = "utf-8") -> str:
    """The text of ``path``: at most ``max_bytes`` bytes are read (a larger file is refused without reading
    it whole), and a byte that is not UTF-8 is refused with its value and line. ``encoding`` may be
    ``utf-8-sig`` (a leading byte-order mark dropped, as spreadsheet exports write it)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise UnreadableText("file not found") from None
    except IsADirectoryError:
        raise UnreadableText("is a folder, not a file") from None
    except OSError as exc:
        raise UnreadableText(f"cannot read ({exc.strerror or exc.__class__.__name__})") from None
    if len(raw) > max_bytes:
        raise UnreadableText(f"larger than {max_bytes / 1024**2:g} MiB")
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise UnreadableText(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at line {line})") from None
