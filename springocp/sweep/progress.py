"""Progress of a sweep: a one-line bar on a terminal, plain lines elsewhere (CI logs, files)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Counts finished points; ``bar=None`` chooses a bar when ``stream`` is a terminal."""

    def __init__(self, total: int, skipped: int = 0, stream: TextIO | None = None, bar: bool | None = None,
                 quiet: bool = False):
        self.stream = stream if stream is not None else sys.stderr
        self.bar = self.stream.isatty() if bar is None else bar
        self.quiet = quiet
        self.total = total  # points to run in this invocation
        self.skipped = skipped
        self.done = 0
        self.failed = 0
        self.t0 = time.perf_counter()

    def eta(self) -> float:
        """Seconds left at the rate so far (inf before the first point)."""
        if self.done == 0:
            return math.inf
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        return (self.total - self.done) / rate

    def update(self, label: str, outcome: dict) -> None:
        """One point finished."""
        self.done += 1
        self.failed += not outcome.get("success", False)
        if self.quiet:
            return
        if self.bar:
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            text = (f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} done, "
                    f"{self.failed} failed, {self.skipped} skipped, ETA {_clock(self.eta())} ")
            self.stream.write(text)
            if self.done == self.total:
                self.stream.write("\n")
        else:
            objective = outcome.get("objective", math.nan)
            self.stream.write(f"sweep: {self.done}/{self.total} {label}: {outcome.get('status')} "
                              f"objective {objective:.6g} ({outcome.get('wall_s', 0.0):.2f} s)"
                              f"{'' if outcome.get('success') else ' FAILED'}\n")
        self.stream.flush()

    def line(self, text: str) -> None:
        """A message between updates (ends an unfinished bar line first)."""
        if self.quiet:
            return
        if self.bar and 0 < self.done < self.total:
            self.stream.write("\n")
        self.stream.write(text + "\n")
        self.stream.flush()
