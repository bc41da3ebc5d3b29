"""Minimum-torque Hermite trajectories: a closed-form optimum, grid refinement, the solve command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from springocp import solve_problem
from springocp.problem import load_problem, validate_problem

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "problems" / "arm_3dof_waypoints.yaml"


def slider_problem(mass=2.0, distance=0.3, horizon=1.5, intervals=6, **extra) -> dict:
    """A 1-DOF vertical slider moved rest to rest by ``distance`` against gravity."""
    data = {
        "kind": "multibody_trajectory",
        "name": "slider",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "z", "type": "prismatic", "axis": [0, 0, 1], "body": {"mass": mass}}]}},
        "horizon": horizon,
        "trajectory": {"intervals": intervals, "quadrature_points": 3},
        "constraints": {"initial_state": {"q": [0.0], "qd": [0.0]}, "final_state": {"q": [distance], "qd": [0.0]}},
    }
    data.update(extra)
    return data


def test_one_dof_closed_form():
    """min ½∫(m q̈ + m g)² dt, rest to rest over D in T: Euler–Lagrange gives q'''' = 0, so the cubic
    q = D(3s² − 2s³) is optimal (and exactly representable by the Hermite spline) with
    C* = ½ m² ∫q̈² dt + ½ m² g² T = 6 m² D² / T³ + ½ m² g² T  (∫q̈ dt = 0 rest to rest)."""
    m, D, T, g = 2.0, 0.3, 1.5, 9.81
    result = solve_problem(validate_problem(slider_problem(m, D, T)))
    assert result.success
    expected = 6 * m**2 * D**2 / T**3 + 0.5 * m**2 * g**2 * T
    assert abs(result.objective - expected) / expected < 1e-9
    t, q = result.arrays["t"], result.arrays["q"][:, 0]
    s = t / T
    np.testing.assert_allclose(q, D * (3 * s**2 - 2 * s**3), atol=1e-7)


def test_arm_optimum_converges_under_grid_refinement():
    costs = []
    for n in (24, 48, 96):
        # one IK chain (from the middle of the limits) on every grid: the ranking by the start trajectory's
        # effort may pick another branch on another grid, and this is about one basin under refinement
        problem = load_problem(ARM, [f"trajectory.intervals={n}", "trajectory.initial_guess.candidates=1"])
        result = solve_problem(problem)
        assert result.success, result.status
        costs.append(result.objective)
    # finer Hermite splines contain coarser ones: the optimum does not rise (the problem is non-convex,
    # so a coarse grid may sit in a worse local optimum), and from 48 to 96 intervals it has converged
    assert costs[1] <= costs[0] * (1 + 1e-6) and costs[2] <= costs[1] * (1 + 1e-6)
    assert abs(costs[2] - costs[1]) / costs[2] < 5e-3


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "springocp.cli", *args], capture_output=True, text=True)


def test_solve_command_writes_documented_files(tmp_path):
    out = tmp_path / "arm"
    run = _cli("solve", str(ARM), "--out", str(out))
    assert run.returncode == 0, run.stderr
    result = json.loads((out / "result.json").read_text())
    for key in ("problem", "status", "success", "objective", "formulation", "iterations", "build_time_s",
                "solve_time_s", "nlp", "metrics", "arrays", "figures"):
        assert key in result
    assert result["success"] is True and result["status"] == "Solve_Succeeded"
    assert result["nlp"]["variables"] > 0 and result["nlp"]["jacobian_nonzeros"] > 0
    arrays = np.load(out / result["arrays"]["file"])
    assert arrays["q"].shape[1] == 3 and arrays["u"].shape == arrays["q"].shape
    # the end effector is at the waypoints during the stops
    stops = yaml.safe_load(ARM.read_text())["constraints"]["frame_stops"]
    for stop in stops:
        inside = (arrays["t"] >= stop["window"][0]) & (arrays["t"] <= stop["window"][1])
        np.testing.assert_allclose(arrays["frame_path"][inside], np.tile(stop["position"], (inside.sum(), 1)),
                                   atol=1e-6)
    # periodic
    np.testing.assert_allclose(arrays["q"][0], arrays["q"][-1], atol=1e-8)
    for name in result["figures"]:
        assert (out / name).stat().st_size > 1000


def test_failed_solve_reports_status_and_exits_1(tmp_path):
    out = tmp_path / "fail"
    out.mkdir()
    (out / "result.json").write_text('{"success": true}')  # a stale result must not survive
    run = _cli("solve", str(ARM), "--out", str(out), "--set", "solver.max_iter=2", "--no-figures")
    assert run.returncode == 1
    assert "Maximum_Iterations_Exceeded" in run.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["success"] is False and result["status"] == "Maximum_Iterations_Exceeded"


@pytest.mark.parametrize("formulation", ["joint", "reduced"])
def test_urdf_robot_problem(tmp_path, formulation):
    """A URDF robot (UR5) through the same pipeline: short rest-to-rest motion with a spring on one joint."""
    data = {
        "kind": "multibody_trajectory",
        "name": "ur5_rest_to_rest",
        "robot": {"urdf": str(ROOT / "tests" / "data" / "urdf" / "ur5_robot.urdf")},
        "horizon": 1.0,
        "trajectory": {"intervals": 5, "quadrature_points": 2},
        "springs": [{"joint": "shoulder_lift_joint", "type": "linear", "range": [-2.0, 0.5]}],
        "constraints": {"initial_state": {"q": [0, -1.2, 1.0, 0, 0, 0], "qd": [0] * 6},
                        "final_state": {"q": [0.5, -0.8, 0.6, 0, 0, 0], "qd": [0] * 6}},
        "formulation": formulation,
    }
    result = solve_problem(validate_problem(data))
    assert result.success
    assert result.metrics["cost_actuator"] < result.metrics["cost_no_spring"]


# --- frame stops: a subset of axes, an orientation ----------------------------------------------------------
def planar_chain(lengths, limits=3.0) -> dict:
    """A serial arm in the xy plane (every axis z, links along x), gravity along −z (no torque from it),
    a ``tip`` frame at the end."""
    joints = []
    for k, length in enumerate(lengths):
        joints.append({"name": f"j{k + 1}", "axis": [0, 0, 1], "limits": {"position": [-limits, limits]},
                       "placement": {"xyz": [lengths[k - 1] if k else 0.0, 0, 0]},
                       "body": {"mass": 1.0, "com": [length / 2, 0, 0], "inertia": [0.001, 0.01, 0.01]}})
    return {"joints": joints, "frames": [{"name": "tip", "parent": f"j{len(lengths)}",
                                          "placement": {"xyz": [lengths[-1], 0, 0]}}]}


def planar_problem(lengths, stops, **constraints) -> dict:
    return {"kind": "multibody_trajectory", "name": "planar", "horizon": 2.0,
            "robot": {"gravity": [0, 0, -9.81], "chain": planar_chain(lengths)},
            "trajectory": {"intervals": 8, "quadrature_points": 3},
            "constraints": {"periodic": True, "frame_stops": stops, **constraints}}


def two_link_ik(x, y, l1, l2):
    """Both elbow branches of a planar 2-link arm reaching (x, y) (law of cosines)."""
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    out = []
    for q2 in (np.arccos(c2), -np.arccos(c2)):
        q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        out.append(np.array([q1, q2]))
    return out


def _stop_configuration(result, t):
    x = np.asarray(result.details["node_positions"])
    return x[:, int(round(t / (2.0 / 8)))]


def _frame(robot_problem, q, frame="tip"):
    import pinocchio as pin

    from springocp.workflows import multibody_trajectory as mt

    robot = mt.build_robot(robot_problem)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    placement = data.oMf[robot.model.getFrameId(frame)]
    return placement.rotation.copy(), placement.translation.copy()


def test_planar_arm_stops_in_its_plane():
    """A 2-link arm in the xy plane cannot stop at a 3-D point (the z equation has no degree of freedom:
    IPOPT's Not_Enough_Degrees_Of_Freedom, the issue's failure); with ``axes: [x, y]`` it can, at one of
    the two law-of-cosines configurations."""
    from springocp.problem import ProblemError

    targets = [(0.6, 0.3), (-0.2, 0.7)]
    stops = [{"frame": "tip", "position": [x, y, 0.0], "window": [w, w + 0.5]} for (x, y), w in zip(targets, (0, 1))]
    with pytest.raises(ProblemError, match=r"frame_stops\[0\]\.position: not reachable .*Not_Enough_Degrees_Of"):
        solve_problem(validate_problem(planar_problem([0.5, 0.4], stops)))
    for s in stops:
        s["axes"] = ["x", "y"]
        s["position"] = s["position"][:2]  # one value per axis (3 values also work; z is then ignored)
    problem = validate_problem(planar_problem([0.5, 0.4], stops))
    result = solve_problem(problem)
    assert result.success
    for (x, y), w in zip(targets, (0.0, 1.0)):
        q = _stop_configuration(result, w)
        wrapped = [np.angle(np.exp(1j * (q - b))) for b in two_link_ik(x, y, 0.5, 0.4)]
        assert min(np.abs(d).max() for d in wrapped) < 1e-7
        np.testing.assert_allclose(_frame(problem, q)[1][:2], [x, y], atol=1e-8)


def test_orientation_stop_places_the_tool():
    """A planar 3-link arm stopped at (x, y) with the tool at yaw φ (``orientation_axes: [z]``: roll and
    pitch cannot change in the plane): q₁ + q₂ + q₃ = φ and the wrist (x, y) − l₃(cos φ, sin φ) by the law
    of cosines; rpy and the rotation matrix pose the same problem."""
    lengths, phi = [0.5, 0.4, 0.2], 0.7
    targets = [(0.6, 0.4), (0.1, 0.7)]
    c, s = np.cos(phi), np.sin(phi)

    def stops(orientation):
        return [{"frame": "tip", "position": [x, y], "axes": ["x", "y"], "orientation": orientation,
                 "orientation_axes": ["z"], "window": [w, w + 0.5]} for (x, y), w in zip(targets, (0.0, 1.0))]

    rpy = validate_problem(planar_problem(lengths, stops([0.0, 0.0, phi])))
    matrix = validate_problem(planar_problem(lengths, stops([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])))
    a, b = solve_problem(rpy), solve_problem(matrix)
    assert a.success and b.success
    assert a.objective == pytest.approx(b.objective, rel=1e-9)
    for (x, y), w in zip(targets, (0.0, 1.0)):
        q = _stop_configuration(a, w)
        assert np.angle(np.exp(1j * (q.sum() - phi))) == pytest.approx(0.0, abs=1e-8)
        wrist = two_link_ik(x - lengths[2] * c, y - lengths[2] * s, lengths[0], lengths[1])
        assert min(np.abs(np.angle(np.exp(1j * (q[:2] - b)))).max() for b in wrist) < 1e-7
        R, p = _frame(rpy, q)
        np.testing.assert_allclose(R, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-8)
        np.testing.assert_allclose(p[:2], [x, y], atol=1e-8)


def test_ur5_tool_upright_by_inverse_kinematics():
    """The IK of the initial guess follows the orientation: the UR5's tool0 at rpy (π, 0, 0) (its z axis
    along −z of the world), and with ``orientation_axes: [x, y]`` upright at any yaw, checked by
    Pinocchio's forward kinematics."""
    from springocp.problem.multibody_trajectory import rpy_matrix
    from springocp.transcription.hermite_trajectory import HermiteTimeGrid
    from springocp.workflows import multibody_trajectory as mt

    data = {"kind": "multibody_trajectory", "name": "ur5_upright",
            "robot": {"urdf": str(ROOT / "tests" / "data" / "urdf" / "ur5_robot.urdf")}, "horizon": 1.0,
            "trajectory": {"intervals": 4,
                           "initial_guess": {"seed": {"shoulder_lift_joint": -1.2, "elbow_joint": 1.2}}},
            "constraints": {"frame_stops": [{"frame": "tool0", "position": [0.45, 0.2, 0.3],
                                             "orientation": [np.pi, 0.0, 0.0], "time": 0.5}]}}
    problem = validate_problem(data)
    robot = mt.build_robot(problem)
    grid = HermiteTimeGrid(1.0, 4)
    x, _ = mt.initial_trajectory(problem, robot, grid, *mt._fixed_range_bounds(problem, robot))
    R, p = _frame(problem, x[:, 2], "tool0")
    np.testing.assert_allclose(p, [0.45, 0.2, 0.3], atol=1e-8)
    np.testing.assert_allclose(R, rpy_matrix([np.pi, 0, 0]), atol=1e-8)
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-8)
    data["constraints"]["frame_stops"][0]["orientation_axes"] = ["x", "y"]
    data["trajectory"]["initial_guess"]["seed"]["wrist_3_joint"] = 1.0  # yaw is free: stays near the seed
    problem = validate_problem(data)
    x, _ = mt.initial_trajectory(problem, robot, grid, *mt._fixed_range_bounds(problem, robot))
    R, p = _frame(problem, x[:, 2], "tool0")
    np.testing.assert_allclose(p, [0.45, 0.2, 0.3], atol=1e-8)
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-8)
    assert abs(x[5, 2] - 1.0) < 0.5 and np.abs(R - rpy_matrix([np.pi, 0, 0])).max() > 1e-3


def test_rpy_matrix_is_pinocchios():
    import pinocchio as pin

    from springocp.problem.multibody_trajectory import rpy_matrix

    for rpy in np.random.default_rng(1).uniform(-3, 3, (10, 3)):
        np.testing.assert_allclose(rpy_matrix(rpy), pin.rpy.rpyToMatrix(*rpy), atol=1e-14)


@pytest.mark.parametrize("change, message", [
    (lambda s: s.update(axes=["x", "x"]), "axes must not repeat"),
    (lambda s: s.update(position=[0.1, 0.2]), "position needs 3 values or one per axis"),
    (lambda s: s.update(orientation=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]), "orientation matrix must be a rotation"),
    (lambda s: s.update(axes=[]), "nothing to stop"),
])
def test_bad_stops_are_bad_input(change, message):
    from springocp.problem import ProblemError

    data = yaml.safe_load(ARM.read_text())
    change(data["constraints"]["frame_stops"][0])
    with pytest.raises(ProblemError, match=message):
        validate_problem(data)


# --- per-joint values by name, and the order of plain lists ---------------------------------------------------
def _arm(*overrides):
    return load_problem(ARM, ["trajectory.intervals=12", *overrides])


def test_per_joint_values_by_name_equal_the_lists():
    vel = "constraints.velocity_limit"
    pairs = [
        (["cost.weights=[1.0, 2.0, 1.0]"], ["cost.weights={shoulder_pitch: 2.0}"]),
        ([f"{vel}=[10.0, 4.0, 10.0]"], [f"{vel}={{base_yaw: 10, shoulder_pitch: 4, elbow_pitch: 10}}"]),
        (["constraints.torque_limit=[50.0, 8.0, 50.0]"],
         ["constraints.torque_limit={elbow_pitch: 50, shoulder_pitch: 8, base_yaw: 50}"]),
        (["trajectory.initial_guess.seed=[0.0, 0.5, 1.5]"],
         ["trajectory.initial_guess.seed={shoulder_pitch: 0.5, elbow_pitch: 1.5, base_yaw: 0.0}"]),
    ]
    for as_list, by_name in pairs:
        a, b = solve_problem(_arm(*as_list)), solve_problem(_arm(*by_name))
        assert a.success and b.success
        assert a.objective == b.objective and a.iterations == b.iterations, (as_list, a.objective, b.objective)
    limited = solve_problem(_arm(f"{vel}={{shoulder_pitch: 4.0}}", "constraints.continuous_limits=true"))
    assert limited.success and limited.details["limits"]["velocity_limit"] == [None, 4.0, None]
    assert np.abs(limited.arrays["qd"][:, 1]).max() <= 4.0 * (1 + 1e-6)


def test_boundary_state_by_name_fixes_only_the_named_joints():
    """``initial_state.q: {base_yaw: 0.3}`` fixes base_yaw at t = 0 and leaves the other joints free (one
    constraint row), where a list fixes all three."""
    data = {"kind": "multibody_trajectory", "name": "arm_free", "robot": yaml.safe_load(ARM.read_text())["robot"],
            "horizon": 1.0, "trajectory": {"intervals": 4},
            "constraints": {"initial_state": {"q": {"base_yaw": 0.3}, "qd": [0, 0, 0]},
                            "final_state": {"q": [0.8, 0.2, 1.2], "qd": [0, 0, 0]}}}
    result = solve_problem(validate_problem(data))
    assert result.success
    q0 = result.arrays["q"][0]
    assert q0[0] == pytest.approx(0.3, abs=1e-9)
    full = dict(data, constraints={**data["constraints"], "initial_state": {"q": [0.3, 0.2, 1.2], "qd": [0, 0, 0]}})
    fixed = solve_problem(validate_problem(full))
    assert result.nlp["constraints"] == fixed.nlp["constraints"] - 2
    assert result.objective <= fixed.objective * (1 + 1e-9)  # a relaxation of the fully fixed start


def test_unknown_joint_names_and_wrong_lengths_are_keyed():
    from springocp.problem import ProblemError

    with pytest.raises(ProblemError, match=r"^constraints\.velocity_limit\.wrist: unknown joint; joints "
                                           r"\(model order\): base_yaw, shoulder_pitch, elbow_pitch"):
        _arm("constraints.velocity_limit={wrist: 1.0}")
    with pytest.raises(ProblemError, match=r"^cost\.weights: needs 3 values \(one per joint, in the model's order: "
                                           r"base_yaw, shoulder_pitch, elbow_pitch\)"):
        _arm("cost.weights=[1.0, 2.0]")


def _random_urdf(rng, n_moving: int) -> str:
    """A random tree of links; joints named at random, some fixed, the XML elements shuffled."""
    links = ["root"] + [f"link_{k}" for k in range(n_moving + 3)]
    joints = []
    for k, link in enumerate(links[1:], start=1):
        parent = links[int(rng.integers(0, k))]
        kind = "fixed" if k > n_moving else str(rng.choice(["revolute", "prismatic", "continuous"]))
        name = "".join(rng.choice(list("abcdefghij"), 5)) + f"_{k}"
        limit = '<limit lower="-1" upper="1" effort="5" velocity="2"/>' if kind != "fixed" else ""
        joints.append(f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{link}"/>'
                      f'<axis xyz="0 0 1"/>{limit}</joint>')
    body = ('<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>')
    elements = [f'<link name="{n}">{body}</link>' for n in links] + joints
    rng.shuffle(elements)
    return f'<robot name="random">{"".join(elements)}</robot>'


def test_joint_order_is_pinocchios(tmp_path):
    """The order of plain per-joint lists, computed from the file without Pinocchio, is the joint order of
    ``pinocchio.buildModelFromUrdf`` on random branched trees with shuffled elements and of the vendored
    URDFs; for the serial UR5 and Panda arm (and every chain) it is also the file's order."""
    import pinocchio as pin

    from springocp.problem.multibody_trajectory import describe_joint_order, joint_order

    rng = np.random.default_rng(7)
    paths = []
    for k in range(12):
        path = tmp_path / f"random_{k}.urdf"
        path.write_text(_random_urdf(rng, int(rng.integers(2, 8))))
        paths.append(path)
    vendored = [ROOT / "tests" / "data" / "urdf" / n for n in ("ur5_robot.urdf", "panda.urdf", "continuous_arm.urdf")]
    import xml.etree.ElementTree as ET

    for path in paths + vendored + [ROOT / "problems" / "robots" / "two_link_planar.urdf"]:
        problem = validate_problem({"kind": "multibody_trajectory", "robot": {"urdf": str(path)}, "horizon": 1.0})
        # mimic joints (the Panda's second finger) are locked by the model, so they are not in the order
        mimic = {j.get("name") for j in ET.parse(path).getroot().findall("joint") if j.find("mimic") is not None}
        pinocchio_order = [n for n in list(pin.buildModelFromUrdf(str(path)).names)[1:] if n not in mimic]
        assert joint_order(problem) == pinocchio_order, path.name
    for path in vendored[:2]:
        problem = validate_problem({"kind": "multibody_trajectory", "robot": {"urdf": str(path)}, "horizon": 1.0})
        in_file = [j.get("name") for j in ET.parse(path).getroot().findall("joint")
                   if j.get("type") != "fixed" and j.find("mimic") is None]
        assert joint_order(problem) == in_file
    arm = load_problem(ARM)
    assert joint_order(arm) == [j.name for j in arm.robot.chain.joints]
    assert describe_joint_order(arm) == ("joint order of per-joint lists (chain order): 0:base_yaw, 1:shoulder_pitch, "
                                         "2:elbow_pitch")


def test_cli_solves_a_file_with_the_new_fields(tmp_path):
    """End to end: a planar 3-link arm with in-plane stops, an oriented tool, limits by joint name on the
    whole motion."""
    lengths = [0.5, 0.4, 0.2]
    stops = [{"frame": "tip", "position": [0.6, 0.4], "axes": ["x", "y"], "orientation": [0, 0, 0.7],
              "orientation_axes": ["z"], "window": [0, 0.5]},
             {"frame": "tip", "position": [0.1, 0.7], "axes": ["x", "y"], "window": [1.0, 1.5]}]
    data = planar_problem(lengths, stops, velocity_limit={"j1": 2.0}, torque_limit={"j2": 3.0},
                          continuous_limits=True)
    # 16 intervals: at 8 the effort quadrature is 7.7e-3 from the fine re-evaluation, which the
    # verification (now an exit status, 4) refuses at 5e-3
    data["trajectory"]["intervals"] = 16
    path = tmp_path / "planar3.yaml"
    path.write_text(yaml.safe_dump(data))
    run = _cli("solve", str(path), "--out", str(tmp_path / "out"), "--no-figures")
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    limits = result["details"]["limits"]
    assert limits["velocity_limit"] == [2.0, None, None] and limits["torque_limit"] == [None, 3.0, None]
    assert max(limits["max_violation"].values()) <= 1e-6
    assert result["details"]["joint_order"] == ["j1", "j2", "j3"]
