"""Reduced transcription of bang-bang optimal control: the control is parameterized by its switching times.

The optimal controls of Haddadin et al. 2011 are bang-bang (Table 2 row 7, eqs. 30–31, 40–41): on
each arc every control sits at a bound (or follows a state-feedback law such as the stiffness law of
eq. 47). Given the arc sequence, the only unknowns are the arc durations; the paper searches for them
with Nelder–Mead and a deflection penalty (eqs. 42–43). Here each arc is integrated with fixed-step
RK4 whose step is ``duration / steps``, so the final state is a smooth function of the durations, and
the problem goes to IPOPT as a small NLP with the path constraints enforced at every RK4 node (no
penalty). :func:`between_node_violations` measures what the nodes leave between them (each step
re-integrated by ``substeps`` RK4 sub-steps with the step's control held), which the workflow's limit
refinement uses to place check points inside the steps (``check_points``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from springocp.solve import NlpBuilder, NlpProblem, NlpSolution


def rk4_step(ode: ca.Function, x, u, h):
    """One classical Runge–Kutta step of ẋ = f(x, u) with u held over the step."""
    k1 = ode(x, u)
    k2 = ode(x + h / 2 * k1, u)
    k3 = ode(x + h / 2 * k2, u)
    k4 = ode(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def simulate_piecewise_constant(ode: ca.Function, x0, controls: np.ndarray, times: np.ndarray,
                                substeps: int = 4) -> np.ndarray:
    """States at ``times`` (N+1) under controls (nu × N) held on each interval; RK4 with ``substeps``.

    One interval (``substeps`` steps of :func:`rk4_step`) is a symbolic function of (x, [u; h]) evaluated
    over all intervals by ``Function.mapaccum`` — one call instead of a Python loop of 4·substeps·N ODE
    evaluations (the collocation's initial guess; the same arithmetic as the loop)."""
    controls = np.atleast_2d(np.asarray(controls, float))
    x0 = np.asarray(x0, float).ravel()
    steps = np.diff(np.asarray(times, float)) / substeps
    if steps.size == 0:
        return x0[:, None]
    sym = ca.SX if ode.is_a("SXFunction") else ca.MX
    x, uh = sym.sym("x", x0.size), sym.sym("uh", controls.shape[0] + 1)
    u, h = uh[:-1], uh[-1]
    xk = x
    for _ in range(substeps):
        xk = rk4_step(ode, xk, u, h)
    interval = ca.Function("rk4_interval", [x, uh], [xk]).mapaccum(steps.size)
    states = np.asarray(interval(x0, np.vstack([controls[:, :steps.size], steps[None, :]])), float)
    return np.column_stack([x0, states])


@dataclass
class Arc:
    """One arc: the control as a function of the state (a constant vector is the usual bang-bang arc)."""

    control: Callable  # (x, h) (CasADi) -> u (CasADi column): held over an RK4 step of length h from x
    label: str = ""


@dataclass
class SwitchingTimeProblem:
    """max/min a Mayer objective of x(t_f) over arc durations τ_i ≥ 0, Σ τ_i = t_f.

    ``final_time`` is a number (fixed) or ``(lo, hi)`` (free). ``path_constraints``: a list of
    ``(name, function(x, u), lb, ub)`` evaluated at every RK4 node. ``objective(x_f, t_f)`` is minimized.
    ``check_points``: (step k, fraction s)
    where the path constraints also hold inside RK4 step k (counted over all arcs), at the state of one
    RK4 step of length s·h from x_k with u_k held (blocks ``check_<name>``).
    """

    ode: ca.Function
    x0: np.ndarray
    arcs: list[Arc]
    final_time: float | tuple[float, float]
    objective: Callable
    path_constraints: list = field(default_factory=list)
    steps_per_arc: int = 40
    min_duration: float = 0.0
    check_points: list[tuple[int, float]] = field(default_factory=list)


@dataclass
class SwitchingTimeTranscription:
    """The NLP of a :class:`SwitchingTimeProblem` and how to read its solution."""

    problem: SwitchingTimeProblem
    nlp: NlpProblem
    trajectory: ca.Function  # durations -> (times, states, controls) at the RK4 nodes
    #: the workflow's limit refinement (rounds, check points, violation between nodes), if it ran
    refinement: dict | None = None

    def switching_times(self, solution: NlpSolution) -> np.ndarray:
        """Instants where one arc ends and the next starts (N_arcs − 1 values)."""
        return np.cumsum(np.atleast_1d(solution.values["durations"]))[:-1]

    def final_time(self, solution: NlpSolution) -> float:
        return float(np.sum(solution.values["durations"]))

    def sampled(self, durations: np.ndarray) -> dict[str, np.ndarray]:
        t, x, u = self.trajectory(np.atleast_1d(durations))
        return {"t": np.asarray(t).ravel(), "x": np.asarray(x), "u": np.asarray(u)}


def _integrate_arcs(problem: SwitchingTimeProblem, durations):
    """States, controls and times at every RK4 node of every arc (symbolic in ``durations``), and the
    states and controls at the problem's check points."""
    x = ca.DM(problem.x0)
    t = 0
    xs, us, ts, hs = [x], [], [ca.DM(0)], []
    for i, arc in enumerate(problem.arcs):
        h = durations[i] / problem.steps_per_arc
        for _ in range(problem.steps_per_arc):
            u = arc.control(x, h)
            us.append(u)
            hs.append(h)
            x = rk4_step(problem.ode, x, u, h)
            t = t + h
            xs.append(x)
            ts.append(t)
    us.append(problem.arcs[-1].control(x, 0))
    checks = [(rk4_step(problem.ode, xs[k], us[k], s * hs[k]), us[k]) for k, s in problem.check_points]
    return ca.horzcat(*ts), ca.horzcat(*xs), ca.horzcat(*us), checks


def _node_arcs(problem: SwitchingTimeProblem) -> np.ndarray:
    """The arc of every RK4 node: the arc whose control is applied from it (the last arc at t_f)."""
    arcs = np.repeat(np.arange(len(problem.arcs)), problem.steps_per_arc)
    return np.append(arcs, len(problem.arcs) - 1)


def build_switching_time_nlp(problem: SwitchingTimeProblem, initial_durations: Sequence[float]
                             ) -> SwitchingTimeTranscription:
    """NLP in the arc durations (variable block ``durations``); path constraints ``path_<name>`` at the RK4
    nodes and ``check_<name>`` at the check points.

    Built on MX: the unrolled RK4 graph stays small (one ODE call per stage), the variables are few.
    """
    n_arcs = len(problem.arcs)
    builder = NlpBuilder("MX")
    fixed = not isinstance(problem.final_time, (tuple, list))
    hi = float(problem.final_time if fixed else problem.final_time[1])
    durations = builder.variable("durations", n_arcs, lb=problem.min_duration, ub=hi,
                                 init=np.asarray(initial_durations, float))
    t, x, u, checks = _integrate_arcs(problem, durations)
    total = ca.sum1(durations)
    if fixed:
        builder.constraint("final_time", total - float(problem.final_time))
    else:
        builder.constraint("final_time", total, lb=float(problem.final_time[0]), ub=hi)
    for name, fn, lb, ub in problem.path_constraints:
        values = fn.map(x.shape[1])(x, u)
        rows = values.shape[0]
        builder.constraint(f"path_{name}", values, lb=np.tile(np.reshape(lb, (rows, 1)), x.shape[1]).ravel("F"),
                           ub=np.tile(np.reshape(ub, (rows, 1)), x.shape[1]).ravel("F"))
        if checks:
            builder.constraint(f"check_{name}", ca.vertcat(*[fn(xc, uc) for xc, uc in checks]),
                               lb=np.tile(np.ravel(lb), len(checks)), ub=np.tile(np.ravel(ub), len(checks)))
    builder.objective = problem.objective(x[:, -1], total)
    nlp = builder.build()
    trajectory = ca.Function("switching_trajectory", [durations], [t, x, u])
    return SwitchingTimeTranscription(problem=problem, nlp=nlp, trajectory=trajectory)


def between_node_violations(transcription: SwitchingTimeTranscription, durations, substeps: int = 8) -> list[dict]:
    """Every path constraint inside every RK4 step: the step re-integrated from its node x_k by
    ``substeps`` RK4 sub-steps of h/``substeps`` with its control u_k held (the model the nodes sample),
    the constraint evaluated at the interior sub-nodes. Per constraint: the largest violation
    max(lb − g, g − ub) relative to max(|bound|, 1) (as :func:`springocp.transcription.collocation.path_violations`),
    the largest per step (``per_step``) with the fraction of the step where it is (``fraction``), per arc
    (``per_arc``), and the time where it is largest (``at_time``)."""
    problem = transcription.problem
    s = transcription.sampled(durations)
    t, x, u = s["t"], s["x"], s["u"]
    n = t.size - 1
    h = np.diff(t) / substeps
    ode = problem.ode.map(n)
    arc_of_step = _node_arcs(problem)[:-1]
    xs, U = x[:, :-1], u[:, :-1]
    points = []
    for j in range(1, substeps):
        k1 = np.asarray(ode(xs, U))
        k2 = np.asarray(ode(xs + h / 2 * k1, U))
        k3 = np.asarray(ode(xs + h / 2 * k2, U))
        k4 = np.asarray(ode(xs + h * k3, U))
        xs = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        points.append((t[:-1] + j * h, xs))
    out = []
    for name, fn, lb, ub in problem.path_constraints:
        lb, ub = np.asarray(lb, float).ravel(), np.asarray(ub, float).ravel()
        scale = np.maximum(np.maximum(np.abs(np.where(np.isfinite(lb), lb, 0)),
                                      np.abs(np.where(np.isfinite(ub), ub, 0))), 1.0)
        worst, when, fraction = np.zeros(n), np.zeros(n), np.zeros(n)
        for j, (tj, xj) in enumerate(points, start=1):
            g = np.asarray(fn.map(n)(xj, U)).reshape(lb.size, -1)
            viol = (np.maximum(lb[:, None] - g, g - ub[:, None]) / scale[:, None]).max(axis=0)
            better = viol > worst
            worst, when = np.where(better, viol, worst), np.where(better, tj, when)
            fraction = np.where(better, j / substeps, fraction)
        per_arc = np.array([worst[arc_of_step == i].max(initial=0.0) for i in range(len(problem.arcs))])
        k = int(np.argmax(worst)) if n else 0
        out.append({"name": name, "max": float(worst.max(initial=0.0)), "per_step": worst, "fraction": fraction,
                    "per_arc": per_arc,
                    "at_time": float(when[k]) if n else 0.0})
    return out
