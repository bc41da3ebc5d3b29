"""The motion constraints of a ``kind: system`` problem under collocation: ``constraints.periodic``,
``initial_state``, ``final_state``, ``frame_stops`` and ``rest_windows`` — the fields Hermite time has —
as the point constraints, periodic rows, initial bounds and terminal rows of an
:class:`springocp.transcription.collocation.OptimalControlProblem`, and a start through the stops.

They mean what they mean under Hermite time, so one file solves under both (issue 19, the dymos test):

* once a file states any of them, x(0) is free (but for what ``initial_state`` fixes) instead of at rest at
  ``phases[0].initial_q`` (the schema refuses the two together);
* a frame stop puts the frame at its pose (:func:`springocp.workflows.multibody_trajectory.stop_equations`)
  at the window's start and holds every joint at rest over the window: q̇ = 0 at the window's ends and at
  every node inside it. On a Hermite–Simpson interval with q̇_k = q̇_{k+1} = 0 the defect's position rows
  read q_{k+1} − q_k = (2h/3) q̇_m with q̇_m = h/8 (q̈_k − q̈_{k+1}) (the midpoint state), whose solution
  near rest is q_{k+1} = q_k: the rest is exact where the window is on nodes, as Hermite time's (q̇_m = 0
  is implied, and asking it too would make the constraints rank-deficient: measured, IPOPT then stalls);
  an instant ``time: t`` is the pose and q̇ = 0 at t. A window or instant anywhere in time is taken on
  the interpolant (``point_locations``);
* ``rest_windows`` hold the joints at rest the same way, anywhere;
* ``periodic``: every actuator state, q and q̇ equal at both ends (design parameters are constant).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from springocp.model.system import System
from springocp.problem import ProblemError
from springocp.problem.multibody_trajectory import Constraints, per_joint
from springocp.problem.system import MOTION_FIELDS
from springocp.transcription.hermite_trajectory import HermiteTimeGrid
from springocp.workflows import multibody_trajectory as mt


def stated_motion_fields(constraints: Constraints | None) -> list[str]:
    """The motion fields a ``constraints`` block states (differs from the default: a stored result's
    problem is a full dump)."""
    if constraints is None:
        return []
    default = Constraints()
    return [f for f in MOTION_FIELDS if getattr(constraints, f) != getattr(default, f)]


@dataclass
class MotionConstraints:
    """What the motion fields add to the collocation OCP (on the state of size ``nx`` + the running cost)."""

    point: list = field(default_factory=list)  # (name, function(x), lb, ub, times)
    periodic: np.ndarray | None = None
    initial_bounds: tuple[np.ndarray, np.ndarray] | None = None
    terminal: list = field(default_factory=list)  # (name, function(x_f), lb, ub)


def rest_times(span: tuple[float, float], final_time: float, intervals: int) -> np.ndarray:
    """Where q̇ = 0 holds a rest over ``span``: its ends and the nodes inside it (module docstring)."""
    t0, t1 = span
    grid = np.arange(intervals + 1) * (final_time / intervals)
    inside = grid[(grid > t0 + 1e-9) & (grid < t1 - 1e-9)]
    return np.unique(np.concatenate([[t0, t1], inside]))


def _joint_values(value, names: list[str]) -> np.ndarray:
    return np.asarray(per_joint(value, names, np.nan), float)


def motion_constraints(problem, system: System, augmented: bool, final_time: float, intervals: int
                       ) -> MotionConstraints | None:
    """The motion fields of ``problem.constraints`` as collocation rows (``None``: the file states none, the
    motion starts at rest at ``phases[0].initial_q``)."""
    cons = problem.constraints
    if not stated_motion_fields(cons):
        return None
    nx = system.nx + (1 if augmented else 0)
    x = ca.SX.sym("x", nx)
    _, q_slice, v_slice, design = system.state_slices
    q, v = x[q_slice], x[v_slice]
    names = system.joint_names
    out = MotionConstraints()
    # x(0) free but for initial_state; design parameters free as before; the running cost starts at 0
    lo, hi = np.full(nx, -np.inf), np.full(nx, np.inf)
    if augmented:
        lo[-1] = hi[-1] = 0.0
    for name, s in (("q", q_slice), ("qd", v_slice)):
        value = getattr(cons.initial_state, name)
        if value is not None:
            target = _joint_values(value, names)
            idx = np.arange(nx)[s][np.isfinite(target)]
            lo[idx] = hi[idx] = target[np.isfinite(target)]
    out.initial_bounds = (lo, hi)
    for name, s in (("q", q_slice), ("qd", v_slice)):
        value = getattr(cons.final_state, name)
        if value is not None:
            target = _joint_values(value, names)
            idx = np.flatnonzero(np.isfinite(target))
            fn = ca.Function(f"final_{name}", [x], [x[s][idx.tolist()]])
            out.terminal.append((f"final_state_{name}", fn, target[idx], target[idx]))
    if cons.periodic:
        out.periodic = np.arange(design.start)  # actuator states, q, q̇
    rest = ca.Function("rest", [x], [v])
    for k, stop in enumerate(cons.frame_stops):
        if not system.robot.model.existFrame(stop.frame):
            raise ProblemError(f"constraints.frame_stops[{k}].frame", f"unknown frame {stop.frame!r}")
        eq, side = mt.stop_equations(system.robot, stop, q)
        zero = np.zeros(eq.shape[0])
        out.point.append((f"stop{k}_pose", ca.Function(f"stop{k}_pose", [x], [eq]), zero, zero, [stop.span[0]]))
        if side is not None:
            out.point.append((f"stop{k}_side", ca.Function(f"stop{k}_side", [x], [side]), np.zeros(1),
                              np.full(1, np.inf), [stop.span[0]]))
        out.point.append((f"stop{k}_rest", rest, np.zeros(system.nq), np.zeros(system.nq),
                          rest_times(stop.span, final_time, intervals)))
    for k, window in enumerate(cons.rest_windows):
        out.point.append((f"rest_window{k}", rest, np.zeros(system.nq), np.zeros(system.nq),
                          rest_times(tuple(window), final_time, intervals)))
    return out


def stop_path(problem, system: System, final_time: float, intervals: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(q, q̇) at the N+1 nodes of the start through the frame stops: Hermite time's own start chain
    (:func:`springocp.workflows.multibody_trajectory.start_trajectory`: IK of the stops in time order, the
    branch of least rigid effort of its ``candidates``, held over each window, smoothstep between, back to
    the first pose when periodic), with the settings of ``transcription.hermite_time.initial_guess`` and the
    effort weights of an ``effort`` cost term; ``None`` without stops."""
    cons = problem.constraints
    if not cons.frame_stops:
        return None
    # the limits the motion keeps (the robot's, inside each designed spring's range), as Hermite time's start
    limits = system.position_limits if system.position_limits is not None else system.robot.position_limits
    lo, hi = (np.asarray(b, float) for b in limits)
    weights = np.ones(system.nq)
    effort = [t for t in problem.cost if t.term == "effort" and t.weights is not None]
    if effort:  # the cost's weights follow the actuation order
        order = [a.joint for a in problem.actuation]
        weights = np.array([effort[0].weights[order.index(n)] if n in order else 1.0 for n in system.joint_names])
    grid = HermiteTimeGrid(final_time, intervals)
    guess = problem.transcription.hermite_time.initial_guess
    x, v = mt.start_trajectory(system.robot, grid, guess, cons, final_time, weights, lo, hi)
    return x, v / grid.dt


def hermite_time_path(problem, final_time: float, intervals: int) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) at the N+1 collocation nodes of the problem solved under transcription hermite_time (the
    problem's own ``transcription.hermite_time`` block), read off its samples (SciPy's
    ``CubicHermiteSpline`` through q and q̇): the start of
    ``collocation.initial_guess: hermite_time``."""
    from scipy.interpolate import CubicHermiteSpline

    from springocp.problem import ProblemError as _Error
    from springocp.problem import validate_problem
    from springocp.workflows.system import run

    data = problem.model_dump(mode="json", exclude_unset=True)
    data["transcription"] = {**data.get("transcription", {}), "method": "hermite_time"}
    try:
        hermite = validate_problem(data, source=problem.source or None)
        result = run(hermite)
    except _Error as exc:
        raise ProblemError("transcription.collocation.initial_guess",
                           f"hermite_time cannot pose this problem ({exc.path}: {exc.message})") from None
    if not result.success:
        raise ProblemError("transcription.collocation.initial_guess",
                           f"the hermite_time solve failed: {result.status}")
    # the result's dense samples of the Hermite motion (samples_per_interval per interval) with their slopes
    spline = CubicHermiteSpline(result.arrays["t"], result.arrays["q"], result.arrays["qd"], axis=0)
    t = np.linspace(0.0, final_time, intervals + 1)
    return spline(t).T, spline(t, 1).T


def motion_guess(problem, system: System, augmented: bool, final_time: float, intervals: int,
                 path: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """(states nx × N+1, controls nu × N) along ``path`` ((q, q̇) at the nodes; default :func:`stop_path`):
    motor positions and speeds following the links (θ = q, θ̇ = q̇: undeflected), a torque source's command
    the inverse dynamics at each interval's midpoint (:attr:`System.inverse_actuation`), a velocity command
    θ̇_d = q̇, element controls mid-range; ``None`` without stops (the caller's control guess is simulated)."""
    t = np.linspace(0.0, final_time, intervals + 1)
    path = path if path is not None else stop_path(problem, system, final_time, intervals)
    if path is None:
        return None
    q, qd = path
    x = np.tile(system.initial_state.reshape(-1, 1), (1, t.size))
    _, q_slice, v_slice, _ = system.state_slices
    x[q_slice], x[v_slice] = q, qd
    offset = 0
    for a in system.actuation:
        i = system.joint_index(a.joint)
        for k, name in enumerate(a.states):
            if name in ("theta", "theta_d"):
                x[offset + k] = q[i]
            elif name == "theta_dot":
                x[offset + k] = qd[i]
        offset += len(a.states)
    if augmented:
        x = np.vstack([x, np.zeros((1, t.size))])
    qm, qdm = (q[:, :-1] + q[:, 1:]) / 2, (qd[:, :-1] + qd[:, 1:]) / 2
    qdd = np.diff(qd, axis=1) / (final_time / intervals)
    tau = np.asarray(system.inverse_actuation.map(intervals)(qm, qdm, qdd)[0])
    from springocp.workflows.system import mid_controls

    lo, hi = system.control_bounds
    u = np.tile(mid_controls(system).reshape(-1, 1), (1, intervals))  # every command is set below
    row = 0
    for a in system.actuation:
        i = system.joint_index(a.joint)
        command = tau[i] if a.actuator.states == () else qdm[i]
        u[row] = np.clip(command, lo[row], hi[row])
        row += len(a.controls)
    return x, u


def position_hull(system: System) -> tuple | None:
    """(q rows, q̇ rows, lo, hi) of the joints with a finite position limit: Hermite–Simpson holds them
    between nodes by the Bernstein hull
    (:func:`springocp.transcription.collocation_constraints.position_hull_rows`)."""
    if system.position_limits is None:
        return None
    lo, hi = (np.asarray(b, float) for b in system.position_limits)
    joints = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    if not joints.size:
        return None
    _, q_slice, v_slice, _ = system.state_slices
    return joints + q_slice.start, joints + v_slice.start, lo[joints], hi[joints]
