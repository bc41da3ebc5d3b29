"""What keeps a sweep's output folder safe from a second sweep, from its own death and from its input.

- :func:`sweep_lock`: one sweep at a time per folder. ``sweep.lock`` is ``flock``-ed by the owner and
  records its PID, process start time (``/proc/<pid>/stat`` field 22 on Linux: a reused PID is not the
  owner) and host. A live owner is refused with a one-line error keyed ``--out`` (exit status 2; the
  sweep does not wait); the record of a dead owner is stale and taken over. Before it proceeds, the new
  owner waits (at most :data:`WORKERS_WAIT_S`) for ``sweep.workers.lock``, which every pool worker holds
  shared while it lives: worker processes of a killed sweep are gone before a resume solves anything.
- :func:`interrupt_on_signals`: SIGTERM and SIGHUP raise :class:`SweepSignal` (a ``KeyboardInterrupt``)
  in the main thread, so they stop a sweep exactly as Ctrl-C does: workers stopped, tables written; the
  command exits 128 + the signal's number (143, 129; 130 for SIGINT).
- :func:`inside` and :func:`make_dirs`: every folder a sweep writes is resolved and checked to lie in the
  output root, and created 0755 whatever the umask (files are 0644: ``springocp.report.write_atomic``).
- :func:`safe_name` / :func:`slug`: a sweep's name is a file name (it names ``out/<name>``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from springocp.problem import ProblemError
from springocp.report.result import (  # one definition of safe names, modes and the output root
    FILE_MODE,
    UNSAFE_CHAR,
    is_safe_name,
)
from springocp.report.result import inside as inside_root
from springocp.report.result import make_dirs as make_result_dirs

LOCK_FILE = "sweep.lock"
WORKERS_LOCK_FILE = "sweep.workers.lock"
#: how long a new owner waits for the worker processes of a killed sweep to die (they are killed with
#: their parent: PR_SET_PDEATHSIG, a parent-death watchdog; this only covers the kernel's delivery)
WORKERS_WAIT_S = 30.0
#: signals handled as Ctrl-C is (SIGINT stays Python's KeyboardInterrupt)
SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)


# ---------------------------------------------------------------------------------------------- names, paths
def safe_name(name: str, key: str = "name") -> str:
    """``name`` if it is a safe file name (``[A-Za-z0-9_.-]+``, not ``.`` or ``..``); else ProblemError ``key``."""
    if not is_safe_name(name):
        raise ProblemError(key, f"{name!r} is not a safe name: use letters, digits, '_', '.' and '-' only "
                                "(no path separators, not '.' or '..')")
    return name


def slug(text: str) -> str:
    """``text`` made a safe name (every other character becomes ``_``; ``sweep`` when nothing is left)."""
    out = UNSAFE_CHAR.sub("_", text).strip(".")
    return out or "sweep"


def inside(root: str | Path, path: str | Path) -> Path:
    """``path`` resolved, checked to lie in ``root`` (resolved; :func:`springocp.report.result.inside`);
    ProblemError keyed ``--out`` otherwise."""
    try:
        return inside_root(root, path)
    except ValueError as exc:
        raise ProblemError("--out", str(exc)) from None


def make_dirs(path: str | Path, root: str | Path | None = None) -> Path:
    """Create ``path`` and its missing parents with mode 0755 whatever the umask (an existing folder is left
    as it is; :func:`springocp.report.result.make_dirs`); with ``root``, ``path`` must lie in it
    (:func:`inside`)."""
    if root is not None:
        inside(root, path)
    return make_result_dirs(path)


# ---------------------------------------------------------------------------------------------- processes
def process_start(pid: int) -> int | None:
    """The start time of process ``pid`` (clock ticks since boot, ``/proc/<pid>/stat`` field 22), or None
    where there is no ``/proc`` or no such process."""
    try:
        text = Path(f"/proc/{int(pid)}/stat").read_text()
    except (OSError, ValueError):
        return None
    fields = text[text.rfind(")") + 2:].split()  # field 3 on: the name (field 2) may hold spaces and ')'
    try:
        return int(fields[22 - 3])
    except (IndexError, ValueError):
        return None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OSError, OverflowError):
        return False
    return True


def owner_alive(record: dict[str, Any]) -> bool:
    """Does the process a lock record names still run (same host, PID alive, same start time)? A record of
    another host counts as alive (its process cannot be checked from here)."""
    try:
        pid = int(record["pid"])
    except (KeyError, TypeError, ValueError):
        return False
    if record.get("host") not in (None, socket.gethostname()):
        return True
    if pid == os.getpid() or pid <= 0 or not _pid_alive(pid):
        return False
    started = record.get("start_time")
    return started is None or process_start(pid) in (None, started)


def owner_record() -> dict[str, Any]:
    """This process as a lock owner."""
    return {"pid": os.getpid(), "start_time": process_start(os.getpid()), "host": socket.gethostname(),
            "since": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


# ---------------------------------------------------------------------------------------------- the lock
def _open(path: Path) -> int:
    fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), FILE_MODE)
    with contextlib.suppress(OSError):
        os.fchmod(fd, FILE_MODE)
    return fd


def _read_record(fd: int) -> dict[str, Any]:
    os.lseek(fd, 0, os.SEEK_SET)
    try:
        data = json.loads(os.read(fd, 4096).decode() or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _refusal(out: Path, record: dict[str, Any]) -> ProblemError:
    who = f"pid {record.get('pid', '?')}" + (f" on {record['host']}" if record.get("host") else "")
    since = f", running since {record['since']}" if record.get("since") else ""
    remote = record.get("host") not in (None, socket.gethostname())
    advice = f"if it is gone, delete {out / LOCK_FILE}" if remote else "wait for it to finish or stop it"
    return ProblemError("--out", f"another sweep ({who}{since}) is writing to {out} (it holds {LOCK_FILE}); "
                                 f"{advice}, then re-run to resume")


def _wait_for_workers(out: Path, wait_s: float, fcntl) -> None:
    """Wait until no worker of an earlier sweep holds ``sweep.workers.lock`` (ProblemError after ``wait_s``)."""
    try:
        fd = _open(out / WORKERS_LOCK_FILE)
    except OSError as exc:
        raise ProblemError("--out", f"cannot open {out / WORKERS_LOCK_FILE} ({exc.strerror or exc})") from None
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                fcntl.flock(fd, fcntl.LOCK_UN)
                return
            except OSError:
                if time.monotonic() >= deadline:
                    raise ProblemError("--out", f"worker processes of an earlier sweep still write to {out} (they "
                                                f"hold {WORKERS_LOCK_FILE}); stop them, then re-run") from None
                time.sleep(0.05)
    finally:
        os.close(fd)


@contextlib.contextmanager
def sweep_lock(out: str | Path, wait_s: float = WORKERS_WAIT_S) -> Iterator[dict[str, Any]]:
    """Own ``out`` for one sweep (see the module docstring); yields the stale record taken over (``{}``:
    none). Raises :class:`ProblemError` keyed ``--out`` while another sweep owns it."""
    out = Path(out)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: the record alone
        fcntl = None
    try:
        fd = _open(out / LOCK_FILE)
    except OSError as exc:  # e.g. a symlink planted there (O_NOFOLLOW), a folder of that name
        raise ProblemError("--out", f"cannot open {out / LOCK_FILE} ({exc.strerror or exc})") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise _refusal(out, _read_record(fd)) from None
        previous = _read_record(fd)
        if previous and owner_alive(previous):
            raise _refusal(out, previous)
        if fcntl is not None:
            _wait_for_workers(out, wait_s, fcntl)
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(owner_record()) + "\n").encode())
        os.fsync(fd)
        try:
            yield previous
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the flock


def hold_workers_lock(path: str | Path | None, held: dict[str, int]) -> None:
    """In a pool worker: hold ``path`` (a ``sweep.workers.lock``) shared until the process exits, so a new
    owner of the folder waits for this process (``held``: path -> fd, the worker's locks)."""
    if not path or str(path) in held:
        return
    try:
        import fcntl

        fd = _open(Path(path))
    except (ImportError, OSError):
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:  # a new owner is waiting for the workers of a killed sweep: it will see this one next
        os.close(fd)
        return
    held[str(path)] = fd


# ---------------------------------------------------------------------------------------------- signals
class SweepSignal(KeyboardInterrupt):
    """SIGTERM or SIGHUP during a sweep, raised like Ctrl-C's KeyboardInterrupt; ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(f"sweep stopped by {signal.Signals(signum).name}")
        self.signum = signum


def signal_number(exc: BaseException) -> int:
    """The signal a KeyboardInterrupt stands for (SIGINT unless it is a :class:`SweepSignal`)."""
    return int(getattr(exc, "signum", signal.SIGINT))


@contextlib.contextmanager
def interrupt_on_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`SweepSignal` in the main thread while the block runs (once: a
    second signal while the tables are being written is ignored); the previous handlers come back after.
    Off the main thread (where handlers cannot be set) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        if fired:
            return
        fired.append(signum)
        raise SweepSignal(signum)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


# ---------------------------------------------------------------------------------------------- workers
def die_with_parent(parent_pid: int) -> None:
    """In a worker process: leave the parent's process group (a terminal's signals are for the parent, which
    stops its workers), ask Linux for SIGKILL when the parent dies (``PR_SET_PDEATHSIG``), exit at once if
    it already has, and watch the parent PID from a thread (any OS; every 0.2 s) as a second guard."""
    with contextlib.suppress(OSError, AttributeError):
        os.setpgid(0, 0)
    _pdeathsig()
    if os.getppid() != parent_pid:
        os._exit(0)

    def watch() -> None:
        while True:
            time.sleep(0.2)
            if os.getppid() != parent_pid:
                os._exit(0)

    threading.Thread(target=watch, name="springocp-parent-watch", daemon=True).start()


def _pdeathsig() -> None:
    """``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux (nothing elsewhere)."""
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass
