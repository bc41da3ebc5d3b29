"""kind: system — the one schema: presets expand into it, JSON Schema export, keyed errors."""

import json
from pathlib import Path

import pytest
import yaml

from springocp import load_problem, solve_problem
from springocp.cli import main
from springocp.problem import ProblemError, validate_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
THROW = PROBLEMS / "two_link_sea_throw.yaml"


@pytest.mark.parametrize("case", "abcdefgh")
def test_every_haddadin_file_expands_into_a_valid_system_problem(case, capsys):
    path = PROBLEMS / f"haddadin_2011_case_{case}.yaml"
    assert main(["check", "--expand", str(path)]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["kind"] == "system" and data["preset"] == "elastic_joint"
    problem = validate_problem(data, source=path)
    assert [a.joint for a in problem.actuation] == ["link_joint"]
    assert problem.robot.chain.joints[0].body.inertia[2][2] == load_problem(path).link.inertia


def test_expanded_file_solves_to_the_preset_optimum(tmp_path, capsys):
    """The printed expansion, written to a file and solved as kind: system, is the same NLP."""
    path = PROBLEMS / "haddadin_2011_case_b.yaml"
    assert main(["check", "--expand", str(path), "--set", "collocation.intervals=120"]) == 0
    expanded = tmp_path / "case_b_system.yaml"
    expanded.write_text(capsys.readouterr().out)
    preset = solve_problem(load_problem(path, ["collocation.intervals=120"]))
    system = solve_problem(load_problem(expanded))
    assert preset.success and system.success
    assert system.objective == pytest.approx(preset.objective, rel=1e-12)
    assert system.iterations == preset.iterations


def test_json_schema_describes_the_system_file(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert set(schema["required"]) >= {"kind", "actuation", "phases", "cost"}
    assert "ActuatorSpec" in schema["$defs"] and schema["additionalProperties"] is False
    data = yaml.safe_load(THROW.read_text())
    assert set(data) <= set(schema["properties"])  # every key of the shipped file is in the schema


def _throw(**changes) -> dict:
    data = yaml.safe_load(THROW.read_text())
    for key, value in changes.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        node[int(parts[-1]) if parts[-1].isdigit() else parts[-1]] = value
    return data


@pytest.mark.parametrize("changes, key", [
    ({"actuation.1.joint": "wrist"}, "actuation[1].joint"),
    ({"actuation.1.joint": "shoulder"}, "actuation[1].joint"),
    ({"actuation.0.series": None}, "actuation[0]"),
    ({"actuation.0.actuator.kp": -1}, "actuation[0].actuator.kp"),
    ({"cost.0.frame": "tool0"}, "cost[0].frame"),
    ({"cost.0.term": "jerk"}, "cost[0].term"),
    ({"phases": []}, "phases"),
    ({"locked": {"shoulder": 0.0}}, "actuation[0].joint"),
    ({"formulation": "reduced"}, "formulation"),
    ({"transcription.method": "switching_times"}, "transcription.switching"),
])
def test_bad_input_names_the_key(changes, key):
    data = _throw(**changes)
    with pytest.raises(ProblemError) as err:
        problem = validate_problem(data, source=THROW)
        from springocp.workflows.system import build_system

        build_system(problem)
    assert str(err.value).startswith(f"{key}:"), str(err.value)
    assert "\n" not in str(err.value)


def test_cli_bad_input_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    text = yaml.safe_dump(_throw(**{"actuation.1.joint": "wrist"}))
    bad.write_text(text.replace("robots/", str(PROBLEMS) + "/robots/"))
    assert main(["solve", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("springocp: actuation[1].joint: unknown joint 'wrist'") and "shoulder" in err
    assert not (tmp_path / "out" / "result.json").exists()
    assert main(["check", str(bad)]) == 2  # check builds the model too


@pytest.mark.parametrize("stem", ["arm_3dof_waypoints", "schmit_okada_2013_3dof"])
def test_multibody_files_expand_and_map_back_exactly(stem):
    """The multibody_trajectory preset expands into kind: system (transcription hermite_time), and the
    Hermite-time transcription's input rebuilt from it equals the original problem field by field."""
    from springocp.problem import expand_problem
    from springocp.workflows.system import trajectory_problem

    path = PROBLEMS / f"{stem}.yaml"
    original = load_problem(path)
    expanded = validate_problem(expand_problem(original), source=path)
    assert expanded.kind == "system" and expanded.transcription.method == "hermite_time"
    assert [a.joint for a in expanded.actuation] == original.joint_names()
    assert trajectory_problem(expanded).model_dump() == original.model_dump()


def test_expanded_multibody_file_solves_to_the_same_optimum(tmp_path, capsys):
    path = PROBLEMS / "arm_3dof_waypoints.yaml"
    assert main(["check", "--expand", str(path)]) == 0
    expanded = tmp_path / "arm_system.yaml"
    expanded.write_text(capsys.readouterr().out)
    preset = solve_problem(load_problem(path))
    system = solve_problem(load_problem(expanded))
    assert system.kind == "system" and system.success
    assert system.objective == pytest.approx(preset.objective, rel=1e-12)
    assert system.iterations == preset.iterations


@pytest.mark.parametrize("spring", ["optimal", "linear", "none"])
def test_spindle_file_expands_and_maps_back(spring):
    """The spindle_cycle preset expands into kind: system (a prismatic Pinocchio joint with a DC drive,
    the package a payload of the down phase, transcription position) and maps back to the same arm:
    every drive field equal but the slider/gripper split, whose sum is the body mass."""
    from springocp.problem import expand_problem
    from springocp.workflows.system import spindle_problem

    path = PROBLEMS / "vanderspaa_2019_plugless.yaml"
    original = load_problem(path, [f"spring={spring}"])
    expanded = validate_problem(expand_problem(original), source=path)
    assert expanded.transcription.method == "position"
    assert expanded.phases[0].payload.mass == original.drive.m_package
    back = spindle_problem(expanded)
    a, b = original.model_dump(), back.model_dump()
    assert a["drive"].pop("m_slider") + a["drive"].pop("m_gripper") == b["drive"].pop("m_slider") + b["drive"].pop(
        "m_gripper")
    assert a == b


def test_expanded_spindle_file_solves_to_the_same_optimum(tmp_path, capsys):
    path = PROBLEMS / "vanderspaa_2019_plugless.yaml"
    quick = ["grid.intervals=20", "multistart.starts=1", "multistart.workers=1"]
    assert main(["check", "--expand", str(path), *(f"--set={q}" for q in quick)]) == 0
    expanded = tmp_path / "plugless_system.yaml"
    expanded.write_text(capsys.readouterr().out)
    preset = solve_problem(load_problem(path, quick))
    system = solve_problem(load_problem(expanded))
    assert system.kind == "system" and system.success and preset.success
    assert system.objective == pytest.approx(preset.objective, rel=1e-12)


def test_ankle_file_expands_and_maps_back():
    from springocp.problem import expand_problem
    from springocp.workflows.system import gait_problem

    path = PROBLEMS / "vanderspaa_2019_ankle.yaml"
    original = load_problem(path)
    expanded = validate_problem(expand_problem(original), source=path)
    assert expanded.robot is None and expanded.transcription.method == "prescribed"
    assert gait_problem(expanded).model_dump() == original.model_dump()


@pytest.mark.parametrize("changes, key", [
    ({"transcription.position.grid.intervals": 30}, "actuation[0].parallel.intervals"),
    ({"phases.1.payload": {"mass": 1.0}}, "phases"),
    ({"cost": [{"term": "effort"}]}, "cost"),
])
def test_position_transcription_refuses_other_shapes(changes, key):
    from springocp.problem import expand_problem
    from springocp.workflows.system import spindle_problem

    path = PROBLEMS / "vanderspaa_2019_plugless.yaml"
    data = expand_problem(load_problem(path))
    for k, value in changes.items():
        node, parts = data, k.split(".")
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        node[parts[-1]] = value
    with pytest.raises(ProblemError) as err:
        spindle_problem(validate_problem(data, source=path))
    assert str(err.value).startswith(f"{key}:"), str(err.value)


def test_expanded_ankle_file_reaches_the_same_loss_fractions(tmp_path, capsys):
    """The ankle as a kind: system problem with transcription prescribed: the same analytic result."""
    path = PROBLEMS / "vanderspaa_2019_ankle.yaml"
    quick = ["processing.samples=20000", "springs.polynomial_orders=[1, 2, 3]"]
    assert main(["check", "--expand", str(path), *(f"--set={q}" for q in quick)]) == 0
    expanded = tmp_path / "ankle_system.yaml"
    expanded.write_text(capsys.readouterr().out)
    preset = solve_problem(load_problem(path, quick))
    system = solve_problem(load_problem(expanded))
    assert system.kind == "system" and system.success
    for key in ("analytic_loss_fraction", "smoothed_loss_fraction", "polynomial_loss_fraction"):
        assert system.metrics[key] == preset.metrics[key]
