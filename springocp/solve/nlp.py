"""An NLP as named variable and constraint blocks, and one function that solves it.

``NlpBuilder`` is a thin alternative to ``casadi.Opti`` that keeps what the toolkit needs: names for
every block (to unpack solutions and constraint multipliers, e.g. costates from collocation defects),
the sizes IPOPT sees, and the choice of SX or MX graphs.

Build once, solve many (:class:`SolverCache`, :func:`reusing_solvers`): inside ``reusing_solvers`` a
solve looks its compiled ``nlpsol`` up by the NLP's *graph key* (SHA-256 of the serialized CasADi
Function (x, p) -> (f, g) and of the solver options) and builds it only on a miss. Two NLPs with one
key are the same function of (x, p), so re-solving the compiled solver with the new start, bounds
(lbx, ubx, lbg, ubg) and parameter values ``p_value`` is the solve a fresh build would do; a key that
moves only bounds or the start (a velocity limit that is a control bound) therefore never rebuilds, and
``NlpProblem.p`` (CasADi symbols whose values ``p_value`` are set per solve) keeps a parameter that
enters f or g out of the graph's constants. SX graphs with plain options are keyed by serialization (an MX
graph with structured derivative Functions costs more to serialize than to build, :func:`_cacheable`); a
builder that can name its graph before building it sets ``NlpProblem.structure`` instead and keeps the built
graph with :func:`built_once` (the switching-time NLP, MX), so a re-solve skips the graph too.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import os
import re
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from springocp.errors import ProblemError
from springocp.settings import LINEAR_SOLVERS, SOLVER_DEFAULTS

# IPOPT return statuses that count as a solved problem.
_SUCCESS = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


class SolverFailure(RuntimeError):
    """The solver could not be set up (bad option, missing plugin); not an unsuccessful solve."""


@dataclass
class _Block:
    name: str
    start: int
    shape: tuple[int, int]

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


@dataclass
class NlpProblem:
    """min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx, with named blocks of x and g."""

    x: Any
    f: Any
    g: Any
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    x_blocks: dict[str, _Block]
    g_blocks: dict[str, _Block]
    #: CasADi parameters of f and g (a column, or None) and their values for this solve
    p: Any = None
    p_value: np.ndarray | None = None
    #: a key of the graph (x, p) -> (f, g) computed by its builder before building it (e.g.
    #: :func:`springocp.transcription.switching_times.structure_key`); when set, :func:`graph_key` uses it
    #: instead of serializing the graph (so an MX graph is keyed too)
    structure: str = ""

    def unpack(self, vector: np.ndarray, blocks: str = "x") -> dict[str, np.ndarray]:
        """Split a primal (``blocks='x'``) or constraint-multiplier (``'g'``) vector into named arrays."""
        table = self.x_blocks if blocks == "x" else self.g_blocks
        vector = np.asarray(vector, dtype=float).ravel()
        return {
            name: vector[b.start : b.start + b.size].reshape(b.shape, order="F").squeeze()
            if b.shape[1] == 1
            else vector[b.start : b.start + b.size].reshape(b.shape, order="F")
            for name, b in table.items()
        }

    def pack(self, values: dict[str, Any], base: np.ndarray | None = None) -> np.ndarray:
        """Inverse of :meth:`unpack` for x: a full vector from named arrays (missing blocks from ``base``)."""
        out = np.array(self.x0 if base is None else base, dtype=float).copy()
        for name, value in values.items():
            b = self.x_blocks[name]
            out[b.start : b.start + b.size] = _as_block(value, b.shape)
        return out


def _as_block(value, shape: tuple[int, int]) -> np.ndarray:
    """A scalar, a same-size vector or a ``shape`` array as a column-major flat block."""
    arr = np.asarray(value, float)
    if arr.size == shape[0] * shape[1] and arr.shape != shape:
        arr = arr.reshape(shape, order="F")
    return np.broadcast_to(arr, shape).ravel(order="F")


def stage_bounds(bound, rows: int, n: int) -> np.ndarray:
    """A constraint's (rows,) bound repeated for ``n`` stages, stage-major: the bounds of a block whose
    rows are one function mapped over n nodes, intervals or check points (``Function.map`` order)."""
    return np.tile(np.reshape(np.asarray(bound, float), (rows, 1)), n).ravel("F")


def relative_violation(g: np.ndarray, lb, ub) -> np.ndarray:
    """max(lb − g, g − ub) per column of ``g`` (rows × n), each row relative to max(|its finite bounds|, 1):
    how far sampled values of a path constraint leave their bounds (negative inside)."""
    lb, ub = np.asarray(lb, float).ravel(), np.asarray(ub, float).ravel()
    scale = np.maximum(np.maximum(np.abs(np.where(np.isfinite(lb), lb, 0)), np.abs(np.where(np.isfinite(ub), ub, 0))),
                       1.0)
    return (np.maximum(lb[:, None] - g, g - ub[:, None]) / scale[:, None]).max(axis=0)


class NlpBuilder:
    """Collect named variable blocks, constraint blocks and an objective into an :class:`NlpProblem`."""

    def __init__(self, graph: str = "SX"):
        if graph not in ("SX", "MX"):
            raise ValueError("graph must be 'SX' or 'MX'")
        self.sym = ca.SX if graph == "SX" else ca.MX
        self._x: list = []
        self._lbx: list = []
        self._ubx: list = []
        self._x0: list = []
        self._g: list = []
        self._lbg: list = []
        self._ubg: list = []
        self._x_blocks: dict[str, _Block] = {}
        self._g_blocks: dict[str, _Block] = {}
        self._nx = 0
        self._ng = 0
        self._p: list = []
        self._p_value: list = []
        self.objective: Any = 0

    def parameter(self, name: str, value, rows: int = 1):
        """A column of ``rows`` CasADi parameters (``NlpProblem.p``), ``value`` for the first solve: a
        re-solve of the same graph with other values (``NlpProblem.p_value``) needs no new solver."""
        par = self.sym.sym(name, rows)
        self._p.append(par)
        self._p_value.append(_as_block(value, (rows, 1)))
        return par

    def variable(self, name: str, rows: int, cols: int = 1, lb=-np.inf, ub=np.inf, init=0.0):
        """A ``rows x cols`` block of decision variables (column-major in x)."""
        if name in self._x_blocks:
            raise ValueError(f"duplicate variable block {name!r}")
        var = self.sym.sym(name, rows, cols)
        shape = (rows, cols)
        self._x.append(ca.vec(var))
        for store, value in ((self._lbx, lb), (self._ubx, ub), (self._x0, init)):
            store.append(_as_block(value, shape))
        self._x_blocks[name] = _Block(name, self._nx, shape)
        self._nx += rows * cols
        return var

    def constraint(self, name: str, expr, lb=0.0, ub=0.0) -> None:
        """``lb <= expr <= ub`` elementwise (equality by default). Blocks with one name are appended."""
        expr = ca.vec(expr)
        n = expr.shape[0]
        if n == 0:
            return
        if name in self._g_blocks:
            raise ValueError(f"duplicate constraint block {name!r}")
        self._g.append(expr)
        self._lbg.append(_as_block(lb, (n, 1)))
        self._ubg.append(_as_block(ub, (n, 1)))
        self._g_blocks[name] = _Block(name, self._ng, (n, 1))
        self._ng += n

    def build(self) -> NlpProblem:
        cat = ca.vertcat
        return NlpProblem(
            x=cat(*self._x),
            f=self.objective,
            g=cat(*self._g) if self._g else self.sym(0, 1),
            lbx=np.concatenate(self._lbx) if self._lbx else np.zeros(0),
            ubx=np.concatenate(self._ubx) if self._ubx else np.zeros(0),
            lbg=np.concatenate(self._lbg) if self._lbg else np.zeros(0),
            ubg=np.concatenate(self._ubg) if self._ubg else np.zeros(0),
            x0=np.concatenate(self._x0) if self._x0 else np.zeros(0),
            x_blocks=dict(self._x_blocks),
            g_blocks=dict(self._g_blocks),
            p=cat(*self._p) if self._p else None,
            p_value=np.concatenate(self._p_value) if self._p else None,
        )


@dataclass
class NlpSolution:
    """What one solve returned, with everything ``result.json`` reports about it."""

    status: str
    success: bool
    objective: float
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    g: np.ndarray
    iterations: int
    build_time_s: float
    solve_time_s: float
    sizes: dict[str, int]
    values: dict[str, np.ndarray] = field(default_factory=dict)
    multipliers: dict[str, np.ndarray] = field(default_factory=dict)
    bound_multipliers: dict[str, np.ndarray] = field(default_factory=dict)
    message: str = ""
    #: the graph key of the solve when a :class:`SolverCache` was active ("" otherwise), and whether its
    #: compiled solver was reused (``build_time_s`` is then the time of the look-up)
    graph_key: str = ""
    solver_reused: bool = False


@dataclass
class SolverCache:
    """Compiled ``nlpsol`` Functions by graph key (module docstring), the ``size`` most recently used.

    ``builds`` and ``reuses`` count the solves that built a solver and those that re-solved one; ``log``
    lists ``(graph_key, reused)`` of every solve, in order (a caller reads its own slice)."""

    size: int = 8
    solvers: OrderedDict = field(default_factory=OrderedDict)
    #: graphs built by :func:`built_once`, by their builder's structural key (the same LRU size)
    graphs: OrderedDict = field(default_factory=OrderedDict)
    graph_builds: int = 0
    graph_reuses: int = 0
    builds: int = 0
    reuses: int = 0
    log: list[tuple[str, bool]] = field(default_factory=list)

    def get(self, key: str):
        solver = self.solvers.get(key)
        if solver is not None:
            self.solvers.move_to_end(key)
        return solver

    def clear(self) -> None:
        """Forget every solver and the counts."""
        self.solvers.clear()
        self.graphs.clear()
        self.log.clear()
        self.builds = self.reuses = self.graph_builds = self.graph_reuses = 0

    def put(self, key: str, solver) -> None:
        self.solvers[key] = solver
        self.solvers.move_to_end(key)
        while len(self.solvers) > self.size:
            self.solvers.popitem(last=False)


_CACHE: contextvars.ContextVar[SolverCache | None] = contextvars.ContextVar("springocp_solver_cache", default=None)
_PROCESS_CACHE = threading.local()  # .cache: one SolverCache per thread (a Dask worker may run several)


def process_solver_cache() -> SolverCache:
    """This process's (and thread's) :class:`SolverCache`: a sweep worker keeps its solvers from point to
    point; threads of one process never share a solver or a log."""
    cache = getattr(_PROCESS_CACHE, "cache", None)
    if cache is None:
        cache = _PROCESS_CACHE.cache = SolverCache()
    return cache


@contextlib.contextmanager
def reusing_solvers(cache: SolverCache | None = None) -> Iterator[SolverCache | None]:
    """Re-solve compiled solvers of ``cache`` (default :func:`process_solver_cache`) for every solve in the
    enclosed code whose graph key it holds; ``reusing_solvers(False)`` switches reuse off."""
    active = None if cache is False else (cache if cache is not None else process_solver_cache())
    token = _CACHE.set(active)
    try:
        yield active
    finally:
        _CACHE.reset(token)


def reusing() -> bool:
    """Whether solves here re-solve compiled solvers (inside :func:`reusing_solvers` with a cache)."""
    return _CACHE.get() is not None


def built_once(key: str, build: Callable[[], Any]) -> Any:
    """Inside :func:`reusing_solvers`: what ``build()`` returned for ``key`` before (the active cache's
    ``graphs``, LRU), else ``build()`` stored under ``key``; outside it (or ``key`` empty), ``build()``.
    For graphs whose builder can key them before building (a key must name everything the graph holds)."""
    cache = _CACHE.get()
    if cache is None or not key:
        return build()
    if key in cache.graphs:
        cache.graphs.move_to_end(key)
        cache.graph_reuses += 1
        return cache.graphs[key]
    value = cache.graphs[key] = build()
    cache.graph_builds += 1
    while len(cache.graphs) > cache.size:
        cache.graphs.popitem(last=False)
    return value


def graph_key(nlp: NlpProblem, plugin: str, plugin_options: dict) -> str:
    """SHA-256 of the serialized Function (x, p) -> (f, g), the plugin and its options: equal keys, equal
    solvers (the serialization is CasADi's complete description of the algorithm). ``""`` (not cached)
    unless the graph is SX and the options are plain values (see :func:`_cacheable`)."""
    if nlp.structure and not any(isinstance(v, ca.Function) for v in plugin_options.values()):
        digest = hashlib.sha256(nlp.structure.encode())
        digest.update(f"|{plugin}|".encode())
        digest.update(json.dumps(plugin_options, sort_keys=True, default=repr).encode())
        return digest.hexdigest()
    if not _cacheable(nlp, plugin_options):
        return ""
    inputs = [nlp.x] if nlp.p is None else [nlp.x, nlp.p]
    try:
        function = ca.Function("nlp_graph", inputs, [nlp.f, nlp.g])
        digest = hashlib.sha256(function.serialize().encode())
        digest.update(f"|{plugin}|".encode())
        digest.update(json.dumps(plugin_options, sort_keys=True, default=repr).encode())
    except (RuntimeError, TypeError, ValueError):
        return ""
    return digest.hexdigest()


def _cacheable(nlp: NlpProblem, plugin_options: dict) -> bool:
    """Worth a graph key: an SX graph, options without CasADi Functions or callbacks. Measured: a 16-interval
    collocation NLP (SX) keys in 2–7 ms and builds in 28 ms; a structured Hermite-time NLP (MX, 20
    intervals) needs 117 ms to serialize f and g, 808 ms with its derivative Functions, and builds in 102 ms
    (its derivative assembly, 2.7 s, happens before ``nlpsol``): there a key costs more than it saves."""
    return isinstance(nlp.x, ca.SX) and not any(isinstance(v, ca.Function) for v in plugin_options.values())


def _by_blocks(blocks: dict[str, _Block], size: int, values: dict[str, np.ndarray]) -> np.ndarray:
    out = np.zeros(size)
    for name, value in values.items():
        if name in blocks:
            b = blocks[name]
            out[b.start : b.start + b.size] = _as_block(value, b.shape)
    return out


def _nlp_sizes(solver, nlp: NlpProblem) -> dict[str, int]:
    sizes = {"variables": int(nlp.x.shape[0]), "constraints": int(nlp.g.shape[0])}
    try:
        sizes["jacobian_nonzeros"] = int(solver.get_function("nlp_jac_g").sparsity_out(1).nnz())
    except Exception:  # noqa: BLE001 - plugins without this function (or before first call)
        sizes["jacobian_nonzeros"] = -1
    try:
        sizes["hessian_nonzeros"] = int(solver.get_function("nlp_hess_l").sparsity_out(0).nnz())
    except Exception:  # noqa: BLE001
        sizes["hessian_nonzeros"] = -1
    return sizes


def ipopt_options(opts) -> dict:
    """CasADi ``nlpsol`` options for IPOPT from a problem's ``solver:`` block."""
    ipopt = {
        "max_iter": int(opts.max_iter),
        "tol": float(opts.tol),
        "linear_solver": opts.linear_solver,
        "print_level": int(opts.print_level),
        "hessian_approximation": opts.hessian,
        "sb": "yes",
    }
    ipopt.update(dict(opts.options))
    log = _IPOPT_LOG.get()
    if getattr(opts, "log", False) and log is not None:
        ipopt.update({"output_file": str(log), "file_print_level": 5})
    return {"ipopt": ipopt, "print_time": False, "expand": bool(opts.expand)}


#: where ``solver.log: true`` sends IPOPT's output: set by the program (``<out>/ipopt.log``), never by a
#: problem file (``output_file`` is not among the allowed ``solver.options``)
_IPOPT_LOG: contextvars.ContextVar[Path | None] = contextvars.ContextVar("springocp_ipopt_log", default=None)


@contextlib.contextmanager
def ipopt_log(path: str | Path | None) -> Iterator[None]:
    """Within the block, problems with ``solver.log: true`` write IPOPT's log to ``path`` (this process
    only: the workers of a multi-start pool write none)."""
    token = _IPOPT_LOG.set(None if path is None else Path(path))
    try:
        yield
    finally:
        _IPOPT_LOG.reset(token)


@contextlib.contextmanager
def _stdout_captured() -> Iterator[list[str]]:
    """Capture what IPOPT prints: casadi sends it to Python's ``sys.stdout`` (replaced by a buffer here) or,
    outside Python's streams, to file descriptor 1 (redirected to a temporary file). The list yielded
    receives the text of both on exit."""
    import ctypes
    import io

    box: list[str] = []
    sys.stdout.flush()
    python_out, buffer = sys.stdout, io.StringIO()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 at all
        saved = -1
    with tempfile.TemporaryFile() as tmp:
        if saved >= 0:
            os.dup2(tmp.fileno(), 1)
        sys.stdout = buffer
        try:
            yield box
        finally:
            sys.stdout = python_out
            if saved >= 0:
                ctypes.CDLL(None).fflush(None)
                os.dup2(saved, 1)
                os.close(saved)
            tmp.seek(0)
            box.append(buffer.getvalue() + tmp.read().decode(errors="replace"))


def _probe_ipopt(options: dict) -> tuple[str, str]:
    """Create IPOPT on a one-variable NLP with ``options`` (about a millisecond): ("", "") if accepted, else
    (casadi's error line, what IPOPT printed)."""
    x = ca.SX.sym("x")
    opts = {"print_level": 0, **options, "sb": "yes"}
    with _stdout_captured() as printed:
        try:
            ca.nlpsol("option_probe", "ipopt", {"x": x, "f": x * x}, {"ipopt": opts, "print_time": False})
            error = ""
        except Exception as exc:  # noqa: BLE001 - RuntimeError from casadi, TypeError from SWIG on odd values
            error = (str(exc).strip().splitlines() or [exc.__class__.__name__])[-1]
    return error, (printed[0] if printed else "") if error else ""


_RANGE = re.compile(r"^\s*(\S+)\s*(<=?)\s*\((.*)\)\s*(<=?)\s*(\S+)\s*$")


def _option_message(name: str, value: Any, error: str, printed: str) -> str:
    """One line saying why IPOPT rejects ``name: value``, from casadi's error and IPOPT's printed help."""
    if "No such IPOPT option" in error:
        return "unknown IPOPT option (names: https://coin-or.github.io/Ipopt/OPTIONS.html)"
    if "type mismatch" in error or "TypeError" in error:
        return f"{value!r} has the wrong type ({type(value).__name__}) for this IPOPT option"
    if "is not a valid setting" in printed:
        lines = printed.splitlines()
        if "Valid Settings:" in printed:
            start = next(i for i, line in enumerate(lines) if line.strip() == "Valid Settings:") + 1
            valid = []
            for line in lines[start:]:
                if not line.startswith(("\t", " ")) or not line.strip():
                    break
                valid.append(line.split()[0])
            return f"{value!r} is not a valid value; one of " + ", ".join(valid)
        for line in lines:
            match = _RANGE.match(line)
            if match:
                lo, op1, _default, op2, hi = match.groups()
                return f"{value!r} is out of range; IPOPT needs {lo} {op1} {name} {op2} {hi}"
        return f"{value!r} is not a valid value"
    return f"rejected by IPOPT: {error}"


_CHECKED: set[str] = set()


def check_solver_options(solver_options, key: str = "solver.options") -> None:
    """Reject an IPOPT option IPOPT does not know, or a value it refuses, as bad input before any solve.

    Raises :class:`springocp.errors.ProblemError` at ``solver.options.<name>`` (CLI exit status 2).
    IPOPT's option names are not listed by casadi, so the options are tried on a one-variable NLP: all
    together first, then one by one to name the culprit. Linear solvers the casadi wheel does not ship
    (the HSL ones, see :data:`springocp.settings.LINEAR_SOLVERS`) are rejected too.
    """

    if solver_options is None or getattr(solver_options, "name", "ipopt") != "ipopt":
        return
    options = dict(getattr(solver_options, "options", None) or {})
    if not options:
        return
    if "linear_solver" in options and options["linear_solver"] not in LINEAR_SOLVERS:
        raise ProblemError(f"{key}.linear_solver", f"{options['linear_solver']!r} is not shipped with casadi's "
                                                   "IPOPT; one of " + ", ".join(LINEAR_SOLVERS))
    signature = repr(sorted(options.items(), key=lambda item: str(item[0])))
    if signature in _CHECKED:
        return
    error, _ = _probe_ipopt(options)
    if error:
        for name, value in options.items():
            one_error, printed = _probe_ipopt({name: value})
            if one_error:
                raise ProblemError(f"{key}.{name}", _option_message(str(name), value, one_error, printed))
        raise ProblemError(key, f"IPOPT rejects these options together: {error}")
    _CHECKED.add(signature)


#: IPOPT options for a primal-dual warm start: keep the given point and multipliers instead of pushing
#: the point into the interior and restarting the barrier from mu = 0.1.
WARM_START_IPOPT = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-9, "warm_start_bound_frac": 1e-9,
                    "warm_start_slack_bound_push": 1e-9, "warm_start_slack_bound_frac": 1e-9,
                    "warm_start_mult_bound_push": 1e-9, "mu_init": 1e-9}


def solve_nlp(nlp: NlpProblem, solver_options=None, x0: np.ndarray | None = None,
              plugin: str = "ipopt", plugin_options: dict | None = None,
              multipliers: dict[str, dict[str, np.ndarray]] | None = None) -> NlpSolution:
    """Solve ``nlp`` with a CasADi ``nlpsol`` plugin; never raises for an unsuccessful solve.

    ``solver_options`` is a problem's ``solver:`` block (any object with the fields of
    :class:`springocp.settings.SolverSettings`) or ``None`` for :data:`springocp.settings.SOLVER_DEFAULTS`;
    ``plugin_options`` bypasses it for other plugins (benchmarks).
    ``multipliers`` (``{"x": {block: λ}, "g": {block: λ}}``, e.g. another solution's, matched by block
    name) makes an IPOPT primal-dual warm start. An IPOPT option in ``solver_options.options`` that IPOPT
    rejects raises :class:`springocp.errors.ProblemError` naming ``solver.options.<name>``
    (:func:`check_solver_options`); other set-up errors raise :class:`SolverFailure`.
    """
    if plugin_options is None:
        if solver_options is None:
            solver_options = SOLVER_DEFAULTS
        if plugin == "ipopt":
            check_solver_options(solver_options)  # bad input (ProblemError), not a failed solve
        plugin_options = ipopt_options(solver_options)
    from springocp.solve import progress, warm

    lam_start = {}
    saved = warm.saved_start(nlp)
    if saved is not None:  # a saved result's solution of this very NLP (``--warm-start DIR``)
        x0 = saved["x"]
        lam_start = {"lam_x0": saved["lam_x"], "lam_g0": saved["lam_g"]}
        if plugin == "ipopt":
            plugin_options = {**plugin_options, "ipopt": {**plugin_options.get("ipopt", {}), **WARM_START_IPOPT}}
    elif multipliers is not None:
        lam_start = {"lam_x0": _by_blocks(nlp.x_blocks, nlp.x.shape[0], multipliers.get("x", {})),
                     "lam_g0": _by_blocks(nlp.g_blocks, nlp.g.shape[0], multipliers.get("g", {}))}
        if plugin == "ipopt":
            plugin_options = {**plugin_options, "ipopt": {**plugin_options.get("ipopt", {}), **WARM_START_IPOPT}}
    line = None
    if progress.enabled() and plugin == "ipopt":
        max_iter = plugin_options.get("ipopt", {}).get("max_iter")
        line = progress.IterationProgress(nlp.x.shape[0], nlp.lbg, nlp.ubg, max_iter)
        plugin_options = {**plugin_options, "iteration_callback": line}
    try:
        return _solve(nlp, plugin, plugin_options, solver_options, x0, lam_start)
    finally:
        if line is not None:
            line.close()


def _solve(nlp: NlpProblem, plugin: str, plugin_options: dict, solver_options, x0, lam_start: dict) -> NlpSolution:
    from springocp.solve import warm

    t0 = time.perf_counter()
    cache = _CACHE.get()
    key = graph_key(nlp, plugin, plugin_options) if cache is not None else ""
    cache = cache if key else None
    solver = cache.get(key) if cache is not None else None
    reused = solver is not None
    try:
        if solver is None:
            graph = {"x": nlp.x, "f": nlp.f, "g": nlp.g} | ({} if nlp.p is None else {"p": nlp.p})
            solver = ca.nlpsol("nlp", plugin, graph, plugin_options)
    except RuntimeError as exc:
        last = str(exc).splitlines()[-1]
        unknown = re.search(r"No such IPOPT option: (\S+)", last)
        user = getattr(solver_options, "options", None) or {}
        if unknown and unknown.group(1) in user:
            raise ProblemError(f"solver.options.{unknown.group(1)}", "unknown IPOPT option") from None
        raise SolverFailure(f"could not create the {plugin} solver: {last}") from None
    if cache is not None:
        if not reused:
            cache.put(key, solver)
        cache.builds += not reused
        cache.reuses += reused
        cache.log.append((key, reused))
    build = time.perf_counter() - t0
    start = nlp.x0 if x0 is None else np.asarray(x0, float)
    if nlp.p is not None:
        lam_start = {**lam_start, "p": np.asarray(nlp.p_value, float).ravel()}
    t1 = time.perf_counter()
    try:
        out = solver(x0=start, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg, **lam_start)
    except RuntimeError as exc:
        # IPOPT raises on invalid options or evaluation errors at the start point.
        raise SolverFailure(f"{plugin} stopped: {str(exc).splitlines()[-1]}") from None
    solve_time = time.perf_counter() - t1
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) or status in _SUCCESS
    x = np.asarray(out["x"]).ravel()
    lam_g = np.asarray(out["lam_g"]).ravel()
    warm.note(nlp, x, np.asarray(out["lam_x"]).ravel(), lam_g, success)
    return NlpSolution(
        status=status,
        success=success,
        objective=float(out["f"]),
        x=x,
        lam_g=lam_g,
        lam_x=np.asarray(out["lam_x"]).ravel(),
        g=np.asarray(out["g"]).ravel(),
        iterations=int(stats.get("iter_count", -1)),
        build_time_s=build,
        solve_time_s=solve_time,
        sizes=_nlp_sizes(solver, nlp),
        values=nlp.unpack(x),
        multipliers=nlp.unpack(lam_g, "g") if lam_g.size else {},
        bound_multipliers=nlp.unpack(np.asarray(out["lam_x"]).ravel()) if x.size else {},
        message="" if success else f"{plugin} returned {status}",
        graph_key=key,
        solver_reused=reused,
    )
