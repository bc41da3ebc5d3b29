"""Workflow of ``kind: multibody_trajectory``: Hermite trajectory (+ parallel springs) -> one NLP -> IPOPT.

The NLP (Schmit & Okada 2013, sections 3–4):
  variables  X: node positions and scaled velocities of every joint (eqs. 30–36); in the ``joint``
             formulation also the spring parameters Y (eqs. 15–29)
  objective  ½ Σ_k ω_k Σ_i c_i (u₀_i − w_i(q_i))² + ½ Σ_i yᵢᵀ(λ_iΓ_i + ε_iI)yᵢ  at Gauss–Legendre points,
             u₀ from the Pinocchio model (RNEA); ``reduced``: Y = Y*(X) in closed form (eq. 44 / 84)
  constraints periodicity, boundary states, exact rest windows (frame stops), joint/spring ranges,
             velocity and torque limits at the quadrature points, stiffness −w'(q̄) ≥ d (eq. 63)
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from springocp.model.drives import DCMotor, Drive, Transmission
from springocp.model.robot import ChainBody, ChainFrame, ChainJoint, Robot
from springocp.model.springs import SpringBasis, make_spring_basis
from springocp.problem.errors import ProblemError
from springocp.problem.multibody_trajectory import MultibodyTrajectoryProblem
from springocp.report.result import Result
from springocp.solve.nlp import NlpBuilder, NlpProblem, NlpSolution, solve_nlp
from springocp.transcription.hermite_trajectory import HermiteTimeGrid, interleave, smoothstep_nodes
from springocp.transcription.spring_elimination import (
    closed_form_spring,
    spring_normal_equations,
    spring_qp_active_set,
)

#: Gauss–Legendre points per interval used for the reported (1/T)∫|u|dt (|u| is not polynomial).
REPORT_POINTS = 16


# --- model --------------------------------------------------------------------------------------------
def drive_model(spec) -> Drive:
    """The :class:`Drive` of a ``drive:`` block (motor, transmission, smoothing)."""
    m, t = spec.motor, spec.transmission
    return Drive(DCMotor(m.torque_constant, m.resistance, m.no_load_current, m.rotor_inertia),
                 Transmission(t.ratio, t.eta_forward, t.eta_backward, t.inertia), spec.power_smoothing,
                 spec.velocity_smoothing)


def with_drive_armature(robot: Robot, drives: dict) -> Robot:
    """The robot with each drive's reflected inertia (J_m + J_t) n² as its joint's armature."""
    armature = {joint: drive_model(spec).armature for joint, spec in drives.items() if spec.armature}
    return robot.with_armature(armature) if armature else robot


def build_robot(problem: MultibodyTrajectoryProblem) -> Robot:
    """The Pinocchio model of the problem's robot (chain written in the file, or URDF), with the
    armature of its drives."""
    return with_drive_armature(_robot_from_spec(problem), getattr(problem, "drives", {}))


def _robot_from_spec(problem) -> Robot:
    spec = problem.robot
    if spec.urdf is not None:
        return Robot.from_urdf(problem.resolve_path(spec.urdf), gravity=spec.gravity)
    joints = []
    for j in spec.chain.joints:
        lo, hi = j.limits.position or (-np.inf, np.inf)
        body = ChainBody(j.body.mass, tuple(j.body.com), np.asarray(j.body.inertia)) if j.body else None
        joints.append(ChainJoint(j.name, j.type, tuple(j.axis), tuple(j.placement.xyz), tuple(j.placement.rpy),
                                 body, j.parent, lo, hi, j.limits.velocity or np.inf, j.limits.effort or np.inf))
    frames = [ChainFrame(f.name, f.parent, tuple(f.placement.xyz), tuple(f.placement.rpy))
              for f in spec.chain.frames]
    return Robot.from_chain(joints, frames, gravity=spec.gravity, name=problem.name or "chain")


@dataclass
class JointSpring:
    """The spring of one joint as the NLP sees it."""

    joint: int
    name: str
    basis: SpringBasis
    gram: np.ndarray  # λ Γ + ε I
    theta: np.ndarray  # (n_params, m) stiffness rows ψ'(q̄) (eq. 71)
    d: np.ndarray  # (m,) minimum stiffnesses (eq. 72)
    positions: np.ndarray  # q̄ of the constraints


def build_springs(problem: MultibodyTrajectoryProblem, robot: Robot) -> list[JointSpring]:
    out = []
    names = robot.joint_names
    for k, spec in enumerate(problem.springs):
        if spec.type == "none":
            continue
        if spec.joint not in names:
            raise ProblemError(f"springs[{k}].joint", f"unknown joint {spec.joint!r}")
        lo, hi = problem.spring_range(spec)
        basis = make_spring_basis(spec.type, lo, hi, intervals=spec.intervals, order=spec.order)
        ridge = spec.regularization * problem.horizon  # K ~ ∫ψψᵀdt ≤ T: the ridge is relative to it
        gram = spec.curvature_weight * basis.curvature_gram() + ridge * np.eye(basis.n_params)
        qbar = np.array([c.position for c in spec.stiffness_constraints], float)
        theta = basis.evaluate(qbar, 1).T if qbar.size else np.zeros((basis.n_params, 0))
        d = np.array([c.min_stiffness for c in spec.stiffness_constraints], float)
        out.append(JointSpring(names.index(spec.joint), spec.joint, basis, gram, theta, d, qbar))
    return out


# --- initial guess -------------------------------------------------------------------------------------
def _inverse_kinematics(robot: Robot, frame: str, target, seed, lo, hi, key: str, tries: int = 24) -> np.ndarray:
    """Joint vector closest to ``seed`` that puts ``frame`` at ``target`` within the joint limits.

    A local solve from ``seed`` first, then from seeded random configurations (deterministic), keeping
    the reachable solution nearest to ``seed`` (so consecutive stops stay on one IK branch if they can).
    """
    q = ca.SX.sym("q", robot.nq)
    s = ca.SX.sym("s", robot.nq)
    p = robot.frame_position(frame)(q)
    solver = ca.nlpsol("ik", "ipopt", {"x": q, "p": s, "f": ca.sumsqr(q - s), "g": p - ca.DM(target)},
                       {"ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12, "max_iter": 200},
                        "print_time": False})
    lbx = np.where(np.isfinite(lo), lo + 1e-6, -1e3)
    ubx = np.where(np.isfinite(hi), hi - 1e-6, 1e3)
    rng = np.random.default_rng(0)
    box_lo, box_hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    best, status = None, "not attempted"
    for attempt in range(tries):
        start = np.clip(seed, lbx, ubx) if attempt == 0 else rng.uniform(box_lo, box_hi)
        sol = solver(x0=start, p=np.clip(seed, lbx, ubx), lbx=lbx, ubx=ubx, lbg=0, ubg=0)
        status = solver.stats()["return_status"]
        if solver.stats()["success"]:
            qs = np.asarray(sol["x"]).ravel()
            if best is None or np.linalg.norm(qs - seed) < np.linalg.norm(best - seed):
                best = qs
            if attempt == 0:
                break
    if best is None:
        raise ProblemError(key, f"not reachable by frame {frame!r} within the joint limits "
                                f"(inverse kinematics from {tries} starts: {status})")
    return best


def initial_trajectory(problem: MultibodyTrajectoryProblem, robot: Robot, grid: HermiteTimeGrid,
                       lo: np.ndarray, hi: np.ndarray):
    """Node positions and scaled velocities of the documented start trajectory (see ``InitialGuess``)."""
    guess = problem.trajectory.initial_guess
    cons = problem.constraints
    finite = np.isfinite(lo) & np.isfinite(hi)
    mid = np.where(finite, (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)) / 2, 0.0)
    seed = np.asarray(guess.seed, float) if guess.seed is not None else mid
    keyframes: list[tuple[float, float, np.ndarray]] = []
    if guess.method == "waypoints" and cons.frame_stops:
        order = sorted(range(len(cons.frame_stops)), key=lambda k: cons.frame_stops[k].span[0])
        current = seed
        for k in order:
            stop = cons.frame_stops[k]
            if guess.configurations is not None:
                q = np.asarray(guess.configurations[k], float)
            else:
                q = _inverse_kinematics(robot, stop.frame, stop.position, current, lo, hi,
                                        f"constraints.frame_stops[{k}].position")
            keyframes.append((*stop.span, q))
            current = q
    elif cons.initial_state.q is not None:
        keyframes.append((0.0, 0.0, np.asarray(cons.initial_state.q, float)))
        if cons.final_state.q is not None:
            keyframes.append((problem.horizon, problem.horizon, np.asarray(cons.final_state.q, float)))
    if not keyframes:
        keyframes.append((0.0, 0.0, seed))
    if cons.periodic and keyframes[0][0] <= 1e-12 and keyframes[-1][1] < problem.horizon - 1e-12:
        keyframes.append((problem.horizon, problem.horizon, keyframes[0][2]))
    return smoothstep_nodes(grid, keyframes)


# --- NLP -----------------------------------------------------------------------------------------------
@dataclass
class TrajectoryNlp:
    nlp: NlpProblem
    spring_params: list  # per spring: y_i as an expression of nlp.x (a variable block, or y_i*(X))
    active: list[np.ndarray]


def _quadrature_expressions(robot: Robot, grid: HermiteTimeGrid, X, V, points: int | None = None):
    g = grid if points is None else HermiteTimeGrid(grid.horizon, grid.intervals, points)
    t, w = g.quadrature()
    Y = interleave(X, V)
    # sparsify: each time sample touches 4 node values; a dense DM would couple every node to every
    # sample in the graph and fill the Jacobian and Hessian sparsity patterns with structural zeros.
    Q, QD, QDD = (Y @ ca.sparsify(ca.DM(grid.basis(t, d).T)) for d in (0, 1, 2))
    U0 = robot.inverse_dynamics.map(t.size)(Q, QD, QDD)
    return t, w, Q, QD, U0


def build_trajectory_nlp(problem: MultibodyTrajectoryProblem, robot: Robot, grid: HermiteTimeGrid,
                         springs: list[JointSpring], x_init: np.ndarray, v_init: np.ndarray,
                         formulation: str, active: list[np.ndarray] | None = None) -> TrajectoryNlp:
    """The NLP of the chosen formulation, one SX graph.

    ``joint``: Y are variables, stiffness bounds are linear rows. ``reduced``: the same objective and
    constraints with Y replaced by the expression Y*(X) (eq. 44, or eqs. 84–85 for the active set), so
    both formulations share their minimizers in X by construction.
    """
    nq, N = robot.nq, grid.intervals
    active = active or [np.zeros(s.d.size, bool) for s in springs]
    builder = NlpBuilder(problem.solver.graph)
    lo, hi = position_bounds(problem, robot, springs)
    if problem.trajectory.fixed:
        X, V = ca.DM(x_init), ca.DM(v_init)
    else:
        X = builder.variable("positions", nq, N + 1, lb=np.repeat(lo[:, None], N + 1, 1),
                             ub=np.repeat(hi[:, None], N + 1, 1), init=x_init)
        V = builder.variable("scaled_velocities", nq, N + 1, init=v_init)
    t, w, Q, QD, U0 = _quadrature_expressions(robot, grid, X, V)
    c = np.asarray(problem.cost.weights or np.ones(nq), float)
    Wt = ca.DM(w).T
    U = U0
    params, objective_extra = [], 0
    for s, act in zip(springs, active):
        psi = ca.Function("psi", [q := ca.SX.sym("q")], [s.basis.evaluate(q)]).map(t.size)(Q[s.joint, :])
        if formulation == "joint":
            y = builder.variable(f"spring_{s.name}", s.basis.n_params)
            if s.d.size:
                builder.constraint(f"stiffness_{s.name}", -ca.DM(s.theta).T @ y, lb=s.d, ub=np.inf)
        else:
            A, Z, _ = spring_normal_equations(psi, U0[s.joint, :].T, c[s.joint] * w, s.gram)
            y, _ = closed_form_spring(A, Z, s.theta, s.d, act, bandwidth=s.basis.bandwidth)
        wq = (psi.T @ y).T
        U = ca.vertcat(*[U[i, :] - wq if i == s.joint else U[i, :] for i in range(nq)])
        objective_extra += 0.5 * ca.dot(y, ca.DM(s.gram) @ y)
        params.append(y)
    if problem.cost.type == "electrical_energy":
        power = electrical_power(problem, robot, U, QD)
        builder.objective = problem.cost.weight * ca.sum2(power * Wt) + objective_extra
    else:
        builder.objective = 0.5 * ca.sum2(ca.sum1(ca.DM(c) * U**2) * Wt) + objective_extra
    _add_motion_constraints(builder, problem, robot, grid, X, V, Q, QD, U, lo, hi)
    return TrajectoryNlp(builder.build(), params, active)


def electrical_power(problem, robot: Robot, U, QD):
    """Σ_i P_el,i at each sample: the motors' electrical power for joint torques U and velocities QD
    (rows per joint; van der Spaa et al. 2019, eqs. 6–7, through :class:`Drive`)."""
    total = 0
    for i, name in enumerate(robot.joint_names):
        total = total + drive_model(problem.drives[name]).electrical_power(U[i, :], QD[i, :])
    return total


def position_bounds(problem: MultibodyTrajectoryProblem, robot: Robot, springs: list[JointSpring]):
    """Joint limits (if used) intersected with the spring ranges: the motion stays where w is defined."""
    lo, hi = robot.position_limits
    lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    if not problem.constraints.use_joint_limits:
        lo[:], hi[:] = -np.inf, np.inf
    big = 1e9  # Pinocchio stores "no limit" as ±max float
    lo[lo < -big], hi[hi > big] = -np.inf, np.inf
    for s in springs:
        lo[s.joint] = max(lo[s.joint], s.basis.lo)
        hi[s.joint] = min(hi[s.joint], s.basis.hi)
    return lo, hi


def _add_motion_constraints(builder, problem, robot, grid, X, V, Q, QD, U, lo, hi) -> None:
    cons, dt = problem.constraints, grid.dt
    if problem.trajectory.fixed:
        return
    N = grid.intervals
    if cons.periodic:
        builder.constraint("periodic_positions", X[:, N] - X[:, 0])
        builder.constraint("periodic_velocities", V[:, N] - V[:, 0])
    for side, k in (("initial_state", 0), ("final_state", N)):
        state = getattr(cons, side)
        if state.q is not None:
            builder.constraint(f"{side}_q", X[:, k] - ca.DM(state.q))
        if state.qd is not None:
            builder.constraint(f"{side}_qd", V[:, k] - ca.DM(state.qd) * dt)
    windows = [(stop.span, stop) for stop in cons.frame_stops] + [(tuple(w), None) for w in cons.rest_windows]
    for n, ((t0, t1), stop) in enumerate(windows):
        k0, k1 = grid.node_index(t0), grid.node_index(t1)
        if stop is not None:
            builder.constraint(f"stop{n}_position", robot.frame_position(stop.frame)(X[:, k0]) - ca.DM(stop.position))
        builder.constraint(f"stop{n}_hold", ca.vertcat(*[X[:, k] - X[:, k0] for k in range(k0 + 1, k1 + 1)]))
        builder.constraint(f"stop{n}_rest", V[:, k0 : k1 + 1])
    finite = np.isfinite(lo) | np.isfinite(hi)
    if finite.any():
        idx = np.flatnonzero(finite)
        builder.constraint("path_positions", Q[idx.tolist(), :],
                           lb=np.repeat(lo[idx][:, None], Q.shape[1], 1).ravel(order="F"),
                           ub=np.repeat(hi[idx][:, None], Q.shape[1], 1).ravel(order="F"))
    if cons.velocity_limit is not None:
        vmax = np.repeat(np.asarray(cons.velocity_limit)[:, None], QD.shape[1], 1).ravel(order="F")
        builder.constraint("path_velocities", QD, lb=-vmax, ub=vmax)
    if cons.torque_limit is not None:
        umax = np.repeat(np.asarray(cons.torque_limit)[:, None], U.shape[1], 1).ravel(order="F")
        builder.constraint("path_torques", U, lb=-umax, ub=umax)


# --- numeric evaluation --------------------------------------------------------------------------------
def motion_samples(robot: Robot, grid: HermiteTimeGrid, x: np.ndarray, v: np.ndarray, points: int | None = None):
    """Numeric t, ω, q, q̇, u₀ at the (``points``-point) Gauss–Legendre nodes of a node trajectory."""
    t, w, Q, QD, U0 = _quadrature_expressions(robot, grid, ca.DM(x), ca.DM(v), points)
    return t, w, np.asarray(ca.evalf(Q)), np.asarray(ca.evalf(QD)), np.asarray(ca.evalf(U0))


def optimal_springs(problem, robot, grid, springs, x, v, max_enumerated: int = 12):
    """Closed-form optimal spring parameters for a fixed trajectory, with active sets (eqs. 44, 80–88)."""
    t, w, Q, _, U0 = motion_samples(robot, grid, x, v)
    c = np.asarray(problem.cost.weights or np.ones(robot.nq), float)
    out = []
    for s in springs:
        A, Z, _ = spring_normal_equations(s.basis.evaluate(Q[s.joint]).T, U0[s.joint], c[s.joint] * w, s.gram)
        out.append(spring_qp_active_set(A, Z, s.theta, s.d, max_enumerated))
    return out


def unvisited_intervals(s: JointSpring, q: np.ndarray) -> list[int]:
    """Spring intervals (hermite, nodal) with no quadrature point: K is singular there (footnote 3)."""
    if s.basis.kind not in ("hermite", "nodal"):
        return []
    h = (s.basis.hi - s.basis.lo) / s.basis.intervals
    hit = np.clip(np.floor((q - s.basis.lo) / h), 0, s.basis.intervals - 1).astype(int)
    return sorted(set(range(s.basis.intervals)) - set(hit.tolist()))


# --- run -----------------------------------------------------------------------------------------------
def _solve_once(problem, robot, grid, springs, x0, v0, formulation, active, y_init=None, multipliers=None):
    nlp_def = build_trajectory_nlp(problem, robot, grid, springs, x0, v0, formulation, active)
    nlp = nlp_def.nlp
    start = {}
    if not problem.trajectory.fixed:
        start = {"positions": x0, "scaled_velocities": v0}
    if formulation == "joint" and y_init is not None:
        start.update({f"spring_{s.name}": y for s, y in zip(springs, y_init)})
    sol = solve_nlp(nlp, problem.solver, x0=nlp.pack(start) if start else None, multipliers=multipliers)
    return nlp_def, nlp, sol


def run(problem: MultibodyTrajectoryProblem, x0: np.ndarray | None = None, v0: np.ndarray | None = None,
        y0: list[np.ndarray] | None = None, warm_start=None) -> Result:
    """Solve the problem; ``x0``/``v0`` (nodes) and ``y0`` (spring parameters) override the start.

    ``warm_start``: a previous :class:`Result` of the same problem (either formulation) whose point and
    constraint multipliers start IPOPT (a primal-dual warm start; blocks matched by name).
    """
    multipliers = None
    if warm_start is not None:
        d = warm_start.details
        x0, v0 = np.asarray(d["node_positions"]), np.asarray(d["node_scaled_velocities"])
        y0 = [np.asarray(s["parameters"]) for s in d["springs"].values()]
        multipliers = d.get("multipliers")
    t_build = time.perf_counter()
    robot = build_robot(problem)
    grid = HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
    springs = build_springs(problem, robot)
    lo, hi = position_bounds(problem, robot, springs)
    if x0 is None or v0 is None:
        x0, v0 = initial_trajectory(problem, robot, grid, lo, hi)
    formulation = problem.formulation
    warnings = []
    start_q = motion_samples(robot, grid, x0, v0)[2]
    for s in springs:
        gaps = unvisited_intervals(s, start_q[s.joint])
        if gaps:
            warnings.append(f"spring on {s.name}: the initial trajectory never visits intervals {gaps}; "
                            f"the ridge (regularization) and λ define the spring there")
    qp0 = optimal_springs(problem, robot, grid, springs, x0, v0, problem.active_set.max_enumerated)
    active = [a for _, _, a in qp0]
    y_init = y0 if y0 is not None else [y for y, _, _ in qp0]
    setup_time = time.perf_counter() - t_build
    rounds = 0
    total_iter, total_build, total_solve = 0, setup_time, 0.0
    if problem.trajectory.fixed and formulation == "reduced":
        # Nothing left for IPOPT: the closed form is the optimum (Table 2, "initial trajectory").
        return _closed_form_result(problem, robot, grid, springs, x0, v0, qp0, setup_time, warnings)
    while True:
        rounds += 1
        nlp_def, nlp, sol = _solve_once(problem, robot, grid, springs, x0, v0, formulation, active, y_init,
                                        multipliers if rounds == 1 else None)
        total_iter += max(sol.iterations, 0)
        total_build += sol.build_time_s
        total_solve += sol.solve_time_s
        x_opt, v_opt = _nodes(problem, sol, x0, v0)
        if formulation == "joint" or not any(s.d.size for s in springs) or not sol.success:
            break
        qp = optimal_springs(problem, robot, grid, springs, x_opt, v_opt, problem.active_set.max_enumerated)
        new_active = [a for _, _, a in qp]
        if all(np.array_equal(a, b) for a, b in zip(active, new_active)) or rounds >= problem.active_set.max_rounds:
            if not all(np.array_equal(a, b) for a, b in zip(active, new_active)):
                warnings.append(f"active set still changing after {rounds} rounds")
            break
        active, x0, v0 = new_active, x_opt, v_opt
    y_opt = _spring_values(nlp_def, sol)
    result = _make_result(problem, robot, grid, springs, x_opt, v_opt, y_opt, sol, formulation, warnings)
    result.iterations, result.build_time_s, result.solve_time_s = total_iter, total_build, total_solve
    result.details["active_set_rounds"] = rounds
    result.details["multipliers"] = {"x": sol.bound_multipliers, "g": sol.multipliers}
    return result


def _nodes(problem, sol: NlpSolution, x0, v0):
    if problem.trajectory.fixed:
        return np.asarray(x0), np.asarray(v0)
    return (np.atleast_2d(sol.values["positions"]).reshape(x0.shape),
            np.atleast_2d(sol.values["scaled_velocities"]).reshape(v0.shape))


def _spring_values(nlp_def: TrajectoryNlp, sol: NlpSolution) -> list[np.ndarray]:
    """Spring parameters at the solution: NLP variables (joint) or Y*(X) evaluated (reduced)."""
    x_sym = nlp_def.nlp.x
    out = []
    for y in nlp_def.spring_params:
        f = ca.Function("y", [x_sym], [y])
        out.append(np.asarray(f(sol.x)).ravel())
    return out


def _closed_form_result(problem, robot, grid, springs, x, v, qp, setup_time, warnings) -> Result:
    y = [yy for yy, _, _ in qp]
    t, w, Q, _, U0 = motion_samples(robot, grid, x, v)
    c = np.asarray(problem.cost.weights or np.ones(robot.nq), float)
    U = U0.copy()
    extra = 0.0
    for s, ys in zip(springs, y):
        U[s.joint] -= s.basis.values(ys, Q[s.joint])
        extra += 0.5 * ys @ s.gram @ ys
    objective = float(0.5 * np.sum((c[:, None] * U**2) * w[None, :]) + extra)
    sol = NlpSolution(status="closed_form", success=True, objective=objective, x=np.zeros(0), lam_g=np.zeros(0),
                      lam_x=np.zeros(0), g=np.zeros(0), iterations=0, build_time_s=setup_time, solve_time_s=0.0,
                      sizes={"variables": 0, "constraints": 0, "jacobian_nonzeros": 0, "hessian_nonzeros": 0})
    return _make_result(problem, robot, grid, springs, x, v, y, sol, "reduced", warnings)


def _make_result(problem, robot, grid, springs, x, v, y, sol: NlpSolution, formulation, warnings) -> Result:
    nq, T = robot.nq, problem.horizon
    names = robot.joint_names
    c = np.asarray(problem.cost.weights or np.ones(nq), float)
    # cost terms at the problem's own quadrature (what the NLP minimized)
    t, w, Q, QD, U0 = motion_samples(robot, grid, x, v)
    W = np.zeros_like(U0)
    for s, ys in zip(springs, y):
        W[s.joint] = s.basis.values(ys, Q[s.joint])
    cost_actuator = float(0.5 * np.sum(c[:, None] * (U0 - W) ** 2 * w))
    cost_no_spring = float(0.5 * np.sum(c[:, None] * U0**2 * w))
    # (1/T)∫|u_i|dt with a finer rule (|u| has kinks), the figure of Table 2
    tf, wf, Qf, QDf, U0f = motion_samples(robot, grid, x, v, REPORT_POINTS)
    Wf = np.zeros_like(U0f)
    for s, ys in zip(springs, y):
        Wf[s.joint] = s.basis.values(ys, Qf[s.joint])
    mean_abs = (np.abs(U0f - Wf) @ wf) / T
    mean_abs0 = (np.abs(U0f) @ wf) / T
    for s in springs:
        gaps = unvisited_intervals(s, Q[s.joint])
        if gaps:
            warnings.append(f"spring on {s.name}: the optimal trajectory never visits intervals {gaps}")
    spring_report = {}
    for s, ys in zip(springs, y):
        entry = {"type": s.basis.kind, "range": [s.basis.lo, s.basis.hi], "parameters": ys,
                 "nodes": s.basis.nodes, "curvature": float(ys @ s.basis.curvature_gram() @ ys)}
        if s.d.size:
            stiffness = -(s.theta.T @ ys)
            entry["stiffness_constraints"] = [
                {"position": float(p), "min_stiffness": float(d), "stiffness": float(k),
                 "active": bool(abs(k - d) <= 1e-6 * max(1.0, abs(d))), "satisfied": bool(k >= d - 1e-7)}
                for p, d, k in zip(s.positions, s.d, stiffness)]
        spring_report[s.name] = entry
    metrics = {
        "cost_actuator": cost_actuator,
        "cost_no_spring": cost_no_spring,
        "mean_abs_torque": mean_abs.tolist(),
        "mean_abs_torque_no_spring": mean_abs0.tolist(),
        "peak_abs_torque": np.abs(U0f - Wf).max(axis=1).tolist(),
        "joint_names": names,
    }
    if problem.drives and set(problem.drives) == set(names):
        metrics.update(_drive_energies(problem, names, U0 - W, QD, w, U0f - Wf, QDf, wf))
    arrays = _dense_arrays(problem, robot, grid, springs, x, v, y)
    result = Result(
        problem=problem.name or "multibody_trajectory", kind=problem.kind, formulation=formulation,
        status=sol.status, success=sol.success, objective=sol.objective, iterations=sol.iterations,
        build_time_s=sol.build_time_s, solve_time_s=sol.solve_time_s, nlp=sol.sizes, metrics=metrics,
        arrays=arrays, message="; ".join(warnings) if warnings else sol.message, source=problem.source,
        details={"springs": spring_report, "warnings": warnings, "node_positions": x,
                 "node_scaled_velocities": v, "fixed_trajectory": problem.trajectory.fixed},
    )
    result.figures = _figures(problem, robot, springs, arrays)
    return result


def _drive_energies(problem, names, U, QD, w, U_fine, QD_fine, w_fine) -> dict:
    """The drives' energy: as minimized (smoothed switches, the NLP's quadrature) and re-evaluated with the
    exact switches of eq. (6) and σ(q̇) on the finer rule (the switches make the integrand discontinuous)."""
    drives = [drive_model(problem.drives[n]) for n in names]
    exact = [Drive(d.motor, d.transmission) for d in drives]
    per_joint = [float(d.electrical_power(U[i], QD[i]) @ w) for i, d in enumerate(drives)]
    per_joint_exact = [float(d.electrical_power(U_fine[i], QD_fine[i]) @ w_fine) for i, d in enumerate(exact)]
    joule = [float(d.joule_power(U_fine[i], QD_fine[i]) @ w_fine) for i, d in enumerate(exact)]
    return {"electrical_energy": float(sum(per_joint)), "electrical_energy_per_joint": per_joint,
            "electrical_energy_exact": float(sum(per_joint_exact)),
            "electrical_energy_exact_per_joint": per_joint_exact,
            "joule_heat": float(sum(joule)), "joule_heat_per_joint": joule}


def _dense_arrays(problem, robot, grid, springs, x, v, y) -> dict[str, np.ndarray]:
    n = problem.trajectory.samples_per_interval * grid.intervals
    t = np.linspace(0.0, problem.horizon, n + 1)
    Yn = interleave(x, v)
    q, qd, qdd = (Yn @ grid.basis(t, d).T for d in (0, 1, 2))
    u0 = np.asarray(robot.inverse_dynamics.map(t.size)(q, qd, qdd))
    w = np.zeros_like(u0)
    arrays = {"t": t, "q": q.T, "qd": qd.T, "qdd": qdd.T, "u0": u0.T, "t_nodes": grid.node_times,
              "q_nodes": x.T}
    for s, ys in zip(springs, y):
        w[s.joint] = s.basis.values(ys, q[s.joint])
        qs = np.linspace(s.basis.lo, s.basis.hi, 201)
        arrays[f"spring_{s.name}_q"] = qs
        arrays[f"spring_{s.name}_w"] = s.basis.values(ys, qs)
        arrays[f"spring_{s.name}_params"] = ys
    arrays["w"] = w.T
    arrays["u"] = (u0 - w).T
    for stop in problem.constraints.frame_stops[:1]:
        f = robot.frame_position(stop.frame).map(t.size)
        arrays["frame_path"] = np.asarray(f(q)).T
        arrays["frame_path_name"] = np.array(stop.frame)
    return arrays


def _figures(problem, robot, springs, arrays) -> dict:
    from springocp.report.figures import spring_profiles_figure, time_series_figure

    names = robot.joint_names
    spans = [stop.span for stop in problem.constraints.frame_stops]
    figs = {
        "joint_positions.png": lambda: time_series_figure(arrays["t"], arrays["q"], names, "q", "Joint positions",
                                                          spans),
        "joint_velocities.png": lambda: time_series_figure(arrays["t"], arrays["qd"], names, "q̇", "Joint velocities",
                                                           spans),
        "joint_torques.png": lambda: time_series_figure(
            arrays["t"], np.hstack([arrays["u"], arrays["u0"]]),
            [f"u {n}" for n in names] + [f"u₀ {n} (no spring)" for n in names], "torque", "Actuator torques", spans),
    }
    if springs:
        figs["spring_profiles.png"] = lambda: spring_profiles_figure(
            [(s.name, arrays[f"spring_{s.name}_q"], arrays[f"spring_{s.name}_w"], s.basis.nodes) for s in springs])
    return figs
