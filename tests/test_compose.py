"""The Python API (springocp.compose) builds the same problem as the YAML file and solves it the same."""

import json
from pathlib import Path

import pytest
import yaml

from springocp import compose as c
from springocp import load_problem
from springocp.problem import ProblemError

ROOT = Path(__file__).resolve().parents[1]
THROW = ROOT / "problems" / "two_link_sea_throw.yaml"
RECORD = ROOT / "tests" / "records" / "two_link_sea_throw__collocation.json"


def _throw() -> c.Problem:
    motor = c.pt2(velocity_max=3.0, inertia=0.1, kp=40.0, kd=2.8)
    return (c.Problem("two_link_sea_throw", c.robot(urdf="robots/two_link_planar.urdf"),
                      description="Two-link SEA arm with PT2 motors, max hand speed at a free release time",
                      base_dir=THROW.parent)
            .actuate("shoulder", motor, series=c.linear_series(100.0, deflection_max=0.3))
            .actuate("elbow", motor, series=c.linear_series(10.0, deflection_max=0.3))
            .phase(c.free_duration(0.2, 1.0))
            .minimize(c.final_frame_speed("hand"))
            .constrain(use_robot_limits=False, use_joint_limits=False)
            .transcribe(c.collocation(intervals=150, initial_guess="resonant")))


def test_api_builds_the_shipped_file():
    assert _throw().validated().model_dump() == load_problem(THROW).model_dump()


def test_api_solves_to_the_recorded_optimum(tmp_path):
    result = _throw().solve()
    record = json.loads(RECORD.read_text())
    assert result.success
    assert result.objective == pytest.approx(record["objective"], rel=1e-9)
    # and its YAML serialization is a problem file of its own
    path = tmp_path / "throw.yaml"
    _throw().to_yaml(path)
    data = yaml.safe_load(path.read_text())
    assert data["kind"] == "system" and data["actuation"][1]["series"]["stiffness"] == 10.0


def test_api_errors_name_the_key():
    bad = _throw().actuate("wrist", c.torque_source())
    bad.data["actuation"][2]["series"] = {"model": "linear", "stiffness": -1.0}
    with pytest.raises(ProblemError, match=r"^actuation\[2\]\.series\.stiffness:"):
        bad.validated()
