"""Limits on the whole motion (``constraints.continuous_limits``, ``use_robot_limits``).

Independent references: the cubic Hermite formulas and their derivatives written out here (not the
package's basis), ``pinocchio.rnea`` for the torques, the URDF's ``<limit>`` elements read with
ElementTree, and a closed-form optimum of a velocity-limited rest-to-rest motion.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from limits_resampling import resampled_motion, resampled_violations

from springocp import load_problem, solve_problem
from springocp.problem import validate_problem
from springocp.transcription.hermite_trajectory import HermiteTimeGrid
from springocp.workflows import multibody_trajectory as mt
from springocp.workflows.system import trajectory_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
UR5 = PROBLEMS / "ur5_springs_electrical.yaml"
ON = ["constraints.continuous_limits=true", "constraints.use_robot_limits=true"]


# --- independent evaluation ---------------------------------------------------------------------------
def hermite_motion(x: np.ndarray, v: np.ndarray, horizon: float, per_interval: int):
    """q, q̇, q̈ (joints × samples) of the node trajectory, from the cubic Hermite formulas on each interval
    q = (2s³−3s²+1)x_k + (s³−2s²+s)V_k + (−2s³+3s²)x_{k+1} + (s³−s²)V_{k+1}, s = (t − t_k)/Δt."""
    N = x.shape[1] - 1
    dt = horizon / N
    s = np.linspace(0.0, 1.0, per_interval + 1)[:-1]
    h = [(2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2),
         (6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s),
         (12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2)]
    out = []
    for d, (a, b, c, e) in enumerate(h):
        pieces = [np.outer(x[:, k], a) + np.outer(v[:, k], b) + np.outer(x[:, k + 1], c) + np.outer(v[:, k + 1], e)
                  for k in range(N)]
        last = {0: x[:, -1:], 1: v[:, -1:], 2: None}[d]
        if d == 2:  # q̈ at t = T from the last interval's right end
            last = (6 * x[:, N - 1:N] + 2 * v[:, N - 1:N] - 6 * x[:, N:] + 4 * v[:, N:])
        out.append(np.hstack(pieces + [last]) / dt**d)
    t = np.linspace(0.0, horizon, N * per_interval + 1)
    return t, *out


# --- Bernstein hull ------------------------------------------------------------------------------------
@pytest.mark.parametrize("subdivisions", [1, 2, 4])
def test_bernstein_points_bound_the_cubic(subdivisions):
    """The convex hull of the control points contains the sampled curve on every interval, S = 1 gives
    x_k + V_k/3 and x_{k+1} − V_{k+1}/3, and more pieces tighten the hull towards the curve's range."""
    import casadi as ca

    rng = np.random.default_rng(3)
    N, T = 7, 2.0
    x, v = rng.normal(size=(2, N + 1)), rng.normal(size=(2, N + 1)) * 2
    grid = HermiteTimeGrid(T, N)
    B = np.asarray(ca.evalf(mt.bernstein_points(grid, ca.DM(x), ca.DM(v), subdivisions)))
    t, q, _, _ = hermite_motion(x, v, T, 400)
    width = B.shape[1] // N if subdivisions == 1 else None
    if subdivisions == 1:
        np.testing.assert_allclose(B[:, :N], x[:, :-1] + v[:, :-1] / 3, atol=1e-14)
        np.testing.assert_allclose(B[:, N:], x[:, 1:] - v[:, 1:] / 3, atol=1e-14)
        assert width == 2
    for k in range(N):  # per interval: the curve lies within its own control points (S = 1 case checked)
        seg = q[:, k * 400:(k + 1) * 400 + 1]
        if subdivisions == 1:
            b = np.column_stack([x[:, k], B[:, k], B[:, N + k], x[:, k + 1]])
            assert np.all(seg.min(axis=1) >= b.min(axis=1) - 1e-12)
            assert np.all(seg.max(axis=1) <= b.max(axis=1) + 1e-12)
    hull = np.column_stack([B, x])
    assert np.all(q.min(axis=1) >= hull.min(axis=1) - 1e-12) and np.all(q.max(axis=1) <= hull.max(axis=1) + 1e-12)


def test_subdivided_hull_converges_to_the_curve():
    import casadi as ca

    rng = np.random.default_rng(4)
    N, T = 3, 1.0
    x, v = rng.normal(size=(1, N + 1)), rng.normal(size=(1, N + 1)) * 3
    grid = HermiteTimeGrid(T, N)
    _, q, _, _ = hermite_motion(x, v, T, 2000)
    gaps = []
    for S in (1, 2, 4, 8):
        B = np.asarray(ca.evalf(mt.bernstein_points(grid, ca.DM(x), ca.DM(v), S)))
        gaps.append(max(B.max() - q.max(), q.min() - B.min(), 0.0))
    assert all(b <= a + 1e-15 for a, b in zip(gaps, gaps[1:]))
    assert gaps[-1] <= gaps[0] / 30 + 1e-12  # O(1/S²): 64× from S = 1 to 8, less where the hull is tight


# --- limits from the robot -----------------------------------------------------------------------------
def test_robot_limits_are_the_urdfs():
    problem = trajectory_problem(load_problem(UR5, ["constraints.use_robot_limits=true"]))
    robot = mt.build_robot(problem)
    vmax, umax = mt.motion_limits(problem, robot)
    joints = {j.get("name"): j.find("limit") for j in ET.parse(problem.resolve_path(problem.robot.urdf)).getroot()
              .findall("joint") if j.get("type") == "revolute"}
    np.testing.assert_array_equal(vmax, [float(joints[n].get("velocity")) for n in robot.joint_names])
    np.testing.assert_array_equal(umax, [float(joints[n].get("effort")) for n in robot.joint_names])
    # a given limit below the robot's wins; by name; without use_robot_limits only the given ones
    problem = trajectory_problem(load_problem(UR5, ["constraints.use_robot_limits=true",
                                                    "constraints.velocity_limit={wrist_3_joint: 1.0}"]))
    assert mt.motion_limits(problem, robot)[0][5] == 1.0 and mt.motion_limits(problem, robot)[0][4] == 3.2
    problem = trajectory_problem(load_problem(UR5, ["constraints.velocity_limit={wrist_3_joint: 1.0}",
                                                    "constraints.use_robot_limits=false"]))
    vmax, umax = mt.motion_limits(problem, robot)
    assert vmax[5] == 1.0 and np.isinf(vmax[:5]).all() and np.isinf(umax).all()


# --- the closed form of a velocity-limited motion -------------------------------------------------------
def _slider(limit_key: str, limit: float, continuous: bool, intervals: int = 6) -> dict:
    """The 1-DOF vertical slider of tests/test_multibody_trajectory.py with a limit given by joint name."""
    return {
        "kind": "multibody_trajectory", "name": "slider",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "z", "type": "prismatic", "axis": [0, 0, 1], "body": {"mass": 2.0}}]}},
        "horizon": 1.5, "trajectory": {"intervals": intervals, "quadrature_points": 3},
        "constraints": {"initial_state": {"q": [0.0], "qd": [0.0]}, "final_state": {"q": [0.3], "qd": [0.0]},
                        limit_key: {"z": limit}, "continuous_limits": continuous},
    }


def test_velocity_limited_rest_to_rest_matches_its_closed_form():
    """min ½∫m²(q̈ + g)²dt rest to rest over D in T with |q̇| ≤ L (D/T < L < 1.5 D/T): the optimum rises on
    [0, τ] by q̇ = L(2σ − σ²), σ = t/τ (q̈(τ) = 0: the control is continuous at the junction of this
    first-order state constraint), cruises at L and brakes symmetrically; D = 4Lτ/3 + L(T − 2τ) gives
    τ = 3(LT − D)/(2L), and C* = ½m²(8L²/(3τ)) + ½m²g²T. With τ = 0.5 s on a node the optimum is a
    cubic Hermite spline, so the discrete optimum equals C* once the limit holds between samples."""
    m, D, T, g = 2.0, 0.3, 1.5, 9.81
    L = 3 * D / (3 * T - 1)  # τ = 0.5
    tau = 3 * (L * T - D) / (2 * L)
    assert tau == pytest.approx(0.5)
    expected = 0.5 * m**2 * 8 * L**2 / (3 * tau) + 0.5 * m**2 * g**2 * T
    free = solve_problem(validate_problem(_slider("velocity_limit", 10.0, True)))
    after = solve_problem(validate_problem(_slider("velocity_limit", L, True)))
    assert free.success and after.success
    peaks = {}
    for name, r in (("free", free), ("after", after)):
        _, _, qd, _ = hermite_motion(np.asarray(r.details["node_positions"]),
                                     np.asarray(r.details["node_scaled_velocities"]), T, 100)
        peaks[name] = np.abs(qd).max()
    assert peaks["free"] == pytest.approx(1.5 * D / T, rel=1e-6)  # the cubic of test_one_dof_closed_form
    assert after.details["limits"]["velocity_limit"] == [L]
    assert peaks["after"] / L - 1 <= 1e-6
    assert after.objective == pytest.approx(expected, rel=1e-6)


def test_torque_limit_holds_between_samples():
    """|u| ≤ U on the whole motion: the unlimited optimum's torque peaks at the rest nodes (t = 0, T), where
    no quadrature point is; the refinement puts check points there."""
    m, D, T, g = 2.0, 0.3, 1.5, 9.81
    peak = m * (6 * D / T**2 + g)
    limit = 0.98 * peak
    results = {c: solve_problem(validate_problem(_slider("torque_limit", limit, c))) for c in (False, True)}
    for c, r in results.items():
        assert r.success
        x, v = (np.asarray(r.details[k]) for k in ("node_positions", "node_scaled_velocities"))
        _, q, _, qdd = hermite_motion(x, v, T, 100)
        excess = (np.abs(m * (qdd + g)).max() - limit) / limit
        assert (excess <= 1e-6) if c else (excess > 1e-3)
    assert results[True].objective > results[False].objective


# --- a shipped file where a robot limit binds -------------------------------------------------------
@pytest.mark.slow
def test_ur5_effort_binds_the_urdf_velocity_limit_and_keeps_it_between_samples():
    """The UR5 effort problem (coarse, joint) exceeds the wrist velocity limit without the robot limits
    (6.5 vs 3.2 rad/s); with them the limit binds and, re-sampled at 100 points per interval
    (tests/limits_resampling.py, SciPy's spline), holds to 1e-6. (Every shipped Hermite-time record is
    re-sampled the same way by tests/test_records.py.)"""
    coarse = ["transcription.hermite_time.intervals=15", "cost=[{term: effort}]", "formulation=joint"]
    raw = load_problem(UR5, coarse + ON)
    result = solve_problem(raw)
    assert result.success, result.status
    found = resampled_violations(raw, result)
    assert max(found.values()) <= 1e-6, found
    mtp = trajectory_problem(raw)
    urdf = {j.get("name"): j.find("limit") for j in ET.parse(mtp.resolve_path(mtp.robot.urdf)).getroot()
            .findall("joint") if j.find("limit") is not None}
    names = mt.build_robot(mtp).joint_names
    vmax = np.array([float(urdf[n].get("velocity")) for n in names])
    peak = np.abs(resampled_motion(result)[2]).max(axis=0)
    assert np.isclose(peak, vmax, rtol=1e-6).any()
    free = solve_problem(load_problem(UR5, coarse + ["constraints.use_robot_limits=false",
                                                     "constraints.continuous_limits=false"]))
    assert resampled_violations(raw, free)["velocity"] > 0.5
