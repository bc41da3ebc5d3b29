"""A point folder's seal: the SHA-256 of the files its result consists of, written last, atomically.

A point (or start, or continuation solve) folder is *finished* only when ``point.sha256.json`` exists and
every file it lists still has its content hash: ``result.json`` always, ``arrays.npz`` where the result
lists it, ``warm_start.npz`` where the write produced one. So a ``result.json`` edited by hand (an
objective changed to 12345), a deleted or truncated ``arrays.npz`` or a missing ``warm_start.npz`` (a
point that could no longer seed continuation) make the point unfinished, and a resume solves it again.
A folder written before seals existed has none: it is solved again too.

:func:`write_sealed` is how the sweep writes every such folder: the seal removed first, the result
written (``result.json`` last), then the seal. :func:`read_sealed` reads ``result.json`` from the very
bytes it hashed (no window between the check and the read).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
from pathlib import Path
from typing import Any

from springocp.report import RESULT_FILE, write_json_atomic
from springocp.report.result import ARRAYS_FILE, WARM_START_FILE

SEAL_FILE = "point.sha256.json"
_CHUNK = 1 << 20


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes (read in 1 MiB chunks)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def unseal(folder: str | Path) -> None:
    """Remove a folder's seal (before its files change: never a finished-looking mix)."""
    with contextlib.suppress(FileNotFoundError):
        (Path(folder) / SEAL_FILE).unlink()


def seal(folder: str | Path) -> dict[str, str]:
    """Write the folder's seal over ``result.json``, its arrays file and ``warm_start.npz`` (those present);
    returns the hashes. The result must have been written (``result.json`` exists)."""
    folder = Path(folder)
    raw = (folder / RESULT_FILE).read_bytes()
    files = {RESULT_FILE: hashlib.sha256(raw).hexdigest()}
    listed = _arrays_file(json.loads(raw))
    for name in (listed, WARM_START_FILE):
        if name and (folder / name).is_file():
            files[name] = file_sha256(folder / name)
    write_json_atomic(folder / SEAL_FILE, {"files": files})
    return files


def write_sealed(result: Any, folder: str | Path, figures: bool = False) -> Path:
    """``result.write(folder, figures)`` between removing and writing the folder's seal; returns
    ``result.json``'s path."""
    unseal(folder)
    path = result.write(folder, figures=figures)
    seal(folder)
    return path


def _arrays_file(data: Any) -> str | None:
    """The arrays file a ``result.json`` lists (a bare file name; anything else is not ours to read)."""
    listed = (data.get("arrays") or {}).get("file") if isinstance(data, dict) else None
    if not isinstance(listed, str) or Path(listed).name != listed:
        return None
    return listed


def read_sealed(folder: str | Path) -> dict[str, Any] | None:
    """The folder's ``result.json`` when its seal holds (every listed file present with its hash, the arrays
    file it lists among them), else None."""
    folder = Path(folder)
    try:
        files = json.loads((folder / SEAL_FILE).read_text()).get("files")
        raw = (folder / RESULT_FILE).read_bytes()
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(files, dict) or files.get(RESULT_FILE) != hashlib.sha256(raw).hexdigest():
        return None
    try:
        data = json.loads(raw)
    except ValueError:
        return None
    listed = _arrays_file(data)
    if (data.get("arrays") if isinstance(data, dict) else None) and listed not in files:
        return None
    for name, digest in files.items():
        if name == RESULT_FILE:
            continue  # hashed above, from the bytes parsed
        if name not in (RESULT_FILE, ARRAYS_FILE, WARM_START_FILE, listed) or not _matches(folder / name, digest):
            return None
    return data if isinstance(data, dict) else None


def _matches(path: Path, digest: Any) -> bool:
    try:
        return path.is_file() and file_sha256(path) == digest
    except OSError:
        return False
