"""What a problem will cost to build, estimated from the file alone, and checked against the machine.

``check`` prints the estimate; :func:`check_size` refuses a problem whose estimate exceeds
:func:`memory_budget` with a :class:`~springocp.problem.errors.ProblemError` keyed by the field to reduce,
before anything is built (a file is untrusted input: it must not be able to take the whole machine).

What dominates is known per transcription:

- Hermite time (Schmit & Okada 2013, eqs. 30–36): the time bases Φ^{(d)} of
  :meth:`springocp.transcription.hermite_trajectory.HermiteTimeGrid.basis` are dense
  (times × 2(N+1)) arrays, built at the quadrature points, at the output samples and, with
  ``continuous_limits``, at the re-sampling points of the limit refinement; the largest of them, held as
  numpy and as a CasADi DM at once, is the peak: 2 · 8 B · N·s · 2(N+1) with s the most points per
  interval of the three. 20,000 intervals would take ~24 GiB; the shipped files take below 2 MiB.
- Collocation: about (degree + 2) nodes per interval, each a few hundred bytes of expression graph per
  state; bounded by ``collocation.intervals ≤ 20000`` and measured far below the budget.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from springocp.problem.errors import ProblemError

__all__ = ["SizeEstimate", "check_size", "estimate_size", "memory_budget"]


@dataclass(frozen=True)
class SizeEstimate:
    """Peak bytes of the largest array the build makes, what it is, and the key that sets it."""

    bytes: int
    what: str
    key: str

    def describe(self) -> str:
        return f"{self.what}: about {_human(self.bytes)} (set by {self.key})"


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def memory_budget() -> int:
    """Half of the machine's physical memory (what one build may take, leaving room for the solver and a
    second worker); 8 GiB where the size cannot be read."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")) // 2
    except (ValueError, OSError, AttributeError):
        return 8 * 1024**3


def _hermite_estimate(trajectory, constraints, prefix: str) -> SizeEstimate:
    n = int(trajectory.intervals)
    per_interval = {f"{prefix}.quadrature_points": int(trajectory.quadrature_points),
                    f"{prefix}.samples_per_interval": int(trajectory.samples_per_interval)}
    refinement = getattr(constraints, "limit_refinement", None) if constraints is not None else None
    if refinement is not None and getattr(constraints, "continuous_limits", False):
        per_interval["constraints.limit_refinement.samples_per_interval"] = int(refinement.samples_per_interval)
    key, points = max(per_interval.items(), key=lambda item: item[1])
    peak = 2 * 8 * n * points * 2 * (n + 1)
    return SizeEstimate(peak, f"dense Hermite time basis ({n * points} times x {2 * (n + 1)} node parameters)",
                        f"{prefix}.intervals" if n > 200 else key)


def estimate_size(problem) -> SizeEstimate | None:
    """The dominant array of ``problem``'s build, or None where no array grows faster than linearly."""
    kind = getattr(problem, "kind", "")
    if kind == "multibody_trajectory":
        return _hermite_estimate(problem.trajectory, problem.constraints, "trajectory")
    if kind == "system" and problem.transcription.method == "hermite_time":
        return _hermite_estimate(problem.transcription.hermite_time, problem.constraints,
                                 "transcription.hermite_time")
    return None


def check_size(problem, budget: int | None = None) -> SizeEstimate | None:
    """Refuse ``problem`` when its estimate exceeds ``budget`` (default :func:`memory_budget`)."""
    estimate = estimate_size(problem)
    budget = memory_budget() if budget is None else budget
    if estimate is not None and estimate.bytes > budget:
        raise ProblemError(estimate.key, f"too large for this machine: {estimate.describe()}, over the budget "
                                         f"of {_human(budget)} (half the memory); reduce {estimate.key}")
    return estimate
