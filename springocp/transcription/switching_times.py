"""Reduced transcription of bang-bang optimal control: the control is parameterized by its switching times.

The optimal controls of Haddadin et al. 2011 are bang-bang (Table 2 row 7, eqs. 30–31, 40–41): on
each arc every control sits at a bound (or follows a state-feedback law such as the stiffness law of
eq. 47). Given the arc sequence, the only unknowns are the arc durations; the paper searches for them
with Nelder–Mead and a deflection penalty (eqs. 42–43). Here each arc is integrated with fixed-step
RK4 whose step is ``duration / steps``, so the final state is a smooth function of the durations, and
the problem goes to IPOPT as a small NLP with the path constraints enforced at every RK4 node (no
penalty).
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
    """States at ``times`` (N+1) under controls (nu × N) held on each interval; RK4 with ``substeps``."""
    controls = np.atleast_2d(controls)
    x = np.asarray(x0, float).ravel()
    out = [x]
    for k in range(len(times) - 1):
        h = (times[k + 1] - times[k]) / substeps
        for _ in range(substeps):
            x = np.asarray(rk4_step(ode, x, controls[:, k], h)).ravel()
        out.append(x)
    return np.array(out).T


@dataclass
class Arc:
    """One arc: the control as a function of the state (a constant vector is the usual bang-bang arc)."""

    control: Callable  # x (CasADi) -> u (CasADi column)
    label: str = ""


@dataclass
class SwitchingTimeProblem:
    """max/min a Mayer objective of x(t_f) over arc durations τ_i ≥ 0, Σ τ_i = t_f.

    ``final_time`` is a number (fixed) or ``(lo, hi)`` (free). ``path_constraints``: a list of
    ``(name, function(x, u), lb, ub)`` evaluated at every RK4 node. ``objective(x_f, t_f)`` is minimized.
    """

    ode: ca.Function
    x0: np.ndarray
    arcs: list[Arc]
    final_time: float | tuple[float, float]
    objective: Callable
    path_constraints: list = field(default_factory=list)
    steps_per_arc: int = 40
    min_duration: float = 0.0


@dataclass
class SwitchingTimeTranscription:
    """The NLP of a :class:`SwitchingTimeProblem` and how to read its solution."""

    problem: SwitchingTimeProblem
    nlp: NlpProblem
    trajectory: ca.Function  # durations -> (times, states, controls) at the RK4 nodes

    def switching_times(self, solution: NlpSolution) -> np.ndarray:
        """Instants where one arc ends and the next starts (N_arcs − 1 values)."""
        return np.cumsum(np.atleast_1d(solution.values["durations"]))[:-1]

    def final_time(self, solution: NlpSolution) -> float:
        return float(np.sum(solution.values["durations"]))

    def sampled(self, durations: np.ndarray) -> dict[str, np.ndarray]:
        t, x, u = self.trajectory(np.atleast_1d(durations))
        return {"t": np.asarray(t).ravel(), "x": np.asarray(x), "u": np.asarray(u)}


def _integrate_arcs(problem: SwitchingTimeProblem, durations):
    """States, controls and times at every RK4 node of every arc (symbolic in ``durations``)."""
    x = ca.DM(problem.x0)
    t = 0
    xs, us, ts = [x], [], [ca.DM(0)]
    for i, arc in enumerate(problem.arcs):
        h = durations[i] / problem.steps_per_arc
        for _ in range(problem.steps_per_arc):
            u = arc.control(x)
            us.append(u)
            x = rk4_step(problem.ode, x, u, h)
            t = t + h
            xs.append(x)
            ts.append(t)
    us.append(problem.arcs[-1].control(x))
    return ca.horzcat(*ts), ca.horzcat(*xs), ca.horzcat(*us)


def build_switching_time_nlp(problem: SwitchingTimeProblem, initial_durations: Sequence[float]
                             ) -> SwitchingTimeTranscription:
    """NLP in the arc durations (variable block ``durations``); path constraints ``path_<name>``.

    Built on MX: the unrolled RK4 graph stays small (one ODE call per stage), the variables are few.
    """
    n_arcs = len(problem.arcs)
    builder = NlpBuilder("MX")
    fixed = not isinstance(problem.final_time, (tuple, list))
    hi = float(problem.final_time if fixed else problem.final_time[1])
    durations = builder.variable("durations", n_arcs, lb=problem.min_duration, ub=hi,
                                 init=np.asarray(initial_durations, float))
    t, x, u = _integrate_arcs(problem, durations)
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
    builder.objective = problem.objective(x[:, -1], total)
    nlp = builder.build()
    trajectory = ca.Function("switching_trajectory", [durations], [t, x, u])
    return SwitchingTimeTranscription(problem=problem, nlp=nlp, trajectory=trajectory)
