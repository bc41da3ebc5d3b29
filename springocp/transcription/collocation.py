"""Direct collocation of state-space optimal control problems ẋ = f(x, u) with a Mayer objective.

Generic, not paper-specific: fixed or free final time, box bounds on controls and states, path
constraints g(x, u) at the nodes. Controls are piecewise constant, one value per interval, which is
the natural discretization of bang-bang controls (a switch shows up as one interval with an
intermediate value).

Methods
-------
``hermite_simpson`` (compressed form): on interval k of width h with control u_k,

    x_m = (x_k + x_{k+1})/2 + h/8 (f(x_k, u_k) − f(x_{k+1}, u_k)),
    defect_k = x_{k+1} − x_k − h/6 (f(x_k, u_k) + 4 f(x_m, u_k) + f(x_{k+1}, u_k)) = 0.

``radau``: d Legendre–Gauss–Radau points per interval, collocation equations ``collocation`` and the
continuity conditions ``defect`` x_{k+1} = p_k(t_{k+1}).

Costates
--------
With the Lagrangian ℒ = φ(x_N) + Σ ν_kᵀ defect_k (CasADi's sign convention for ``lam_g``), the
stationarity of ℒ in x_N gives ν_{N−1} = −∂φ/∂x, and in x_k a discretization of λ̇ = −(∂f/∂x)ᵀλ. So
ν_k approximates λ of Pontryagin's principle for *maximizing* −φ, H = λᵀf (the convention of
Haddadin et al. 2011, eqs. 5–8) on interval k (at its midpoint for Hermite–Simpson, its end for
Radau), and the multiplier of ``initial`` approximates λ(t_0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from springocp.solve import NlpBuilder, NlpProblem, NlpSolution
from springocp.solve.nlp import relative_violation, stage_bounds
from springocp.transcription.collocation_constraints import point_constraints
from springocp.transcription.switching_times import simulate_piecewise_constant

METHODS = ("hermite_simpson", "radau")


@dataclass
class OptimalControlProblem:
    """min φ(x(t_f), t_f) s.t. ẋ = f(x, u), x(0) = x0, u_lo ≤ u ≤ u_hi, path constraints.

    ``final_time``: a number (fixed) or ``(lo, hi)`` (free). ``path_constraints``: a list of
    ``(name, function(x, u), lb, ub)``; ``terminal_constraints``: ``(name, function(x_f), lb, ub)``.
    ``initial_bounds``: ``(lo, hi)`` to free some initial states within bounds (design parameters carried
    as constant states start free); ``None``: x(0) = x0 exactly, and ``x0`` is also the guess.
    ``objective(x_f, t_f)`` returns the CasADi expression minimized.
    ``parameters``: model values as CasADi parameters of the NLP, ``(ode_p, values)`` with
    ``ode_p(x, u, p)`` the ODE whose ``ode(x, u)`` is ``ode_p`` at ``values``; the graph then carries p
    (and a fixed ``final_time`` as one more parameter, t = t_f τ, h = t_f/N), so one compiled solver serves
    every value. ``None``: the numbers are constants of the graph.
    ``point_constraints``: ``(name, function(x), lb, ub, times)``, g(x(t)) at each time t of ``times`` (a
    fixed final time; anywhere in [0, t_f]: at a node the node's state, inside an interval the
    Hermite–Simpson interpolant of :func:`hermite_simpson_state`, at s = ½ the method's own midpoint state)
    — frame stops, rest. ``periodic``: state indices i with x_i(t_f) = x_i(0). ``position_hull``:
    ``(rows, rate_rows, lo, hi)``, positions x_rows whose rates are x_rate_rows (q and q̇) held in [lo, hi]
    on the whole motion by the Bernstein hull of the Hermite–Simpson cubic (:func:`_position_hull`).
    """

    ode: ca.Function
    x0: np.ndarray
    control_bounds: tuple[np.ndarray, np.ndarray]
    final_time: float | tuple[float, float]
    objective: Callable
    path_constraints: list = field(default_factory=list)
    state_bounds: tuple[np.ndarray, np.ndarray] | None = None
    terminal_constraints: list = field(default_factory=list)
    initial_bounds: tuple[np.ndarray, np.ndarray] | None = None
    parameters: tuple[ca.Function, np.ndarray] | None = None
    point_constraints: list = field(default_factory=list)
    periodic: np.ndarray | None = None
    position_hull: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def nx(self) -> int:
        return int(self.ode.size1_in(0))

    @property
    def nu(self) -> int:
        return int(self.ode.size1_in(1))

    @property
    def free_final_time(self) -> bool:
        return isinstance(self.final_time, (tuple, list))


@dataclass
class Collocation:
    """A transcribed problem: the NLP plus what is needed to read times, states, controls and costates."""

    problem: OptimalControlProblem
    method: str
    intervals: int
    nlp: NlpProblem
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))  # Radau points in (0, 1]
    check_points: list = field(default_factory=list)  # (interval, fraction) of the check_<name> blocks
    refinement: dict = field(default_factory=dict)  # what a refinement loop did (set by its caller)

    def final_time(self, solution: NlpSolution) -> float:
        if self.problem.free_final_time:
            return float(solution.values["tf"])
        return float(self.problem.final_time)

    def node_times(self, solution: NlpSolution) -> np.ndarray:
        return np.linspace(0.0, self.final_time(solution), self.intervals + 1)

    def states(self, solution: NlpSolution) -> np.ndarray:
        return np.asarray(solution.values["X"]).reshape(self.problem.nx, -1)

    def controls(self, solution: NlpSolution) -> np.ndarray:
        return np.asarray(solution.values["U"]).reshape(self.problem.nu, -1)

    def costate_times(self, solution: NlpSolution) -> np.ndarray:
        """Where the multipliers sit: t_0, then interval midpoints (Hermite–Simpson) or ends (Radau)."""
        t = self.node_times(solution)
        inner = (t[:-1] + t[1:]) / 2 if self.method == "hermite_simpson" else t[1:]
        return np.concatenate([[t[0]], inner])

    def costates(self, solution: NlpSolution) -> np.ndarray:
        """λ (nx × N+1) at :meth:`costate_times` from the multipliers of ``initial`` and ``defect``.

        Measured on Haddadin case A (400 intervals): the Hermite–Simpson defect multipliers match the
        analytic λ (eq. 9) at the interval midpoints to ~1e-5 relative, the Radau continuity
        multipliers match at the interval ends.
        """
        nx = self.problem.nx
        first = np.asarray(solution.multipliers["initial"]).reshape(nx, 1)
        rest = np.asarray(solution.multipliers["defect"]).reshape(nx, -1, order="F")
        return np.hstack([first, rest])


class OdeAt:
    """ẋ = f(x, u, p) at one p (NLP parameter symbols or numbers), called as f(x, u); ``map(n)`` maps it over
    n columns of x and u with p shared (as ``Function.map``)."""

    def __init__(self, ode_p: ca.Function, p):
        self.ode_p, self.p = ode_p, p

    def __call__(self, x, u):
        return self.ode_p(x, u, self.p)

    def map(self, n: int):
        mapped = self.ode_p.map(n)
        return lambda x, u: mapped(x, u, self.p)


def parametric_ode(builder: NlpBuilder, parameters: tuple[ca.Function, np.ndarray] | None, ode: ca.Function):
    """The ODE a transcription puts in its graph: ``ode`` itself, or ``parameters``' ``ode_p`` at the NLP
    parameter block ``model`` (:meth:`NlpBuilder.parameter`, its values for this solve)."""
    if parameters is None:
        return ode
    ode_p, values = parameters
    values = np.asarray(values, float).ravel()
    if not values.size:
        return ode
    return OdeAt(ode_p, builder.parameter("model", values, values.size))


def _hermite_simpson_defect(ode: ca.Function, xk, xk1, uk, h):
    fk, fk1 = ode(xk, uk), ode(xk1, uk)
    xm = (xk + xk1) / 2 + h / 8 * (fk - fk1)
    return xk1 - xk - h / 6 * (fk + 4 * ode(xm, uk) + fk1)


def _radau_matrices(degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points τ (with τ_0 = 0), derivative matrix C and end weights D of the Lagrange basis."""
    tau = np.append(0.0, ca.collocation_points(degree, "radau"))
    C = np.zeros((degree + 1, degree + 1))
    D = np.zeros(degree + 1)
    for j in range(degree + 1):
        basis = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                basis *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        D[j] = basis(1.0)
        deriv = np.polyder(basis)
        for r in range(degree + 1):
            C[j, r] = deriv(tau[r])
    return tau, C, D


def hermite_simpson_state(ode: ca.Function, xk, xk1, uk, h, s):
    """The state at fraction s ∈ [0, 1] of an interval: the cubic Hermite interpolant of Hermite–Simpson,
    x(s) = h₀₀ x_k + h₁₀ h f_k + h₀₁ x_{k+1} + h₁₁ h f_{k+1} with f at both ends under the interval's
    control (at s = ½ it is the method's own midpoint state). Works on NumPy or CasADi columns."""
    fk, fk1 = ode(xk, uk), ode(xk1, uk)
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * xk + h10 * h * fk + h01 * xk1 + h11 * h * fk1


def _check_options(problem: OptimalControlProblem, method: str, derivatives: str, check_points) -> None:
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}")
    if derivatives not in ("graph", "structured"):
        raise ValueError("derivatives must be 'graph' or 'structured'")
    if method != "hermite_simpson" and (check_points or problem.point_constraints or problem.periodic is not None
                                        or problem.position_hull is not None):
        raise ValueError("check points, point constraints, periodicity and the position hull are implemented "
                         "for hermite_simpson")
    if problem.point_constraints and problem.free_final_time:
        raise ValueError("point constraints need a fixed final time")


def build_collocation(problem: OptimalControlProblem, intervals: int, method: str = "hermite_simpson",
                      degree: int = 3, control_guess: np.ndarray | None = None,
                      final_time_guess: float | None = None,
                      check_points: list[tuple[int, float]] | None = None,
                      derivatives: str = "graph", state_guess: np.ndarray | None = None) -> Collocation:
    """Transcribe ``problem`` on ``intervals`` uniform intervals.

    Variable blocks: ``X`` (nx × N+1), ``U`` (nu × N), ``tf`` (free final time), ``XC`` (Radau
    collocation states). Constraint blocks: ``initial``, ``defect``, ``collocation`` (Radau),
    ``path_<name>``, ``terminal_<name>``, ``check_<name>`` (Hermite–Simpson: the path constraints also at
    ``check_points`` (interval, fraction) inside intervals, on :func:`hermite_simpson_state`).
    ``control_guess`` (nu × N) seeds U and, by simulation, X (or ``state_guess``, nx × N+1, seeds X).
    Blocks ``point_<name>`` and ``periodic`` hold ``point_constraints`` and ``periodic`` (Hermite–Simpson).
    ``derivatives``: ``graph`` (one SX graph,
    CasADi's AD over all of it) or ``structured`` (Hermite–Simpson only: the same NLP as stage terms,
    :mod:`springocp.transcription.collocation_stages`; Radau stays on the graph).
    """
    _check_options(problem, method, derivatives, check_points)
    nx, nu, N = problem.nx, problem.nu, intervals
    builder = NlpBuilder("SX")
    u_lo, u_hi = (np.asarray(b, float).reshape(nu, 1) for b in problem.control_bounds)
    tf_guess = _final_time_guess(problem, final_time_guess)
    u_init = np.zeros((nu, N)) if control_guess is None else np.asarray(control_guess, float).reshape(nu, N)
    if state_guess is not None:
        x_init = np.asarray(state_guess, float).reshape(nx, N + 1)
    else:
        x_init = simulate_piecewise_constant(problem.ode, problem.x0, u_init, np.linspace(0, tf_guess, N + 1))
    x_lo, x_hi = (-np.inf, np.inf) if problem.state_bounds is None else (
        np.asarray(problem.state_bounds[0], float).reshape(nx, 1),
        np.asarray(problem.state_bounds[1], float).reshape(nx, 1))
    if derivatives == "structured" and method == "hermite_simpson":
        from springocp.transcription.collocation_stages import build_hermite_simpson_stages

        bounds = {"x_lo": x_lo, "x_hi": x_hi, "u_lo": u_lo, "u_hi": u_hi}
        nlp = build_hermite_simpson_stages(problem, N, bounds, x_init, u_init, tf_guess, check_points)
        return Collocation(problem=problem, method=method, intervals=N, nlp=nlp,
                           check_points=list(check_points or []))
    X = builder.variable("X", nx, N + 1, lb=x_lo, ub=x_hi, init=x_init)
    U = builder.variable("U", nu, N, lb=u_lo, ub=u_hi, init=u_init)
    ode = parametric_ode(builder, problem.parameters, problem.ode)
    if problem.free_final_time:
        lo, hi = problem.final_time
        tf = builder.variable("tf", 1, lb=lo, ub=hi, init=tf_guess)
    elif problem.parameters is not None:  # t = t_f τ: the grid scales with one parameter
        tf = builder.parameter("final_time", float(problem.final_time))
    else:
        tf = float(problem.final_time)
    h = tf / N
    if problem.initial_bounds is None:
        builder.constraint("initial", X[:, 0] - ca.DM(problem.x0))
    else:
        x0 = np.asarray(problem.x0, float)
        lo, hi = (np.asarray(b, float) - x0 for b in problem.initial_bounds)
        builder.constraint("initial", X[:, 0] - ca.DM(x0), lb=lo, ub=hi)
    tau = np.zeros(0)
    if method == "hermite_simpson":
        defect = _hermite_simpson_defect(ode.map(N), X[:, :-1], X[:, 1:], U, h)
        builder.constraint("defect", defect)
    else:
        tau = _radau_collocation(builder, problem, ode, X, U, h, degree, x_init)
    _path_constraints(builder, problem, X, U)
    for name, fn, lb, ub in (problem.path_constraints if check_points else []):
        values = [fn(hermite_simpson_state(ode, X[:, k], X[:, k + 1], U[:, k], h, s), U[:, k]) for k, s in check_points]
        rows, n = values[0].shape[0], len(values)
        builder.constraint(f"check_{name}", ca.vertcat(*values), lb=stage_bounds(lb, rows, n),
                           ub=stage_bounds(ub, rows, n))
    point_constraints(builder, problem, ode, X, U, h)
    for name, fn, lb, ub in problem.terminal_constraints:
        builder.constraint(f"terminal_{name}", fn(X[:, -1]), lb=lb, ub=ub)
    builder.objective = problem.objective(X[:, -1], tf)
    return Collocation(problem=problem, method=method, intervals=N, nlp=builder.build(), tau=tau,
                       check_points=list(check_points or []))


def path_violations(collocation: Collocation, solution: NlpSolution, samples: int = 20) -> list[dict]:
    """Every path constraint on ``samples`` points inside each interval of a Hermite–Simpson solution (on
    its own interpolant): per constraint, the largest violation relative to max(|bound|, 1) and, per
    interval, the fraction where it is largest. What the nodes-only constraints leave between nodes."""
    problem = collocation.problem
    X, U = collocation.states(solution), collocation.controls(solution)
    t = collocation.node_times(solution)
    h = float(t[1] - t[0])
    fractions = np.linspace(0, 1, samples + 1)[1:-1]
    out = []
    for name, fn, lb, ub in problem.path_constraints:
        worst = np.zeros((U.shape[1], fractions.size))
        for j, s in enumerate(fractions):
            xs = hermite_simpson_state(problem.ode.map(U.shape[1]), X[:, :-1], X[:, 1:], U, h, s)
            g = np.asarray(fn.map(U.shape[1])(np.asarray(xs), U)).reshape(np.size(lb), -1)
            worst[:, j] = relative_violation(g, lb, ub)
        out.append({"name": name, "max": float(worst.max(initial=0.0)), "per_interval": worst.max(axis=1),
                    "fraction": fractions[np.argmax(worst, axis=1)]})
    return out


def _final_time_guess(problem: OptimalControlProblem, guess: float | None) -> float:
    if guess is not None:
        return float(guess)
    if problem.free_final_time:
        return float(np.mean(problem.final_time))
    return float(problem.final_time)


def _radau_collocation(builder: NlpBuilder, problem: OptimalControlProblem, ode, X, U, h, degree: int,
                       x_init: np.ndarray) -> np.ndarray:
    """Collocation equations on d Radau points and continuity ``defect`` x_{k+1} = p_k(1)."""
    nx, N = problem.nx, U.shape[1]
    tau, C, D = _radau_matrices(degree)
    XC = builder.variable("XC", nx, degree * N, init=np.repeat(x_init[:, 1:], degree, axis=1))
    ode = ode.map(N)
    colloc = []
    end = D[0] * X[:, :-1]
    pieces = [XC[:, j::degree] for j in range(degree)]  # collocation state j of every interval
    for j in range(1, degree + 1):
        slope = C[0, j] * X[:, :-1]
        for r in range(1, degree + 1):
            slope = slope + C[r, j] * pieces[r - 1]
        colloc.append(h * ode(pieces[j - 1], U) - slope)
        end = end + D[j] * pieces[j - 1]
    builder.constraint("collocation", ca.vertcat(*colloc))
    builder.constraint("defect", X[:, 1:] - end)
    return tau[1:]


def _path_constraints(builder: NlpBuilder, problem: OptimalControlProblem, X, U) -> None:
    """g(x_k, u_k) at nodes 0..N−1 and g(x_N, u_{N−1}) at the final node."""
    N = U.shape[1]
    U_nodes = ca.horzcat(U, U[:, -1])
    for name, fn, lb, ub in problem.path_constraints:
        values = fn.map(N + 1)(X, U_nodes)
        rows = values.shape[0]
        builder.constraint(f"path_{name}", values, lb=stage_bounds(lb, rows, N + 1), ub=stage_bounds(ub, rows, N + 1))


def switching_instants(t_nodes: np.ndarray, control: np.ndarray, threshold: float = 0.0) -> np.ndarray:
    """Times where a piecewise-constant control (one value per interval) crosses ``threshold``.

    Each sign change between intervals k and k+1 is placed where a single jump between the levels of
    the window's outer intervals (k−1 and k+2) has the same integral as the control over the window;
    an interval left at an intermediate value by the NLP (a switch inside it) is thereby resolved, and
    the estimate always lies inside the window.
    """
    c = np.asarray(control, float).ravel() - threshold
    t = np.asarray(t_nodes, float).ravel()
    out = []
    for k in range(c.size - 1):
        if c[k] == 0 or np.sign(c[k]) == np.sign(c[k + 1]):
            continue
        lo, hi = max(k - 1, 0), min(k + 2, c.size - 1)
        left, right = c[lo], c[hi]
        ta, tb = t[lo], t[hi + 1]
        integral = float(np.sum(c[lo : hi + 1] * np.diff(t[lo : hi + 2])))
        ts = (integral - right * tb + left * ta) / (left - right) if left != right else t[k + 1]
        out.append(float(np.clip(ts, ta, tb)))
    return np.array(out)
