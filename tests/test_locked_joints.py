"""Locked joints under the Hermite time transcription (issue 22, item 15: "lock joints in every
transcription"): ``locked: {joint: value}`` removes a joint at a fixed position (Pinocchio's
``buildReducedModel``). Compared with the same arm written without that joint by hand: the base yaw of
the 3-DOF arm locked at 0.3 rad is the 2-DOF arm whose shoulder is placed rotated by 0.3 rad about z.
"""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

import springocp
from springocp.cli import main
from springocp.problem import ProblemError, validate_problem

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "problems" / "arm_3dof_waypoints.yaml"
YAW = 0.3


def _planar_stops() -> list[dict]:
    """Stops in the vertical plane the locked yaw leaves (direction (cos 0.3, sin 0.3, 0))."""
    c, s = math.cos(YAW), math.sin(YAW)
    points = [(0.9, 1.1), (1.2, 0.3), (0.5, 0.9)]  # (radius, height): reachable by the 0.9 m + 0.9 m arm
    windows = [[0.0, 0.5], [2.0, 2.5], [4.0, 4.5]]
    # x and z fix the point in the plane (y = x tan 0.3 follows): two equations for two joints
    return [{"frame": "end_effector", "position": [r * c, r * s, z], "axes": ["x", "z"], "window": w}
            for (r, z), w in zip(points, windows)]


def _problems() -> tuple[dict, dict]:
    locked = yaml.safe_load(ARM.read_text())
    locked["constraints"]["frame_stops"] = _planar_stops()
    locked["locked"] = {"base_yaw": YAW}
    by_hand = yaml.safe_load(yaml.safe_dump(locked))
    del by_hand["locked"]
    joints = by_hand["robot"]["chain"]["joints"]
    del joints[0]
    joints[0]["placement"] = {"xyz": [0, 0, 0.5], "rpy": [0, 0, YAW]}
    return locked, by_hand


def test_locked_joint_equals_the_arm_without_it():
    locked, by_hand = _problems()
    a = springocp.solve_problem(validate_problem(locked, source=ARM))
    b = springocp.solve_problem(validate_problem(by_hand, source=ARM))
    assert a.success and b.success
    assert a.details["joint_order"] == b.details["joint_order"] == ["shoulder_pitch", "elbow_pitch"]
    assert math.isclose(a.objective, b.objective, rel_tol=1e-8)
    np.testing.assert_allclose(a.arrays["q"], b.arrays["q"], atol=1e-6)


def test_locked_joint_reduced_model_is_pinocchios():
    """The reduced robot's inverse dynamics equal the full model's with the locked joint at rest at its
    value (Pinocchio's RNEA on the full model, the locked joint's row dropped)."""
    import pinocchio as pin

    from springocp.workflows.multibody_trajectory import build_robot

    locked, _ = _problems()
    problem = validate_problem(locked, source=ARM)
    reduced = build_robot(problem)
    full = build_robot(validate_problem({**locked, "locked": {}}, source=ARM))
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, a = rng.normal(size=(3, 2))
        tau = np.asarray(reduced.inverse_dynamics(q, v, a)).ravel()
        data = full.model.createData()
        expected = pin.rnea(full.model, data, np.r_[YAW, q], np.r_[0.0, v], np.r_[0.0, a])[1:]
        np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("value,words", [("{nope: 0.0}", "locked.nope: unknown joint"),
                                         ("{elbow_pitch: 3.0}", "locked.elbow_pitch: 3.0 is outside")])
def test_locked_refusals(capsys, value, words):
    assert main(["check", str(ARM), "--set", f"locked={value}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"springocp: {words}") and len(err.strip().splitlines()) == 1, err


def test_locked_joint_under_kind_system(tmp_path, capsys):
    """The expansion to ``kind: system`` keeps ``locked`` and solves to the same optimum."""
    locked, _ = _problems()
    path = tmp_path / "locked.yaml"
    path.write_text(yaml.safe_dump(locked))
    (tmp_path / "robots").symlink_to(ROOT / "problems" / "robots")
    assert main(["check", str(path), "--expand"]) == 0
    expanded = yaml.safe_load(capsys.readouterr().out)
    assert expanded["locked"] == {"base_yaw": YAW}
    a = springocp.solve_problem(springocp.load_problem(path))
    b = springocp.solve_problem(validate_problem(expanded, source=path))
    assert a.success and b.success and math.isclose(a.objective, b.objective, rel_tol=1e-8)
    with pytest.raises(ProblemError, match=r"actuation\[0\].joint"):
        entry = {**expanded["actuation"][0], "joint": "base_yaw"}
        validate_problem({**expanded, "actuation": [entry, *expanded["actuation"]]}, source=path)
