"""The ``elastic_joint`` preset: Haddadin et al. 2011's max q̇(t_f) of one elastic / variable-stiffness joint.

The file expands into a ``kind: system`` problem (:meth:`ElasticJointProblem.expand`): a one-link
Pinocchio robot with one actuation chain. It is solved by :mod:`springocp.workflows.system`; this module
adds what is particular to the paper: the closed forms of its cases A–C beside the numbers, the speed
gain q̇(t_f)/θ̇_max and the costates read from the collocation multipliers (Fig. 3).
"""

from __future__ import annotations

import numpy as np

from springocp.analysis import bang_bang as bb
from springocp.model.system import System
from springocp.problem import validate_problem
from springocp.report import Result
from springocp.report.figures import time_series_figure
from springocp.solve import NlpSolution
from springocp.workflows import system as sw
from springocp.workflows.system import Trajectory


def expanded(problem):
    """The ``kind: system`` problem this preset stands for (validated)."""
    out = validate_problem(problem.expand(), source=problem.source or None)
    return out


def build_joint(problem) -> System:
    """The one-joint :class:`System` of an ``elastic_joint`` problem."""
    return sw.build_system(expanded(problem))


def solve_collocation(problem, joint: System):
    """Direct collocation of the preset; returns (collocation, solution)."""
    col, sol, _ = sw.solve_collocation(expanded(problem), joint)
    return col, sol


def solve_switching_times(problem, joint: System):
    """The switching-time NLP of the preset; returns (transcription, solution)."""
    return sw.solve_switching_times(expanded(problem), joint)


def final_time_of(problem, joint: System):
    return sw.final_time_of(expanded(problem), joint)


# --------------------------------------------------------------------------------------------------
# analytic comparisons


def analytic_metrics(problem, joint: System, traj: Trajectory, switching: np.ndarray) -> dict:
    """The closed forms of Haddadin et al. 2011 that apply to this problem, beside the numbers."""
    out: dict = {}
    m, j, tf = problem.motor, problem.joint, float(traj.t[-1])
    qdot = float(traj.x[joint.index("q_dot"), -1])
    linear = j.model == "linear"
    no_limit = joint.actuation[0].deflection_max is None
    h = float(traj.t[1] - traj.t[0]) if problem.formulation == "collocation" else None
    if m.model == "velocity_source" and linear and no_limit and problem.horizon.half_periods:
        k = problem.horizon.half_periods
        exact = bb.case_a_optimum(k, m.velocity_max, m.velocity_min)
        if exact is not None:
            out.update(analytic_link_velocity=exact, relative_error=abs(qdot - exact) / exact)
        if m.velocity_min is None or m.velocity_min == -m.velocity_max:
            out["analytic_switching_times"] = bb.case_a_switching_times(tf, joint.eigenfrequency()).tolist()
    if m.model == "velocity_source" and joint.actuation[0].deflection_max is not None and j.model != "qa":
        k_max = j.stiffness if linear else j.stiffness_max
        bound = bb.deflection_limited_bound(m.velocity_max, np.sqrt(k_max / joint.joint_inertia()),
                                            joint.actuation[0].deflection_max)
        out.update(deflection_limited_bound=bound, fraction_of_bound=qdot / bound)
    tt = np.linspace(0, tf, 20001)
    sf = None
    if linear and no_limit and m.model == "pt1":
        sf = bb.case_b_switching_function(tt, tf, j.stiffness, joint.joint_inertia(), m.kp, m.inertia)
    if linear and no_limit and m.model == "pt2" and not m.torque_feedback and m.torque_max is None:
        sf = bb.case_c_switching_function(tt, tf, j.stiffness, joint.joint_inertia(), m.kp, m.kd, m.inertia)
    if sf is not None:
        zeros = bb.zero_crossings(tt, sf)
        out["analytic_switching_times"] = zeros.tolist()
    if "analytic_switching_times" in out and len(out["analytic_switching_times"]) == len(switching):
        diff = np.abs(np.sort(switching) - np.sort(out["analytic_switching_times"]))
        out["switching_time_max_error"] = float(diff.max()) if diff.size else 0.0
        if h is not None:
            out["switching_time_max_error_intervals"] = float(diff.max() / h) if diff.size else 0.0
    return out


def costate_metrics(joint: System, col, sol: NlpSolution) -> tuple[dict, dict]:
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
    """Solve an ``elastic_joint`` problem as its ``system`` expansion, with the paper's comparisons."""
    system_problem = expanded(problem)
    joint = sw.build_system(system_problem)
    solved = sw.solve(system_problem, joint)
    traj, sol = solved.trajectory, solved.solution
    metrics = sw.system_metrics(system_problem, joint, solved)
    vmax = joint.actuation[0].command_bounds[1]
    metrics.update(speed_gain=metrics["link_velocity_final"] / vmax, motor_velocity_max=vmax)
    metrics.update(solved.metrics)
    arrays = sw.system_arrays(joint, traj)
    if solved.collocation is not None and sol.success:
        extra_metrics, extra_arrays = costate_metrics(joint, solved.collocation, sol)
        metrics.update(extra_metrics)
        arrays.update(extra_arrays)
    if sol.success:
        metrics.update(analytic_metrics(problem, joint, traj, solved.switching))
    figures = sw.system_figures(joint, arrays)
    if "costates" in arrays:
        # the adjoint solution of Fig. 3, read from the NLP multipliers
        figures["costates.png"] = lambda: time_series_figure(
            arrays["costate_t"], arrays["costates"].T,
            [f"λ_{k + 1} ({n})" for k, n in enumerate(joint.state_names)], "costate",
            "Costates from the defect multipliers", panels=True)
    result = sw.build_result(problem, joint, solved, metrics, arrays, figures, problem.kind, problem.formulation)
    result.details["link_inertia_from_pinocchio"] = joint.joint_inertia()
    result.details["expanded_kind"] = "system"
    return result
