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

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from springocp.solve import NlpBuilder, NlpProblem, NlpSolution
from springocp.solve.nlp import built_once, relative_violation, stage_bounds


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

    #: (x, h, p) (CasADi) -> u (CasADi column): held over an RK4 step of length h from x; p the model
    #: parameters (NLP symbols or their values, ``SwitchingTimeProblem.parameters``; empty without)
    control: Callable
    label: str = ""


@dataclass
class SwitchingTimeProblem:
    """max/min a Mayer objective of x(t_f) over arc durations τ_i ≥ 0, Σ τ_i = t_f.

    ``final_time`` is a number (fixed) or ``(lo, hi)`` (free). ``path_constraints``: a list of
    ``(name, function(x, u), lb, ub)`` evaluated at every RK4 node. ``objective(x_f, t_f)`` is minimized.
    ``check_points``: (step k, fraction s)
    where the path constraints also hold inside RK4 step k (counted over all arcs), at the state of one
    RK4 step of length s·h from x_k with u_k held (blocks ``check_<name>``).
    ``parameters``: ``(ode_p, values)`` as ``OptimalControlProblem.parameters``: the NLP carries the model
    values (and a fixed ``final_time``) as CasADi parameters, the arcs' laws get them as p.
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
    parameters: tuple[ca.Function, np.ndarray] | None = None

    @property
    def parameter_values(self) -> np.ndarray:
        return np.zeros(0) if self.parameters is None else np.asarray(self.parameters[1], float).ravel()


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
        t, x, u = self.trajectory(np.atleast_1d(durations), self.problem.parameter_values)
        return {"t": np.asarray(t).ravel(), "x": np.asarray(x), "u": np.asarray(u)}


def _integrate_arcs(problem: SwitchingTimeProblem, durations, p):
    """States, controls and times at every RK4 node of every arc (symbolic in ``durations`` and the model
    parameters ``p``), and the states and controls at the problem's check points."""
    from springocp.transcription.collocation import OdeAt

    ode = problem.ode if problem.parameters is None else OdeAt(problem.parameters[0], p)
    x = ca.DM(problem.x0)
    t = 0
    xs, us, ts, hs = [x], [], [ca.DM(0)], []
    for i, arc in enumerate(problem.arcs):
        h = durations[i] / problem.steps_per_arc
        for _ in range(problem.steps_per_arc):
            u = arc.control(x, h, p)
            us.append(u)
            hs.append(h)
            x = rk4_step(ode, x, u, h)
            t = t + h
            xs.append(x)
            ts.append(t)
    us.append(problem.arcs[-1].control(x, 0, p))
    checks = [(rk4_step(ode, xs[k], us[k], s * hs[k]), us[k]) for k, s in problem.check_points]
    return ca.horzcat(*ts), ca.horzcat(*xs), ca.horzcat(*us), checks


def _node_arcs(problem: SwitchingTimeProblem) -> np.ndarray:
    """The arc of every RK4 node: the arc whose control is applied from it (the last arc at t_f)."""
    arcs = np.repeat(np.arange(len(problem.arcs)), problem.steps_per_arc)
    return np.append(arcs, len(problem.arcs) - 1)


def _fixed_final_time(problem: SwitchingTimeProblem) -> bool:
    return not isinstance(problem.final_time, (tuple, list))


def _parameter_values(problem: SwitchingTimeProblem) -> np.ndarray:
    """p of the NLP: the model values, then a fixed t_f (both only with ``parameters``)."""
    if problem.parameters is None:
        return np.zeros(0)
    tf = [float(problem.final_time)] if _fixed_final_time(problem) else []
    return np.concatenate([problem.parameter_values, tf])


def _numbers(problem: SwitchingTimeProblem, initial_durations) -> dict:
    """What a solve of the NLP takes besides its graph: start, bounds and parameter values, in the block
    order of :func:`build_switching_time_nlp` (the one statement of them; a re-used graph gets these)."""
    n_arcs, nodes = len(problem.arcs), len(problem.arcs) * problem.steps_per_arc + 1
    fixed = _fixed_final_time(problem)
    hi = float(problem.final_time if fixed else problem.final_time[1])
    lbg, ubg = [np.zeros(1) if fixed else np.array([float(problem.final_time[0])])], [
        np.zeros(1) if fixed else np.array([hi])]
    for _, fn, lb, ub in problem.path_constraints:
        rows = int(fn.size1_out(0))
        for n in (nodes, len(problem.check_points)):
            lbg.append(stage_bounds(lb, rows, n))
            ubg.append(stage_bounds(ub, rows, n))
    values = _parameter_values(problem)
    return {"x0": np.asarray(initial_durations, float).ravel().copy(),
            "lbx": np.full(n_arcs, float(problem.min_duration)), "ubx": np.full(n_arcs, hi),
            "lbg": np.concatenate(lbg), "ubg": np.concatenate(ubg),
            "p_value": values if values.size else None}


def structure_key(problem: SwitchingTimeProblem) -> str:
    """SHA-256 of everything that shapes the NLP graph of :func:`build_switching_time_nlp`, taken before it
    is built: the serialized ODE, each arc's law and each path constraint as SX Functions of (x, h, p) and
    (x, u), the objective as a Function of (x_f, t_f), x(0), the steps per arc, the check points and a
    fixed t_f that is not a parameter. Bounds, the start and parameter values are not in it (they go to
    the solver with each solve, :func:`_numbers`). Measured on the Figs. 7-8 NLP (2 arcs of 60 RK4 steps,
    load 3): 1-3 ms, against 0.26-0.36 s for the MX graph, 13-17 ms to serialize it (553 kB; a key after
    the build would save only the ``nlpsol``) and 0.40-0.58 s for its ``nlpsol``."""
    nx = int(problem.ode.size1_in(0))
    x, h, xf, tf = ca.SX.sym("x", nx), ca.SX.sym("h"), ca.SX.sym("xf", nx), ca.SX.sym("tf")
    p = ca.SX.sym("p", problem.parameter_values.size)
    ode = problem.ode if problem.parameters is None else problem.parameters[0]
    digest = hashlib.sha256(ode.serialize().encode())
    for arc in problem.arcs:
        digest.update(ca.Function("arc", [x, h, p], [arc.control(x, h, p)]).serialize().encode())
    for name, fn, _, _ in problem.path_constraints:
        digest.update(f"|{name}|".encode() + fn.serialize().encode())
    digest.update(ca.Function("objective", [xf, tf], [problem.objective(xf, tf)]).serialize().encode())
    fixed = _fixed_final_time(problem)
    digest.update(repr((np.asarray(problem.x0, float).tolist(), problem.steps_per_arc, sorted(problem.check_points),
                        fixed, float(problem.final_time) if fixed and problem.parameters is None else None,
                        problem.parameters is None)).encode())
    return "switching:" + digest.hexdigest()


def build_switching_time_nlp(problem: SwitchingTimeProblem, initial_durations: Sequence[float]
                             ) -> SwitchingTimeTranscription:
    """NLP in the arc durations (variable block ``durations``); path constraints ``path_<name>`` at the RK4
    nodes and ``check_<name>`` at the check points; with ``parameters``, the model values (block ``model``)
    and a fixed t_f (``final_time``) are CasADi parameters.

    Built on MX: the unrolled RK4 graph stays small (one ODE call per stage), the variables are few.
    Inside :func:`springocp.solve.nlp.reusing_solvers` the graph is built once per :func:`structure_key`
    and re-used (with this problem's start, bounds and parameter values) by every problem of that key,
    and the key names the compiled solver too (``NlpProblem.structure``).
    """
    numbers = _numbers(problem, initial_durations)
    key = structure_key(problem)
    nlp, trajectory = built_once(key, lambda: _build_graph(problem, numbers["x0"]))
    nlp = dataclasses.replace(nlp, **numbers, structure=key)
    return SwitchingTimeTranscription(problem=problem, nlp=nlp, trajectory=trajectory)


def _build_graph(problem: SwitchingTimeProblem, initial_durations: np.ndarray) -> tuple[NlpProblem, ca.Function]:
    """The MX graph of :func:`build_switching_time_nlp` (its numbers are :func:`_numbers`)."""
    n_arcs = len(problem.arcs)
    builder = NlpBuilder("MX")
    durations = builder.variable("durations", n_arcs, init=initial_durations)
    p = ca.DM.zeros(0, 1)
    if problem.parameters is not None and problem.parameter_values.size:
        p = builder.parameter("model", problem.parameter_values, problem.parameter_values.size)
    t, x, u, checks = _integrate_arcs(problem, durations, p)
    total = ca.sum1(durations)
    if not _fixed_final_time(problem):
        builder.constraint("final_time", total, lb=-np.inf, ub=np.inf)
    elif problem.parameters is not None:
        builder.constraint("final_time", total - builder.parameter("final_time", float(problem.final_time)))
    else:
        builder.constraint("final_time", total - float(problem.final_time))
    for name, fn, _, _ in problem.path_constraints:
        builder.constraint(f"path_{name}", fn.map(x.shape[1])(x, u), lb=-np.inf, ub=np.inf)
        if checks:
            builder.constraint(f"check_{name}", ca.vertcat(*[fn(xc, uc) for xc, uc in checks]), lb=-np.inf,
                               ub=np.inf)
    builder.objective = problem.objective(x[:, -1], total)
    nlp = builder.build()
    inputs = [durations] + ([p] if isinstance(p, ca.MX) else [ca.MX.sym("p", 0)])
    return nlp, ca.Function("switching_trajectory", inputs, [t, x, u])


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
    for j in range(1, substeps):  # every step's sub-steps at once (NumPy columns, h per column)
        xs = rk4_step(lambda x, u: np.asarray(ode(x, u)), xs, U, h)
        points.append((t[:-1] + j * h, xs))
    out = []
    for name, fn, lb, ub in problem.path_constraints:
        worst, when, fraction = np.zeros(n), np.zeros(n), np.zeros(n)
        for j, (tj, xj) in enumerate(points, start=1):
            g = np.asarray(fn.map(n)(xj, U)).reshape(np.size(lb), -1)
            viol = relative_violation(g, lb, ub)
            better = viol > worst
            worst, when = np.where(better, viol, worst), np.where(better, tj, when)
            fraction = np.where(better, j / substeps, fraction)
        per_arc = np.array([worst[arc_of_step == i].max(initial=0.0) for i in range(len(problem.arcs))])
        k = int(np.argmax(worst)) if n else 0
        out.append({"name": name, "max": float(worst.max(initial=0.0)), "per_step": worst, "fraction": fraction,
                    "per_arc": per_arc,
                    "at_time": float(when[k]) if n else 0.0})
    return out
