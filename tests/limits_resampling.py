"""Re-sample a Hermite-time solution between its nodes and measure every robot limit (issue 10, item 2).

Independent of the transcription's own limit handling (Bernstein hulls, check points, the verification):
the joint trajectory is rebuilt from the saved nodes by SciPy's ``CubicHermiteSpline`` (positions and
velocities at the time nodes), sampled at ``per_interval`` points per interval, and compared with

- the position box: the robot's joint limits (``use_joint_limits``) intersected with each spring's range;
- |q̇|: ``velocity_limit`` and, with ``use_robot_limits``, the URDF/chain velocity limits;
- |u| = |u₀(q, q̇, q̈) − w(q)|: ``torque_limit`` and the robot's effort limits, u₀ by the robot's
  inverse dynamics (Pinocchio; its parity with ``pinocchio.rnea`` is tested elsewhere).

Returns the largest relative violation max(0, |v| − limit)/limit of each kind.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

NO_LIMIT = 1e9


def _per_joint(value, names: list[str], default: float) -> np.ndarray:
    if value is None:
        return np.full(len(names), default)
    if isinstance(value, dict):
        return np.array([float(value.get(n, default)) for n in names])
    return np.asarray(value, float)


def trajectory_problem(problem):
    if problem.kind == "system":
        from springocp.workflows.system import trajectory_problem as mapping

        return mapping(problem)
    return problem


def resampled_motion(result, per_interval: int = 100):
    """(t, q, q̇, q̈) at ``per_interval`` points per interval (samples × joints) of the cubic Hermite spline
    through the result's time nodes (positions ``q_nodes``, velocities ``qd`` at the nodes)."""
    a = result.arrays
    t_nodes, q_nodes = np.asarray(a["t_nodes"]), np.asarray(a["q_nodes"])
    spi = (a["t"].size - 1) // (t_nodes.size - 1)
    qd_nodes = np.asarray(a["qd"])[::spi]
    assert np.allclose(a["t"][::spi], t_nodes)
    spline = CubicHermiteSpline(t_nodes, q_nodes, qd_nodes, axis=0)
    t = np.concatenate([np.linspace(t0, t1, per_interval, endpoint=False) for t0, t1 in zip(t_nodes[:-1], t_nodes[1:])]
                       + [t_nodes[-1:]])
    return t, spline(t), spline(t, 1), spline(t, 2)


def resampled_violations(problem, result, per_interval: int = 100) -> dict[str, float]:
    from springocp.workflows.multibody_trajectory import build_robot, build_springs

    mtp = trajectory_problem(problem)
    robot = build_robot(mtp)
    names = robot.joint_names
    a = result.arrays
    t, q, qd, qdd = resampled_motion(result, per_interval)
    cons = mtp.constraints
    lo = np.asarray(robot.model.lowerPositionLimit, float).copy()
    hi = np.asarray(robot.model.upperPositionLimit, float).copy()
    if not cons.use_joint_limits:
        lo[:], hi[:] = -np.inf, np.inf
    lo[lo < -NO_LIMIT], hi[hi > NO_LIMIT] = -np.inf, np.inf
    w = np.zeros_like(q)
    ranges = {name: (float(a[f"spring_{name}_q"][0]), float(a[f"spring_{name}_q"][-1]))
              for name in names if f"spring_{name}_params" in a}
    for spring in build_springs(mtp, robot, ranges=ranges):
        lo[spring.joint] = max(lo[spring.joint], spring.basis.lo)
        hi[spring.joint] = min(hi[spring.joint], spring.basis.hi)
        w[:, spring.joint] = spring.basis.values(np.asarray(a[f"spring_{spring.name}_params"]), q[:, spring.joint])
    vmax = _per_joint(cons.velocity_limit, names, np.inf)
    umax = _per_joint(cons.torque_limit, names, np.inf)
    if cons.use_robot_limits:
        robot_v = np.asarray(robot.model.velocityLimit, float)
        robot_u = np.asarray(robot.model.effortLimit, float)
        vmax = np.minimum(vmax, np.where((robot_v > 0) & (robot_v < NO_LIMIT), robot_v, np.inf))
        umax = np.minimum(umax, np.where((robot_u > 0) & (robot_u < NO_LIMIT), robot_u, np.inf))
    u0 = np.asarray(robot.inverse_dynamics.map(t.size)(q.T, qd.T, qdd.T)).T
    u = u0 - w
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)

    def worst(excess: np.ndarray, scale: np.ndarray) -> float:
        rel = np.where(np.isfinite(scale), np.maximum(excess, 0.0) / scale, 0.0)
        return float(np.max(rel, initial=0.0))

    return {
        "position": worst(np.maximum(lo - q, q - hi), np.broadcast_to(width, q.shape)),
        "velocity": worst(np.abs(qd) - vmax, np.broadcast_to(vmax, q.shape)),
        "torque": worst(np.abs(u) - umax, np.broadcast_to(umax, q.shape)),
    }
