"""Speed references for throwing problems: what the same robot could reach with rigid joints.

With rigid joints driven at bounded velocities q̇ᵢ ∈ [lᵢ, uᵢ], the speed of a frame is ‖J(q) q̇‖, a
convex function of q̇, so its maximum over the box lies at a vertex; over configurations it is taken on
a grid (n ≤ 2 joints) or on seeded random samples. Gravity and time do not enter: a rigid joint reaches
its speed at once. This is the reference an elastic throw is compared with (Haddadin et al. 2011,
Sec. 3: the speed gain q̇(t_f)/θ̇_max of a single joint is its one-joint form).
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np


def rigid_frame_speed_bound(robot, frame: str, velocity_lo: np.ndarray, velocity_hi: np.ndarray,
                            samples: int = 4000, seed: int = 0) -> float:
    """max over q and the vertices of the velocity box of ‖J(q) q̇‖ (see the module docstring)."""
    q = ca.SX.sym("q", robot.nq)
    jac = ca.Function("J", [q], [ca.jacobian(robot.frame_position(frame)(q), q)])
    lo, hi = robot.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    if robot.nq <= 2:
        axes = [np.linspace(a, b, 721 if robot.nq == 1 else 361) for a, b in zip(lo, hi)]
        grid = np.array(list(itertools.product(*axes))).T
    else:
        grid = np.random.default_rng(seed).uniform(lo[:, None], hi[:, None], (robot.nq, samples))
    vertices = np.array(list(itertools.product(*zip(velocity_lo, velocity_hi)))).T  # (nq, 2^nq)
    jacobians = np.asarray(jac.map(grid.shape[1])(grid)).reshape(3, robot.nq, -1, order="F")
    speeds = np.linalg.norm(np.einsum("ijk,jv->ikv", jacobians, vertices), axis=0)
    return float(speeds.max())
