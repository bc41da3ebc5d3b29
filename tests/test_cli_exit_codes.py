"""Exit codes and one-line messages of the CLI (issue 10, item 8), and the modes of the files it writes."""

import json
import os
import stat
from pathlib import Path

import pytest

from springocp.cli import main
from springocp.problem import ProblemError
from springocp.problem.common import SolverOptions
from springocp.solve.nlp import check_solver_options

ROOT = Path(__file__).resolve().parents[1]
CASE_A = str(ROOT / "problems" / "haddadin_2011_case_a.yaml")
FAST = ["--set", "collocation.intervals=60"]


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("command", ["solve", "check"])
def test_unknown_solver_option_is_bad_input(tmp_path, capsys, command):
    out = ["--out", str(tmp_path / "o")] if command == "solve" else []
    code = main([command, CASE_A, *FAST, "--set", "solver.options={bogus_option: 1}", *out])
    assert code == 2
    err = _one_line(capsys)
    assert err.startswith("springocp: solver.options.bogus_option: ") and "unknown IPOPT option" in err
    assert not (tmp_path / "o" / "result.json").exists()


@pytest.mark.parametrize("options,key,words", [
    ("{mu_strategy: sideways}", "solver.options.mu_strategy", ["'sideways'", "monotone", "adaptive"]),
    ("{tol: -1.0}", "solver.options.tol", ["greater than 0"]),
    ("{max_iter: many}", "solver.options.max_iter", ["must be a number", "'many'"]),
    ("{mu_strategy: adaptive, nonsense_opt: 3}", "solver.options.nonsense_opt", ["unknown IPOPT option"]),
    ("{linear_solver: ma57}", "solver.options.linear_solver", ["'mumps'", "'spral'"]),
    ("{hsllib: /tmp/libx.so}", "solver.options.hsllib", ["not allowed", "library"]),
    ("{output_file: /tmp/x.log}", "solver.options.output_file", ["not allowed", "file"]),
    ("{option_file_name: /etc/passwd}", "solver.options.option_file_name", ["not allowed"]),
])
def test_bad_solver_option_names_the_key(options, key, words):
    """The schema's allowlist (type, range, unknown or forbidden name), then IPOPT's own check of values."""
    import springocp

    with pytest.raises(ProblemError) as exc:
        check_solver_options(springocp.load_problem(CASE_A, [f"solver.options={options}"]).solver)
    assert exc.value.path == key
    assert "\n" not in exc.value.message and all(w in exc.value.message for w in words), exc.value.message


def test_good_solver_options_pass():
    check_solver_options(SolverOptions(options={"mu_strategy": "adaptive", "acceptable_tol": 1e-6}))
    check_solver_options(SolverOptions())


def test_bad_solver_option_via_api_is_problem_error():
    """The API (``solve_nlp``, below the CLI) raises the same keyed error, not a failed solve."""
    import springocp

    with pytest.raises(ProblemError) as exc:
        springocp.solve_problem(springocp.load_problem(CASE_A, ["collocation.intervals=60",
                                                               "solver.options={bogus_option: 1}"]))
    assert exc.value.path == "solver.options.bogus_option"


def test_out_under_proc_is_one_line_exit_2(capsys):
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", "/proc/springocp_x"]) == 2
    err = _one_line(capsys)
    assert err.startswith("springocp: --out: ") and "/proc/springocp_x" in err


def test_out_under_a_regular_file_is_one_line_exit_2(tmp_path, capsys):
    plain = tmp_path / "plain.txt"
    plain.write_text("not a folder\n")
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", str(plain / "sub")]) == 2
    assert "--out" in _one_line(capsys)
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", str(plain)]) == 2
    err = _one_line(capsys)
    assert "--out" in err and "is a file" in err
    assert plain.read_text() == "not a folder\n"


def test_reproduce_unwritable_out_is_exit_2(capsys):
    assert main(["reproduce", "haddadin_2011", "--quick", "--out", "/proc/springocp_y"]) == 2
    assert "--out" in _one_line(capsys)


def test_output_files_are_0644_whatever_the_umask(tmp_path, capsys):
    out = tmp_path / "o"
    old = os.umask(0o077)
    try:
        assert main(["solve", CASE_A, *FAST, "--out", str(out)]) == 0
    finally:
        os.umask(old)
    result = json.loads((out / "result.json").read_text())
    files = ["result.json", "arrays.npz", *result["figures"]]
    assert any(name.endswith(".png") for name in files)
    for name in files:
        assert stat.S_IMODE((out / name).stat().st_mode) == 0o644, name
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_failed_solve_exit_1_result_says_so(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--set", "solver.max_iter=1", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("springocp: solver failed: Maximum_Iterations_Exceeded")
    result = json.loads((out / "result.json").read_text())
    assert result["success"] is False and result["status"] == "Maximum_Iterations_Exceeded"
    assert result["provenance"]["overrides"] == ["collocation.intervals=60", "solver.max_iter=1"]


def test_interrupted_solve_leaves_no_finished_result(tmp_path, capsys, monkeypatch):
    """A previous result.json is removed before solving; a run stopped mid-solve leaves none."""
    out = tmp_path / "o"
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", str(out)]) == 0
    assert (out / "result.json").exists()
    capsys.readouterr()

    def interrupted(problem, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("springocp.workflows.run_problem", interrupted)
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", str(out)]) == 130
    assert _one_line(capsys) == "springocp: interrupted"
    assert not (out / "result.json").exists()


def test_bad_input_keeps_the_previous_result(tmp_path, capsys):
    """Bad input is found before the output folder is touched: the previous, finished result stays."""
    out = tmp_path / "o"
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--out", str(out)]) == 0
    before = (out / "result.json").read_text()
    capsys.readouterr()
    assert main(["solve", CASE_A, *FAST, "--set", "solver.options={bogus_option: 1}", "--out", str(out)]) == 2
    assert (out / "result.json").read_text() == before


def test_infeasible_stiffness_constraints_are_bad_input(tmp_path, capsys):
    """A constant spring (polynomial order 0) has zero stiffness: a minimum stiffness cannot hold."""
    arm = str(ROOT / "problems" / "arm_3dof_waypoints.yaml")
    spring = ("springs=[{joint: elbow_pitch, type: polynomial, order: 0, "
              "stiffness_constraints: [{position: 1.0, min_stiffness: 2.0}]}]")
    code = main(["solve", arm, "--set", spring, "--set", "formulation=reduced", "--out", str(tmp_path / "o")])
    assert code == 2
    err = _one_line(capsys)
    assert err.startswith("springocp: springs[0].stiffness_constraints: ") and "admit no spring" in err
    assert not (tmp_path / "o" / "result.json").exists()
