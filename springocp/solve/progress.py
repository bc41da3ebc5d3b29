"""A one-line progress report of an IPOPT solve: iteration, objective, constraint violation.

CasADi calls an ``iteration_callback`` (a :class:`casadi.Callback` with ``nlpsol``'s outputs as inputs)
after every IPOPT iteration; :class:`IterationProgress` turns it into a ``tqdm`` status line on standard
error. It is attached only while :func:`enabled` (the CLI switches it on when standard error is a
terminal and ``--quiet`` is not given), so tests, sweeps and records solve exactly as without it.
"""

from __future__ import annotations

import contextlib
import contextvars
import sys
from collections.abc import Iterator

import casadi as ca
import numpy as np

_ENABLED: contextvars.ContextVar[bool] = contextvars.ContextVar("springocp_progress", default=False)


def enabled() -> bool:
    """Whether solves report their progress (see :func:`reporting`)."""
    return _ENABLED.get()


@contextlib.contextmanager
def reporting(on: bool | None = None) -> Iterator[bool]:
    """Switch progress lines on (``None``: when standard error is a terminal) for the enclosed solves."""
    value = sys.stderr.isatty() if on is None else bool(on)
    token = _ENABLED.set(value)
    try:
        yield value
    finally:
        _ENABLED.reset(token)


def bar(total: int | None, desc: str, unit: str = "it"):
    """A ``tqdm`` line on standard error, disabled unless :func:`enabled` (one implementation for solves
    and multi-starts)."""
    from tqdm import tqdm

    # on a terminal tqdm redraws at most every 0.1 s; elsewhere (forced on) every update is written
    interval = 0.1 if sys.stderr.isatty() else 0.0
    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=not enabled(), file=sys.stderr,
                dynamic_ncols=True, mininterval=interval, miniters=1)


class IterationProgress(ca.Callback):
    """``iteration_callback`` for ``nlpsol``: after each iteration, the objective and the largest violation
    max(lbg − g, g − ubg, 0) on a ``tqdm`` line (:func:`bar`). The constraint bounds are given at
    construction since CasADi passes the callback the iterate only."""

    def __init__(self, nx: int, lbg: np.ndarray, ubg: np.ndarray, max_iter: int | None, desc: str = "IPOPT"):
        ca.Callback.__init__(self)
        self.nx, self.ng = int(nx), int(np.size(lbg))
        self.lbg, self.ubg = np.asarray(lbg, float), np.asarray(ubg, float)
        self.line = bar(max_iter, desc)
        self.construct("springocp_progress", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng}.get(name, 0)
        return ca.Sparsity.dense(size, 1) if size else ca.Sparsity(0, 0)

    def eval(self, arg):
        f = float(arg[1])
        g = np.asarray(arg[2]).ravel()
        violation = float(np.max(np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0), initial=0.0))
        self.line.set_postfix_str(f"objective {f:.6g}  violation {violation:.1e}", refresh=False)
        self.line.update(1)
        return [0]

    def close(self) -> None:
        self.line.close()
