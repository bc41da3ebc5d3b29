"""Warm starts from a saved result: every NLP a run solved, its point and multipliers, by structure.

A run may solve several NLPs (refinement rounds, spring-range refits, polishing). :func:`recording`
collects, for each distinct structure (the names and shapes of the variable and constraint blocks), the
last solution's x, λ_x and λ_g; :meth:`springocp.report.Result.write` saves them in ``warm_start.npz``.
:func:`warm_starting` makes every solve whose structure matches a saved one start from it (a primal-dual
IPOPT warm start, :data:`springocp.solve.nlp.WARM_START_IPOPT`): re-solving a saved result then ends in
about one iteration, whatever the workflow's own initial guess.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np


def structure_key(nlp) -> str:
    """A short hash of the names and shapes of ``nlp``'s variable and constraint blocks."""
    parts = [f"x:{b.name}:{b.shape}" for b in nlp.x_blocks.values()]
    parts += [f"g:{b.name}:{b.shape}" for b in nlp.g_blocks.values()]
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:16]


@dataclass
class SolveLog:
    """``structure key -> {"x", "lam_x", "lam_g"}`` of the solves seen (the last one per structure)."""

    entries: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def record(self, nlp, x: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray, success: bool = True) -> None:
        """Keep this solve for its structure (an unsuccessful one only where no successful one is kept)."""
        key = structure_key(nlp)
        if not success and key in self.entries:
            return
        self.entries[key] = {"x": np.asarray(x, float), "lam_x": np.asarray(lam_x, float),
                                            "lam_g": np.asarray(lam_g, float)}

    def lookup(self, nlp) -> dict[str, np.ndarray] | None:
        entry = self.entries.get(structure_key(nlp))
        if entry is None or entry["x"].size != nlp.x.shape[0] or entry["lam_g"].size != nlp.g.shape[0]:
            return None
        return entry

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Flat arrays for ``numpy.savez``: ``<key>/x``, ``<key>/lam_x``, ``<key>/lam_g``."""
        return {f"{key}/{name}": value for key, entry in self.entries.items() for name, value in entry.items()}

    @classmethod
    def from_arrays(cls, arrays) -> SolveLog:
        log = cls()
        for name in arrays:
            key, _, part = str(name).partition("/")
            log.entries.setdefault(key, {})[part] = np.asarray(arrays[name], float)
        log.entries = {k: e for k, e in log.entries.items() if {"x", "lam_x", "lam_g"} <= set(e)}
        return log


_RECORD: contextvars.ContextVar[SolveLog | None] = contextvars.ContextVar("springocp_solve_log", default=None)
_WARM: contextvars.ContextVar[SolveLog | None] = contextvars.ContextVar("springocp_warm_start", default=None)


@contextlib.contextmanager
def recording() -> Iterator[SolveLog]:
    """Record every solve in the enclosed code (:func:`springocp.solve.nlp.solve_nlp` calls :func:`note`)."""
    log = SolveLog()
    token = _RECORD.set(log)
    try:
        yield log
    finally:
        _RECORD.reset(token)


@contextlib.contextmanager
def warm_starting(log: SolveLog | None) -> Iterator[None]:
    """Start every enclosed solve whose structure ``log`` holds from its saved point and multipliers."""
    token = _WARM.set(log)
    try:
        yield
    finally:
        _WARM.reset(token)


def note(nlp, x: np.ndarray, lam_x: np.ndarray, lam_g: np.ndarray, success: bool) -> None:
    """Record a solve in the active :func:`recording` (if any)."""
    log = _RECORD.get()
    if log is not None:
        log.record(nlp, x, lam_x, lam_g, success)


def note_log(other: SolveLog | None) -> None:
    """Add every solve of ``other`` (e.g. recorded in a worker process) to the active :func:`recording`."""
    log = _RECORD.get()
    if log is not None and other is not None:
        log.entries.update(other.entries)


def saved_start(nlp) -> dict[str, np.ndarray] | None:
    """The saved solution for ``nlp``'s structure while :func:`warm_starting`, else ``None``."""
    log = _WARM.get()
    return None if log is None else log.lookup(nlp)
