"""Provenance in result.json (overrides, resolved problem, source hash, versions) and Result.read."""

import hashlib
import json
import math
import platform
import re
from pathlib import Path

import casadi
import numpy as np
import pinocchio
import pytest
import yaml

import springocp
from springocp.cli import main
from springocp.problem import ProblemError
from springocp.report import Result
from springocp.report.result import _jsonable

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
OVERRIDES = ["collocation.intervals=60", "solver.tol=1e-9"]


@pytest.fixture(scope="module")
def cli_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("prov") / "o"
    argv = ["solve", str(CASE_A), "--no-figures", "--out", str(out)]
    for item in OVERRIDES:
        argv += ["--set", item]
    assert main(argv) == 0
    return out, json.loads((out / "result.json").read_text())


def test_cli_records_overrides_source_and_versions(cli_result):
    _, result = cli_result
    prov = result["provenance"]
    assert prov["overrides"] == OVERRIDES
    assert prov["source"]["path"] == str(CASE_A) == result["source"]
    assert prov["source"]["sha256"] == hashlib.sha256(CASE_A.read_bytes()).hexdigest()
    assert prov["command"][:3] == ["springocp", "solve", str(CASE_A)]
    versions = prov["versions"]
    assert versions["springocp"] == springocp.__version__ == result["springocp_version"]
    assert versions["casadi"] == casadi.__version__
    assert versions["pinocchio"] == pinocchio.__version__
    assert versions["python"] == platform.python_version()
    assert re.fullmatch(r"\d+\.\d+\.\d+", versions["ipopt"]) or versions["ipopt"].startswith("bundled with casadi")


def test_resolved_problem_is_the_expansion_with_overrides_applied(cli_result):
    _, result = cli_result
    prov = result["provenance"]
    assert prov["expanded_from"] == "elastic_joint" and prov["problem"]["kind"] == "system"
    assert prov["problem"]["transcription"]["collocation"]["intervals"] == 60
    assert prov["problem"]["solver"]["tol"] == 1e-9
    assert prov["seed"] == 0  # multistart.seed (every kind has the block; one start by default)


def test_resolved_problem_rebuilds_the_run(cli_result, tmp_path):
    """The recorded problem, written back as YAML and solved, reaches the recorded optimum."""
    _, result = cli_result
    rebuilt = tmp_path / "rebuilt.yaml"
    rebuilt.write_text(yaml.safe_dump(result["provenance"]["problem"], sort_keys=False))
    again = springocp.solve_problem(springocp.load_problem(rebuilt))
    assert again.success
    assert again.objective == pytest.approx(result["objective"], rel=1e-8)
    assert again.provenance["overrides"] == []
    assert "expanded_from" not in again.provenance  # already the one schema


def test_api_records_overrides(tmp_path):
    from springocp.problem import load_problem as plain_load

    problem = springocp.load_problem(CASE_A, OVERRIDES)
    assert problem.overrides == OVERRIDES
    result = springocp.solve_problem(problem)
    assert result.provenance["overrides"] == OVERRIDES
    assert result.provenance["source"]["sha256"] == hashlib.sha256(CASE_A.read_bytes()).hexdigest()
    # a problem loaded by the plain loader: overrides passed to solve_problem, the hash taken then
    plain = plain_load(CASE_A, OVERRIDES)
    result = springocp.solve_problem(plain, overrides=OVERRIDES)
    assert result.provenance["overrides"] == OVERRIDES
    assert result.provenance["source"]["sha256"] == hashlib.sha256(CASE_A.read_bytes()).hexdigest()


def test_resolved_problem_has_every_default_filled_in(tmp_path):
    """The recorded problem is ``expand_problem``'s mapping: defaults filled in, overrides applied."""
    from springocp.problem import expand_problem
    from springocp.report import problem_provenance

    problem = springocp.load_problem(CASE_A, ["collocation.intervals=60"])
    prov = problem_provenance(problem)
    assert prov["problem"] == json.loads(json.dumps(expand_problem(problem)))
    assert prov["problem"]["solver"]["max_iter"] == 3000  # a default the file does not state
    # a problem of the one schema records itself (no expansion)
    plain = tmp_path / "system.yaml"
    plain.write_text(yaml.safe_dump(prov["problem"], sort_keys=False))
    again = problem_provenance(springocp.load_problem(plain))
    assert again["problem"] == prov["problem"] and "expanded_from" not in again


def test_read_round_trips_a_solved_result(cli_result):
    out, written = cli_result
    back = Result.read(out)
    assert back.status == written["status"] == "Solve_Succeeded" and back.success is True
    assert back.objective == written["objective"]
    assert back.iterations == written["iterations"]
    assert back.metrics == written["metrics"] and back.details == written["details"]
    assert back.provenance == written["provenance"]
    assert back.figures == {}
    with np.load(out / "arrays.npz") as npz:
        assert sorted(back.arrays) == sorted(npz.files) == written["arrays"]["names"]
        for name in npz.files:
            np.testing.assert_array_equal(back.arrays[name], npz[name])


def test_write_read_write_is_stable(tmp_path):
    """write -> read -> write gives the same result.json (bar the time stamp) and the same arrays."""
    original = Result(
        problem="demo", kind="system", formulation="joint", status="Solve_Succeeded", success=True,
        objective=1.25, iterations=7, build_time_s=0.5, solve_time_s=0.25, nlp={"variables": 3},
        metrics={"peak": 2.0, "names": ["a", "b"], "per_joint": (1.0, 2.0)},
        arrays={"t": np.linspace(0, 1, 5), "q": np.arange(10.0).reshape(5, 2), "k": np.arange(3)},
        message="", source="x.yaml", details={"springs": [{"params": np.array([1.0, 2.0])}]},
        provenance={"overrides": ["a=1"], "versions": {"casadi": "x"}, "problem": {"kind": "system"}},
    )
    original.write(tmp_path / "a", figures=False)
    back = Result.read(tmp_path / "a")
    assert (back.status, back.success, back.objective, back.formulation) == ("Solve_Succeeded", True, 1.25, "joint")
    assert back.metrics == _jsonable(original.metrics)
    assert back.details == _jsonable(original.details)
    assert back.provenance == original.provenance and back.nlp == original.nlp
    for name, value in original.arrays.items():
        np.testing.assert_array_equal(back.arrays[name], value)
        assert back.arrays[name].dtype == value.dtype
    back.write(tmp_path / "b", figures=False)
    first, second = (json.loads((tmp_path / d / "result.json").read_text()) for d in "ab")
    first.pop("written_at"), second.pop("written_at")
    assert first == second


def test_read_failed_result_keeps_nan_objective(tmp_path):
    Result(problem="p", kind="system", formulation="joint", status="Invalid_Number_Detected", success=False,
           objective=math.nan, message="ipopt returned Invalid_Number_Detected").write(tmp_path, figures=False)
    back = Result.read(tmp_path)
    assert back.success is False and math.isnan(back.objective) and back.arrays == {}
    assert back.message == "ipopt returned Invalid_Number_Detected"


def test_read_without_a_finished_result_is_keyed_error(tmp_path):
    with pytest.raises(ProblemError) as exc:
        Result.read(tmp_path)
    assert exc.value.path == str(tmp_path) and "result.json" in exc.value.message
    (tmp_path / "result.json").write_text("{not json")
    with pytest.raises(ProblemError):
        Result.read(tmp_path)
    (tmp_path / "result.json").write_text('{"problem": "p", "kind": "system", "status": "x", "success": true, '
                                          '"arrays": {"file": "arrays.npz", "names": ["t"]}}')
    with pytest.raises(ProblemError) as exc:
        Result.read(tmp_path)
    assert exc.value.path.endswith("arrays.npz")
