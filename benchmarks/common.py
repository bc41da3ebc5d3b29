"""Shared helpers of the benchmark suite: machine facts, statistics, agreement, isolation, solver reuse."""

from __future__ import annotations

import math
import multiprocessing as mp
import platform
import time
import traceback
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from springocp.solve.nlp import NlpProblem

#: Relative objective gap under which two formulations started from the same point "agree" (issue 6).
AGREEMENT_RTOL = 1e-6


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    import scipy

    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import os

    return {"platform": platform.platform(), "python": platform.python_version(), "machine": platform.machine(),
            "cpu": cpu, "cores": os.cpu_count(), "casadi": ca.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__}


def spread(values: list[float]) -> dict[str, float]:
    """Median, min, max and count of repeated measurements (NaN-free)."""
    vals = [float(v) for v in values if v is not None and np.isfinite(v)]
    if not vals:
        return {"median": math.nan, "min": math.nan, "max": math.nan, "n": 0}
    return {"median": float(np.median(vals)), "min": float(np.min(vals)), "max": float(np.max(vals)), "n": len(vals)}


def agreement(objective_a: float, objective_b: float, names: tuple[str, str],
              rtol: float = AGREEMENT_RTOL) -> dict[str, Any]:
    """Do two objectives agree to ``rtol`` relative? If not, which formulation found the lower one."""
    a, b = float(objective_a), float(objective_b)
    if not (np.isfinite(a) and np.isfinite(b)):
        return {"agree": False, "relative_gap": math.nan, "lower": None, "flag": "objective not finite"}
    gap = abs(a - b) / max(abs(a), abs(b), 1e-300)
    if gap <= rtol:
        return {"agree": True, "relative_gap": gap, "lower": None, "flag": ""}
    lower = names[0] if a < b else names[1]
    return {"agree": False, "relative_gap": gap, "lower": lower,
            "flag": f"DISAGREE (rel. gap {gap:.2e} > {rtol:g}): {lower} lower"}


def loglog_slope(sizes: list[float], values: list[float]) -> float:
    """Least-squares slope of log(value) against log(size); NaN with fewer than two usable points."""
    pts = [(s, v) for s, v in zip(sizes, values) if s and v and s > 0 and v > 0 and np.isfinite(v)]
    if len(pts) < 2:
        return math.nan
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def _child(conn, fn: Callable, args: tuple, kwargs: dict, quiet: bool) -> None:
    import os

    os.setpgrp()  # own process group: a timeout also ends what the child started (e.g. gcc for JIT)
    if quiet:  # solver plugins print from C; silence the child's own file descriptors
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
    try:
        conn.send({"ok": True, "value": fn(*args, **kwargs)})
    except BaseException as exc:  # noqa: BLE001 - reported, never raised
        text = str(exc).strip()
        conn.send({"ok": False, "error": f"{type(exc).__name__}: {text.splitlines()[-1] if text else ''}",
                   "traceback": traceback.format_exc(limit=4)})
    finally:
        conn.close()


def isolated(fn: Callable, *args: Any, timeout: float = 600.0, quiet: bool = False, **kwargs: Any) -> dict[str, Any]:
    """Run ``fn(*args, **kwargs)`` in a forked process with a wall-clock cap.

    Returns ``{"ok": True, "value": ...}`` or ``{"ok": False, "error": ...}`` — a crash (e.g. a solver
    plugin aborting the process), an exception or the timeout becomes a reported error, never a failure
    of the suite.
    """
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args, kwargs, quiet), daemon=True)
    t0 = time.perf_counter()
    proc.start()
    child.close()
    out: dict[str, Any] | None = None
    if parent.poll(timeout):
        try:
            out = parent.recv()
        except EOFError:
            out = None
    proc.join(max(1.0, timeout - (time.perf_counter() - t0)) if out is not None else 0.1)
    if proc.is_alive():
        import os
        import signal

        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the child's own group (its pid), nothing else
        except OSError:
            proc.kill()
        proc.join()
    if out is None:
        if time.perf_counter() - t0 >= timeout:
            return {"ok": False, "error": f"timeout after {timeout:.0f} s"}
        return {"ok": False, "error": f"process ended with exit code {proc.exitcode}"}
    return out


def nlp_sizes(solver: ca.Function, nlp: NlpProblem) -> dict[str, int]:
    """Variables, constraints and the non-zeros of the constraint Jacobian and Lagrangian Hessian."""
    sizes = {"variables": int(nlp.x.shape[0]), "constraints": int(nlp.g.shape[0])}
    for key, fname, idx in (("jacobian_nonzeros", "nlp_jac_g", 1), ("hessian_nonzeros", "nlp_hess_l", 0)):
        try:
            sizes[key] = int(solver.get_function(fname).sparsity_out(idx).nnz())
        except Exception:  # noqa: BLE001 - plugins without the function
            sizes[key] = -1
    return sizes


class ReusableSolver:
    """One ``casadi.nlpsol`` of an :class:`NlpProblem`, created once and called from many starts.

    ``springocp.solve.solve_nlp`` creates the solver on every call (right for one solve); the random
    starts of the benchmark re-solve one NLP many times, so the (expensive) derivative generation is
    timed once here.
    """

    def __init__(self, nlp: NlpProblem, options: dict, plugin: str = "ipopt"):
        self.nlp = nlp
        self.plugin = plugin
        t0 = time.perf_counter()
        self.solver = ca.nlpsol("nlp", plugin, {"x": nlp.x, "f": nlp.f, "g": nlp.g}, options)
        self.build_s = time.perf_counter() - t0
        self.sizes = nlp_sizes(self.solver, nlp)

    def solve(self, x0: np.ndarray | None = None) -> dict[str, Any]:
        nlp = self.nlp
        t0 = time.perf_counter()
        try:
            out = self.solver(x0=nlp.x0 if x0 is None else x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        except RuntimeError as exc:
            return {"status": f"error: {str(exc).splitlines()[-1]}", "success": False, "objective": math.nan,
                    "iterations": -1, "solve_s": time.perf_counter() - t0, "x": None}
        solve_s = time.perf_counter() - t0
        stats = self.solver.stats()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        x = np.asarray(out["x"]).ravel()
        g = np.asarray(out["g"]).ravel()
        viol = float(np.max(np.concatenate([[0.0], nlp.lbg - g, g - nlp.ubg, nlp.lbx - x, x - nlp.ubx])))
        return {"status": status, "success": success, "objective": float(out["f"]),
                "iterations": int(stats.get("iter_count", -1)), "solve_s": solve_s, "violation": viol, "x": x}


def per_iteration(solve_s: float, iterations: int) -> float:
    """Seconds per solver iteration (NaN without iterations)."""
    return solve_s / iterations if iterations and iterations > 0 else math.nan


def fmt(value: Any, digits: int = 3) -> str:
    """A compact table cell."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "–"
        if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
            return f"{value:.{digits}e}"
        return f"{value:.{digits}g}"
    return str(value)


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(fmt(c) for c in row) + " |")
    return "\n".join(lines) + "\n"
