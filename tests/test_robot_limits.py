"""Limits on the whole motion (``constraints.continuous_limits``, ``use_robot_limits``).

Independent references: the cubic Hermite formulas and their derivatives written out here (not the
package's basis), ``pinocchio.rnea`` for the torques, the URDF's ``<limit>`` elements read with
ElementTree, and a closed-form optimum of a velocity-limited rest-to-rest motion.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from springocp import load_problem, solve_problem
from springocp.model.springs import make_spring_basis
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


def resampled_violations(problem, result, per_interval: int = 100) -> dict:
    """Largest relative violation of the position, velocity and torque limits on a fine grid, everything
    recomputed: the motion by :func:`hermite_motion`, the torque by ``pinocchio.rnea`` minus the springs,
    the robot's limits from the URDF file (or the chain) and the file's own limits."""
    robot = mt.build_robot(problem)
    model, data = robot.model, robot.model.createData()
    d = result.details
    x, v = np.asarray(d["node_positions"]), np.asarray(d["node_scaled_velocities"])
    t, q, qd, qdd = hermite_motion(x, v, problem.horizon, per_interval)
    tau = np.column_stack([pin.rnea(model, data, q[:, k], qd[:, k], qdd[:, k]) for k in range(t.size)])
    names = robot.joint_names
    lo, hi = np.full(len(names), -np.inf), np.full(len(names), np.inf)
    vmax, umax = np.full(len(names), np.inf), np.full(len(names), np.inf)
    if problem.robot.urdf is not None:
        for j in ET.parse(problem.resolve_path(problem.robot.urdf)).getroot().findall("joint"):
            lim = j.find("limit")
            if j.get("name") in names and lim is not None:
                i = names.index(j.get("name"))
                lo[i], hi[i] = float(lim.get("lower")), float(lim.get("upper"))
                vmax[i], umax[i] = float(lim.get("velocity")), float(lim.get("effort"))
    else:
        for i, j in enumerate(problem.robot.chain.joints):
            if j.limits.position:
                lo[i], hi[i] = j.limits.position
    for name, spring in d["springs"].items():
        i = names.index(name)
        basis = make_spring_basis(spring["type"], *spring["range"], intervals=max(len(spring["nodes"]) - 1, 1))
        tau[i] -= basis.values(np.asarray(spring["parameters"]), q[i])
        lo[i], hi[i] = max(lo[i], spring["range"][0]), min(hi[i], spring["range"][1])
    width = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    pos = np.maximum(np.maximum(lo[:, None] - q, q - hi[:, None]), 0.0).max(axis=1) / width
    vel = np.maximum(np.abs(qd) - vmax[:, None], 0.0).max(axis=1) / vmax
    trq = np.maximum(np.abs(tau) - umax[:, None], 0.0).max(axis=1) / umax
    return {"position": float(pos.max()), "velocity": float(np.nan_to_num(vel).max()),
            "torque": float(np.nan_to_num(trq).max()), "max_abs_velocity": np.abs(qd).max(axis=1),
            "velocity_limit": vmax}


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


# --- every shipped Hermite-time file -------------------------------------------------------------------
SHIPPED = {
    "arm_3dof_waypoints": [],
    "schmit_okada_2013_3dof": ["trajectory.intervals=20"],  # coarse (the record's reduced grid), joint
    "ur5_springs_electrical": ["transcription.hermite_time.intervals=15"],
    "ur5_springs_electrical effort": ["transcription.hermite_time.intervals=15", "cost=[{term: effort}]"],
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(SHIPPED))
def test_no_shipped_solution_violates_a_limit_between_samples(case):
    """Each shipped Hermite-time file (coarse grids) with the limits on the whole motion: re-sampled at 100
    points per interval, no position, velocity (URDF) or torque (URDF) limit is exceeded by more than 1e-6
    relative. The UR5 effort problem exceeds the wrist velocity limit without the robot limits (6.5 vs 3.2
    rad/s), so there the limit binds."""
    stem = case.split()[0]
    overrides = SHIPPED[case] + ["formulation=joint"] + ON
    raw = load_problem(PROBLEMS / f"{stem}.yaml", overrides)
    result = solve_problem(raw)
    assert result.success, result.status
    problem = trajectory_problem(raw) if raw.kind == "system" else raw
    found = resampled_violations(problem, result)
    assert found["position"] <= 1e-6 and found["velocity"] <= 1e-6 and found["torque"] <= 1e-6, found
    if case.endswith("effort"):
        assert np.isclose(found["max_abs_velocity"], found["velocity_limit"], rtol=1e-6).any()
        free = solve_problem(load_problem(PROBLEMS / f"{stem}.yaml", SHIPPED[case] + [
            "formulation=joint", "constraints.use_robot_limits=false", "constraints.continuous_limits=false"]))
        assert resampled_violations(problem, free)["velocity"] > 0.5
