"""CLI and schema of kind: elastic_joint."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from springocp.cli import main
from springocp.problem import ProblemError, load_problem

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"


def test_solve_case_a_writes_result(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "springocp.cli", "solve", str(CASE_A), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    result = json.loads((out / "result.json").read_text())
    assert result["kind"] == "elastic_joint" and result["formulation"] == "collocation"
    assert result["metrics"]["link_velocity_final"] == pytest.approx(8.0, rel=1e-3)
    assert result["metrics"]["speed_gain"] == pytest.approx(8.0, rel=1e-3)
    assert {"link_velocity.png", "deflection.png", "joint_torque.png", "controls.png"} <= set(result["figures"])
    assert (out / "arrays.npz").exists()


def _broken(tmp_path, old, new):
    path = tmp_path / "broken.yaml"
    path.write_text(CASE_A.read_text().replace(old, new))
    return path


@pytest.mark.parametrize("old,new,key", [
    ("stiffness: 100.0", "stiffness: -1", "joint.stiffness"),
    ("velocity_max: 1.0", "velocity_max: 1.0, inertia_typo: 3", "motor.inertia_typo"),
    ("method: hermite_simpson", "method: euler", "collocation.method"),
    ("first: min}", "first: up}", "switching.motor.first"),
    ("horizon: {half_periods: 4}", "horizon: {half_periods: 4, final_time: 1.0}", "horizon"),
])
def test_broken_file_exit_2_one_line(tmp_path, capsys, old, new, key):
    code = main(["solve", str(_broken(tmp_path, old, new)), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err
    assert not (tmp_path / "o" / "result.json").exists()


def test_cross_field_errors_name_the_key(tmp_path):
    with pytest.raises(ProblemError) as exc:
        load_problem(CASE_A, ["joint.model=variable_linear", "joint.stiffness_min=50", "joint.stiffness_max=150"])
    assert exc.value.path == "horizon.half_periods"
    with pytest.raises(ProblemError) as exc:
        load_problem(CASE_A, ["motor.model=pt2"])
    assert exc.value.path == "motor" and "inertia" in exc.value.message
    with pytest.raises(ProblemError) as exc:
        load_problem(CASE_A, ["formulation=switching_times", "switching.durations=[1, 2]"])
    assert exc.value.path == "switching"
    with pytest.raises(ProblemError) as exc:
        load_problem(CASE_A, ["formulation=switching_times", "switching.stiffness=[max, min, max, min]"])
    assert exc.value.path == "switching.stiffness"
    with pytest.raises(ProblemError) as exc:
        load_problem(CASE_A, ["formulation=switching_times", "switching=null"])
    assert exc.value.path == "switching"


def test_every_case_file_validates():
    for case in "abcdefgh":
        problem = load_problem(ROOT / "problems" / f"haddadin_2011_case_{case}.yaml")
        assert problem.kind == "elastic_joint" and problem.name.endswith(case)


@pytest.mark.parametrize("case", list("abcdefg"))
def test_every_case_file_solves(case):
    from springocp.workflows import run_problem

    result = run_problem(load_problem(ROOT / "problems" / f"haddadin_2011_case_{case}.yaml"))
    assert result.success, result.message
    assert result.metrics["speed_gain"] > 2.0  # every case beats the motor speed by a factor > 2
