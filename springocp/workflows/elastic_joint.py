"""Workflow of ``kind: elastic_joint``: max q̇(t_f) of an elastic / variable-stiffness joint.

problem -> :class:`springocp.model.elastic_joint.ElasticJoint` -> collocation or switching-time NLP ->
IPOPT -> :class:`springocp.report.Result` with the link speed, the speed gain q̇(t_f)/θ̇_max, the
switching times, the analytic comparisons of Haddadin et al. 2011 where they exist, arrays and figures.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from springocp.analysis import bang_bang as bb
from springocp.model.elastic_joint import (
    ElasticJoint,
    LinearSpring,
    PT1Motor,
    PT2Motor,
    QASpring,
    VariableLinearSpring,
    VelocitySource,
)
from springocp.report import Result
from springocp.report.figures import time_series_figure
from springocp.solve import NlpSolution, solve_nlp
from springocp.transcription.collocation import (
    OptimalControlProblem,
    build_collocation,
    switching_instants,
)
from springocp.transcription.switching_times import (
    Arc,
    SwitchingTimeProblem,
    build_switching_time_nlp,
)

# --------------------------------------------------------------------------------------------------
# problem -> model


def build_joint(problem) -> ElasticJoint:
    """The :class:`ElasticJoint` a problem file describes."""
    m, j = problem.motor, problem.joint
    motor = {
        "velocity_source": lambda: VelocitySource(),
        "pt1": lambda: PT1Motor(inertia=m.inertia, kp=m.kp),
        "pt2": lambda: PT2Motor(inertia=m.inertia, kp=m.kp, kd=m.kd, torque_feedback=m.torque_feedback,
                                torque_max=m.torque_max,
                                torque_smoothing=1e-3 * m.torque_max if m.torque_max else 0.0),
    }[m.model]()
    spring = {
        "linear": lambda: LinearSpring(j.stiffness),
        "variable_linear": lambda: VariableLinearSpring(j.stiffness_min, j.stiffness_max),
        "qa": lambda: QASpring(j.amplitude, j.rate, j.sigma_min, j.sigma_max, j.sigma),
    }[j.model]()
    # A fixed QA preset limits the deflection to σ (eq. 44); a σ control carries its own path limit.
    deflection_max = j.sigma if (j.model == "qa" and j.sigma is not None) else j.deflection_max
    vmin = m.velocity_min if m.velocity_min is not None else -m.velocity_max
    return ElasticJoint(problem.link.inertia, motor, spring, vmin, m.velocity_max, deflection_max)


def final_time_of(problem, joint: ElasticJoint) -> float | tuple[float, float]:
    """t_f, or (lo, hi) when free; ``half_periods`` k gives kπ/ω (Sec. 3)."""
    h = problem.horizon
    if h.half_periods is not None:
        return h.half_periods * np.pi / joint.eigenfrequency()
    if h.free:
        return (h.final_time_min, h.final_time_max)
    return h.final_time


def _objective(joint: ElasticJoint):
    iq = joint.index("q_dot")
    return lambda xf, tf: -xf[iq]  # max q̇(t_f) (eq. 4) as a minimization


def _path_constraints(joint: ElasticJoint) -> list:
    return [(c.name, c.function, c.lb, c.ub) for c in joint.path_constraints]


# --------------------------------------------------------------------------------------------------
# collocation


def _resonant_guess(joint: ElasticJoint, tf: float, t_mid: np.ndarray) -> np.ndarray:
    """Controls of the linear-case law (eq. 10) as a start: resonance at the small-deflection ω."""
    omega = np.sqrt(float(joint.outputs(np.zeros(joint.nx), _mid_controls(joint))[4]) / joint.link_inertia)
    u = np.tile(_mid_controls(joint).reshape(-1, 1), (1, t_mid.size))
    u[0] = bb.case_a_control(t_mid, tf, omega, joint.velocity_bounds[1])
    return u


def _mid_controls(joint: ElasticJoint) -> np.ndarray:
    lo, hi = joint.control_bounds
    mid = (lo + hi) / 2
    mid[0] = 0.0
    return mid


def solve_collocation(problem, joint: ElasticJoint):
    """Direct collocation of the problem; returns (collocation, solution)."""
    spec = problem.collocation
    tf = final_time_of(problem, joint)
    ocp = OptimalControlProblem(joint.ode, joint.initial_state, joint.control_bounds, tf, _objective(joint),
                                _path_constraints(joint))
    tf_guess = float(np.mean(tf)) if isinstance(tf, tuple) else float(tf)
    reduced = _reduced_guess(problem, joint) if spec.initial_guess == "switching_times" else None
    if reduced is not None and isinstance(tf, tuple):
        tf_guess = float(reduced.t[-1])
    t = np.linspace(0, tf_guess, spec.intervals + 1)
    t_mid = (t[:-1] + t[1:]) / 2
    if spec.initial_guess == "resonant":
        guess = _resonant_guess(joint, tf_guess, t_mid)
    elif reduced is not None:
        # the reduced solution's control on each collocation interval (held from its last RK4 node)
        idx = np.clip(np.searchsorted(reduced.t, t_mid) - 1, 0, reduced.u.shape[1] - 1)
        guess = reduced.u[:, idx]
    else:
        guess = np.tile(_mid_controls(joint).reshape(-1, 1), (1, spec.intervals))
    col = build_collocation(ocp, spec.intervals, spec.method, spec.degree, control_guess=guess,
                            final_time_guess=tf_guess)
    return col, solve_nlp(col.nlp, problem.solver)


def _reduced_guess(problem, joint: ElasticJoint):
    """Start collocation from the switching-time solution of the same file (``initial_guess:
    switching_times``): the reduced NLP has few variables and finds the bang-bang structure cheaply."""
    tr, sol = solve_switching_times(problem, joint)
    s = tr.sampled(sol.values["durations"])
    return Trajectory(s["t"], s["x"], s["u"])


@dataclass
class Trajectory:
    """Sampled solution: node times, states (nx × n), controls (nu × n, last repeated)."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray


def _collocation_trajectory(col, sol: NlpSolution) -> Trajectory:
    U = col.controls(sol)
    return Trajectory(col.node_times(sol), col.states(sol), np.hstack([U, U[:, -1:]]))


# --------------------------------------------------------------------------------------------------
# switching times


def _arc_control(joint: ElasticJoint, motor_level: str, stiffness_level: str | None) -> Arc:
    lo, hi = joint.control_bounds
    pick = {"max": 1, "min": 0}
    u = hi[0] if motor_level == "max" else lo[0]
    if stiffness_level is None:
        return Arc(control=lambda x: ca.DM([u]), label=motor_level)
    if stiffness_level == "eq47":
        spring = joint.spring

        def law(x):
            return ca.vertcat(u, bb.eq47_sigma(joint.deflection_expr(x), spring.sigma_min, spring.sigma_max))

        return Arc(control=law, label=f"{motor_level}/eq47")
    w = (lo, hi)[pick[stiffness_level]][1]
    return Arc(control=lambda x: ca.DM([u, w]), label=f"{motor_level}/{stiffness_level}")


def switching_arcs(problem, joint: ElasticJoint) -> list[Arc]:
    spec = problem.switching
    levels = spec.motor_levels()
    stiffness = spec.stiffness or [None] * len(levels)
    return [_arc_control(joint, m, s) for m, s in zip(levels, stiffness)]


def solve_switching_times(problem, joint: ElasticJoint):
    """The reduced NLP in the arc durations; returns (transcription, solution)."""
    spec = problem.switching
    tf = final_time_of(problem, joint)
    arcs = switching_arcs(problem, joint)
    total = float(np.mean(tf)) if isinstance(tf, tuple) else float(tf)
    durations = spec.durations or [total / len(arcs)] * len(arcs)
    stp = SwitchingTimeProblem(joint.ode, joint.initial_state, arcs, tf, _objective(joint),
                               _path_constraints(joint), steps_per_arc=spec.steps_per_arc)
    tr = build_switching_time_nlp(stp, durations)
    return tr, solve_nlp(tr.nlp, problem.solver)


# --------------------------------------------------------------------------------------------------
# analytic comparisons


def analytic_metrics(problem, joint: ElasticJoint, traj: Trajectory, switching: np.ndarray) -> dict:
    """The closed forms of Haddadin et al. 2011 that apply to this problem, beside the numbers."""
    out: dict = {}
    m, j, tf = problem.motor, problem.joint, float(traj.t[-1])
    qdot = float(traj.x[joint.index("q_dot"), -1])
    linear = j.model == "linear"
    no_limit = joint.deflection_max is None
    h = float(traj.t[1] - traj.t[0]) if problem.formulation == "collocation" else None
    if m.model == "velocity_source" and linear and no_limit and problem.horizon.half_periods:
        k = problem.horizon.half_periods
        exact = bb.case_a_optimum(k, m.velocity_max)
        out.update(analytic_link_velocity=exact, relative_error=abs(qdot - exact) / exact)
        out["analytic_switching_times"] = bb.case_a_switching_times(tf, joint.eigenfrequency()).tolist()
    if m.model == "velocity_source" and joint.deflection_max is not None and j.model != "qa":
        k_max = j.stiffness if linear else j.stiffness_max
        bound = bb.deflection_limited_bound(m.velocity_max, np.sqrt(k_max / joint.link_inertia),
                                            joint.deflection_max)
        out.update(deflection_limited_bound=bound, fraction_of_bound=qdot / bound)
    tt = np.linspace(0, tf, 20001)
    sf = None
    if linear and no_limit and m.model == "pt1":
        sf = bb.case_b_switching_function(tt, tf, j.stiffness, joint.link_inertia, m.kp, m.inertia)
    if linear and no_limit and m.model == "pt2" and not m.torque_feedback and m.torque_max is None:
        sf = bb.case_c_switching_function(tt, tf, j.stiffness, joint.link_inertia, m.kp, m.kd, m.inertia)
    if sf is not None:
        zeros = bb.zero_crossings(tt, sf)
        out["analytic_switching_times"] = zeros.tolist()
    if "analytic_switching_times" in out and len(out["analytic_switching_times"]) == len(switching):
        diff = np.abs(np.sort(switching) - np.sort(out["analytic_switching_times"]))
        out["switching_time_max_error"] = float(diff.max()) if diff.size else 0.0
        if h is not None:
            out["switching_time_max_error_intervals"] = float(diff.max() / h) if diff.size else 0.0
    return out


def costate_metrics(joint: ElasticJoint, col, sol: NlpSolution) -> tuple[dict, dict]:
    """Costates from the defect multipliers and the switching functions ∂H/∂u they imply."""
    lam = col.costates(sol)
    X, U = col.states(sol), col.controls(sol)
    xs = (X[:, :-1] + X[:, 1:]) / 2 if col.method == "hermite_simpson" else X[:, 1:]
    sf = bb.switching_functions(joint.ode, xs, U, lam[:, 1:])
    lo, hi = joint.control_bounds
    agreement = [bb.bang_bang_agreement(sf[i], U[i], lo[i], hi[i]) for i in range(joint.nu)]
    metrics = {"switching_function_agreement": dict(zip(joint.control_names, agreement))}
    arrays = {"costate_t": col.costate_times(sol), "costates": lam, "switching_functions": sf}
    return metrics, arrays


# --------------------------------------------------------------------------------------------------
# run


def run(problem) -> Result:
    """Solve an ``elastic_joint`` problem and collect metrics, arrays and figures."""
    joint = build_joint(problem)
    extra_metrics: dict = {}
    extra_arrays: dict = {}
    if problem.formulation == "collocation":
        col, sol = solve_collocation(problem, joint)
        traj = _collocation_trajectory(col, sol)
        if sol.success:
            extra_metrics, extra_arrays = costate_metrics(joint, col, sol)
        switching = switching_instants(traj.t, traj.u[0, :-1], threshold=float(np.mean(joint.velocity_bounds)))
    else:
        tr, sol = solve_switching_times(problem, joint)
        s = tr.sampled(sol.values["durations"])
        traj = Trajectory(s["t"], s["x"], s["u"])
        levels = problem.switching.motor_levels()
        boundaries = tr.switching_times(sol)
        # motor switching times: arc boundaries where the command level changes (stiffness may switch alone)
        switching = np.array([b for i, b in enumerate(boundaries) if levels[i] != levels[i + 1]])
        extra_metrics["arc_boundaries"] = boundaries.tolist()
        extra_metrics["arc_durations"] = np.atleast_1d(sol.values["durations"]).tolist()
    metrics = _metrics(problem, joint, traj, switching)
    metrics.update(extra_metrics)
    if sol.success:
        metrics.update(analytic_metrics(problem, joint, traj, switching))
    arrays = _arrays(joint, traj)
    arrays.update(extra_arrays)
    return Result(
        problem=problem.name or "elastic_joint", kind=problem.kind, formulation=problem.formulation,
        status=sol.status, success=sol.success, objective=sol.objective, iterations=sol.iterations,
        build_time_s=sol.build_time_s, solve_time_s=sol.solve_time_s, nlp=sol.sizes, metrics=metrics,
        arrays=arrays, figures=_figures(joint, arrays), message=sol.message, source=problem.source,
        details={"states": joint.state_names, "controls": joint.control_names,
                 "outputs": list(joint.output_names), "link_inertia_from_pinocchio": joint.link_inertia},
    )


def _metrics(problem, joint: ElasticJoint, traj: Trajectory, switching: np.ndarray) -> dict:
    qdot = float(traj.x[joint.index("q_dot"), -1])
    vmax = joint.velocity_bounds[1]
    y = np.asarray(joint.outputs.map(traj.t.size)(traj.x, traj.u))
    out = {
        "link_velocity_final": qdot,
        "speed_gain": qdot / vmax,
        "motor_velocity_max": vmax,
        "final_time": float(traj.t[-1]),
        "switching_times": np.atleast_1d(switching).tolist(),
        "deflection_max_reached": float(np.max(np.abs(y[0]))),
        "joint_torque_max": float(np.max(np.abs(y[1]))),
    }
    if joint.spring.controls:
        w = traj.u[1, :-1]
        lo, hi = joint.control_bounds
        out["stiffness_switching_times"] = switching_instants(traj.t, w, threshold=(lo[1] + hi[1]) / 2).tolist()
        out["stiffness_control_at_bounds"] = float(np.mean(
            np.minimum(np.abs(w - lo[1]), np.abs(w - hi[1])) <= 1e-3 * (hi[1] - lo[1])))
    return out


def _arrays(joint: ElasticJoint, traj: Trajectory) -> dict:
    y = np.asarray(joint.outputs.map(traj.t.size)(traj.x, traj.u))
    arrays = {"t": traj.t, "states": traj.x, "controls": traj.u}
    arrays.update({name: y[i] for i, name in enumerate(joint.output_names)})
    arrays["link_velocity"] = traj.x[joint.index("q_dot")]
    return arrays


def _figures(joint: ElasticJoint, arrays: dict) -> dict:
    t = arrays["t"]
    figs = {
        "link_velocity.png": lambda: time_series_figure(
            t, np.c_[arrays["link_velocity"], arrays["motor_velocity"]], ["q̇ (link)", "θ̇ (motor)"],
            "velocity [rad/s]", "Link and motor velocity"),
        "deflection.png": lambda: time_series_figure(t, arrays["deflection"], ["φ = θ − q"], "deflection [rad]",
                                                     "Elastic deflection"),
        "joint_torque.png": lambda: time_series_figure(t, arrays["joint_torque"], ["τ_J"], "torque [N m]",
                                                       "Elastic joint torque"),
        "controls.png": lambda: time_series_figure(t, arrays["controls"].T, joint.control_names, "control",
                                                   "Controls"),
    }
    if "costates" in arrays:
        # the adjoint solution of Fig. 3, read from the NLP multipliers
        figs["costates.png"] = lambda: time_series_figure(
            arrays["costate_t"], arrays["costates"].T, [f"λ_{k + 1} ({n})" for k, n in enumerate(joint.state_names)],
            "costate", "Costates from the defect multipliers")
    return figs
