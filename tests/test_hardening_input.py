"""A problem file is untrusted input (issue 22): the reproducers of the issue, each refused with one keyed
line and exit status 2 (never 3, never a crash, never a write outside the output folder, never code run).

Each test states what would go wrong without the defence: the library that would be loaded, the file
that would be truncated, the memory that would be taken.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import springocp
from springocp.cli import main
from springocp.problem import ProblemError
from springocp.problem.size import check_size, estimate_size
from springocp.problem.yaml_reader import MAX_NODES, load_yaml_text

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
CASE_A = str(PROBLEMS / "haddadin_2011_case_a.yaml")
ARM = str(PROBLEMS / "arm_3dof_waypoints.yaml")
SCHMIT = str(PROBLEMS / "schmit_okada_2013_3dof.yaml")
THROW = str(PROBLEMS / "two_link_sea_throw.yaml")
ANKLE = str(PROBLEMS / "vanderspaa_2019_ankle.yaml")
SPINDLE = str(PROBLEMS / "vanderspaa_2019_plugless.yaml")
FAST = ["--set", "collocation.intervals=60"]


def _keyed(capsys, key: str) -> str:
    """The one stderr line, naming ``key``, no traceback."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"springocp: {key}"), err
    return err


def _cli(*args: str, limit_bytes: int = 2 * 1024**3, cpu_seconds: int = 60) -> subprocess.CompletedProcess:
    """``springocp ARGS`` in a subprocess under address-space and CPU limits: a crash (SIGSEGV), a runaway
    allocation or a hang shows as a signal or a MemoryError, not as a slow test."""
    code = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, ({limit_bytes}, {limit_bytes}))
        resource.setrlimit(resource.RLIMIT_CPU, ({cpu_seconds}, {cpu_seconds}))
        from springocp.cli import main
        sys.exit(main({list(args)!r}))
    """)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=10 * cpu_seconds)


# --- 1. no code from solver options -----------------------------------------------------------------


@pytest.fixture(scope="module")
def constructor_library(tmp_path_factory):
    """A shared library whose constructor writes a marker file: loading it is running the file's code."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler to build the planted library")
    folder = tmp_path_factory.mktemp("lib")
    marker = folder / "constructor_ran"
    source = folder / "planted.c"
    source.write_text(f'#include <stdio.h>\n__attribute__((constructor)) static void ran(void) {{\n'
                      f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n}}\n')
    library = folder / "libplanted.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    # the planted library works: loading it does write the marker (so its absence below means something)
    subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(library)!r})"], check=True)
    assert marker.exists()
    marker.unlink()
    return library, marker


@pytest.mark.parametrize("how", ["file", "set", "sweep"])
def test_hsllib_never_loads_a_library(tmp_path, capsys, constructor_library, how):
    library, marker = constructor_library
    options = f"{{hsllib: {library}, linear_system_scaling: mc19, linear_solver: mumps}}"
    out = ["--out", str(tmp_path / "o")]
    if how == "file":
        text = Path(CASE_A).read_text() + f"solver: {{options: {options}}}\n"
        path = tmp_path / "p.yaml"
        path.write_text(text)
        code = main(["solve", str(path), *FAST, *out])
    elif how == "set":
        code = main(["solve", CASE_A, *FAST, "--set", f"solver.options={options}", *out])
    else:
        code = main(["sweep", CASE_A, "--grid", "motor.velocity_max=1,2", "--set", f"solver.options.hsllib={library}",
                     *out])
    assert code == 2
    err = capsys.readouterr().err
    assert "solver.options." in err and "Traceback" not in err, err
    assert not marker.exists(), "the problem file's library was loaded"


@pytest.mark.parametrize("option", ["output_file", "option_file_name"])
def test_options_naming_files_touch_nothing(tmp_path, capsys, option):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    assert main(["check", CASE_A, "--set", f"solver.options.{option}={victim}"]) == 2
    assert "not allowed" in _keyed(capsys, f"solver.options.{option}:")
    assert victim.read_text() == "precious\n"  # before: truncated to 0 bytes by check


def test_allowed_options_reach_ipopt():
    """The allowlist is not a wall: an allowed option is passed to IPOPT as written."""
    from springocp.solve.nlp import ipopt_options

    problem = springocp.load_problem(CASE_A, ["solver.options={mu_strategy: adaptive, acceptable_tol: 1e-5}"])
    ipopt = ipopt_options(problem.solver)["ipopt"]
    assert ipopt["mu_strategy"] == "adaptive" and ipopt["acceptable_tol"] == 1e-5
    assert problem.model_dump()["solver"]["options"] == {"mu_strategy": "adaptive", "acceptable_tol": 1e-5}


def test_solver_log_goes_to_the_program_s_path(tmp_path):
    """``solver.log: true``: IPOPT's log where the program says (``ipopt_log``), and only there."""
    from springocp.solve.nlp import ipopt_log

    problem = springocp.load_problem(CASE_A, ["collocation.intervals=40", "solver.log=true"])
    log = tmp_path / "ipopt.log"
    with ipopt_log(log):
        result = springocp.solve_problem(problem)
    assert result.success
    text = log.read_text()
    assert "EXIT: Optimal Solution Found" in text and "Number of Iterations" in text


# --- 3. the YAML reader ---------------------------------------------------------------------------


def _bomb(levels: int = 9) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def test_alias_bomb_refused_within_limits(tmp_path):
    """606 bytes that expand to 9^9 = 3.9e8 values (> 1.1 GiB and growing before): refused by count."""
    bomb = _bomb()
    assert len(bomb) < 700
    path = tmp_path / "bomb.yaml"
    path.write_text(Path(CASE_A).read_text() + "solver:\n  options:\n" + textwrap.indent(bomb, "    "))
    run = _cli("check", str(path), limit_bytes=1024**3, cpu_seconds=30)
    assert run.returncode == 2, run.stderr
    assert f"more than {MAX_NODES} values" in run.stderr and "Traceback" not in run.stderr


def test_alias_under_the_budget_still_reads():
    """Aliases are legitimate YAML: a modest expansion reads as before (the same data as safe_load)."""
    import yaml

    text = _bomb(levels=4)  # 9^4 = 6561 values
    assert load_yaml_text(text, "f") == yaml.safe_load(text)


@pytest.mark.parametrize("text,words", [
    ("kind: elastic_joint\nsolver: {options: &r [1, *r]}\n", "recursive alias"),      # was SIGSEGV
    ("kind: elastic_joint\nx: " + "[" * 600 + "]" * 600 + "\n", "nesting deeper"),  # was RecursionError
    ("kind: elastic_joint\nx: " + "[" * 65 + "]" * 65 + "\n", "nesting deeper"),
    ("kind: elastic_joint\nname: a\nname: b\n", "given twice (line 3)"),           # last used to win
    ('kind: elastic_joint\nname: "\\ud800"\n', "not valid Unicode"),
    ("kind: elastic_joint\nname: !!python/object/apply:os.system ['true']\n", "invalid YAML"),
])
def test_yaml_reader_refusals(tmp_path, text, words):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    run = _cli("check", str(path), cpu_seconds=30)
    assert run.returncode == 2, (run.returncode, run.stderr)
    assert run.stderr.startswith(f"springocp: {path}: ") and words in run.stderr, run.stderr


def test_non_utf8_names_the_line(tmp_path, capsys):
    path = tmp_path / "p.yaml"
    path.write_bytes(b"kind: elastic_joint\n# caf\xe9\n")
    assert main(["check", str(path)]) == 2
    err = _keyed(capsys, str(path))
    assert "not UTF-8" in err and "0xe9 at line 2" in err


def test_set_value_goes_through_the_same_reader(capsys):
    assert main(["check", CASE_A, "--set", "description=&r [1, *r]"]) == 2
    assert "recursive alias" in _keyed(capsys, "--set description:")


def test_file_size_bounded(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    path.write_text("kind: elastic_joint\n" + "# padding\n" * 500_000)
    assert main(["check", str(path)]) == 2
    assert "larger than 4 MiB" in _keyed(capsys, str(path))


# --- 4. finite numbers, numbers that are numbers, sizes with ceilings -------------------------------


@pytest.mark.parametrize("file,key", [
    (ARM, "robot.gravity[2]"),
    (ARM, "robot.chain.joints[0].axis[1]"),
    (ARM, "robot.chain.joints[1].placement.xyz[0]"),
    (ARM, "constraints.frame_stops[0].position[0]"),
    (ARM, "robot.chain.joints[1].body.inertia[1]"),
    (CASE_A, "motor.velocity_max"),
    (CASE_A, "link.inertia"),
    (THROW, "actuation[0].actuator.kp"),
])
@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_non_finite_refused_by_name(capsys, file, key, value):
    assert main(["check", file, "--set", f"{key}={value}"]) == 2
    assert "finite number" in _keyed(capsys, key)


@pytest.mark.parametrize("file,key,value,words", [
    (ARM, "trajectory.intervals", '"40"', "must be a number, not the string '40'"),
    (ARM, "trajectory.intervals", "true", "must be a number, not a boolean"),
    (ARM, "robot.gravity[1]", '"0"', "must be a number"),
    (ARM, "trajectory.intervals", "20000", "less than or equal to 5000"),
    (ARM, "multistart.workers", "16", "cores"),
    (ARM, "multistart.starts", "100000", "less than or equal to 1000"),
    (ARM, "solver.max_iter", "10000000", "less than or equal to 100000"),
    (CASE_A, "switching.motor.arcs", "1e30", "integer"),  # was 3.7 GiB and growing, even under collocation
    (CASE_A, "switching.motor.arcs", "201", "less than or equal to 200"),
    (ANKLE, "processing.samples", "100000000", "less than or equal to 2000000"),
    (SPINDLE, "check.rk4_step", "1e-9", "greater than or equal to 0.00001"),
    (SPINDLE, "grid.intervals", "100000", "less than or equal to 5000"),
])
def test_sizes_and_types_refused_up_front(capsys, file, key, value, words):
    assert main(["check", file, "--set", f"{key}={value}"]) == 2
    assert words in _keyed(capsys, key)


def test_hermite_memory_estimate_matches_the_arrays():
    """The estimate is the size of the arrays the build makes: Φ at the refinement's re-sampling times,
    as numpy float64, times two (numpy and its CasADi copy), computed here by building the basis."""
    from springocp.transcription.hermite_trajectory import HermiteTimeGrid

    problem = springocp.load_problem(SCHMIT)
    estimate = estimate_size(problem)
    traj, refinement = problem.trajectory, problem.constraints.limit_refinement
    grid = HermiteTimeGrid(horizon=problem.horizon, intervals=traj.intervals, points=traj.quadrature_points)
    t = np.linspace(0.0, problem.horizon, traj.intervals * refinement.samples_per_interval)
    assert estimate.bytes == 2 * grid.basis(t, 0).nbytes


def test_hermite_over_budget_names_the_key():
    problem = springocp.load_problem(SCHMIT)
    with pytest.raises(ProblemError) as exc:
        check_size(problem, budget=estimate_size(problem).bytes - 1)
    assert exc.value.path == "constraints.limit_refinement.samples_per_interval"
    with pytest.raises(ProblemError) as exc:
        springocp.load_problem(SCHMIT, ["trajectory.intervals=4000"])  # 19 GiB on this 24 GiB machine
    assert exc.value.path == "trajectory.intervals" and "reduce trajectory.intervals" in exc.value.message


def test_hermite_20000_intervals_is_refused_without_allocating():
    run = _cli("check", SCHMIT, "--set", "trajectory.intervals=20000", limit_bytes=1024**3, cpu_seconds=30)
    assert run.returncode == 2 and "trajectory.intervals" in run.stderr, run.stderr


# --- key paths of union-typed fields (defect 14) --------------------------------------------------


def test_union_key_paths(capsys):
    assert main(["check", ARM, "--set", "robot.chain.joints[1].body.inertia=[[1, 0, 0], [0, 1, 0], [0, 0, .nan]]"]) == 2
    _keyed(capsys, "robot.chain.joints[1].body.inertia[2][2]: input should be a finite number")


# --- 7. names that are not CasADi identifiers -------------------------------------------------------


@pytest.mark.parametrize("formulation", ["joint", "reduced"])
def test_joint_names_that_are_not_identifiers(tmp_path, formulation):
    """``joint-2`` (before: an internal error from CasADi's Function name check, exit 3) solves to the same
    optimum as ``joint2``: names are labels."""
    renamed = tmp_path / "renamed.yaml"
    renamed.write_text(Path(SCHMIT).read_text().replace("joint2", "joint-2"))
    sets = ["trajectory.intervals=20", f"formulation={formulation}"]
    a = springocp.solve_problem(springocp.load_problem(SCHMIT, sets))
    b = springocp.solve_problem(springocp.load_problem(renamed, sets))
    assert a.success and b.success
    assert math.isclose(a.objective, b.objective, rel_tol=1e-9, abs_tol=1e-12)


def test_collocation_names_that_are_not_identifiers(tmp_path, capsys):
    assert main(["check", CASE_A, "--expand"]) == 0
    renamed = tmp_path / "renamed.yaml"
    renamed.write_text(capsys.readouterr().out.replace("link_joint", "link-joint"))
    sets = ["transcription.collocation.intervals=40"]
    a = springocp.solve_problem(springocp.load_problem(CASE_A, ["collocation.intervals=40"]))
    b = springocp.solve_problem(springocp.load_problem(renamed, sets))
    assert a.success and b.success and math.isclose(a.objective, b.objective, rel_tol=1e-9)


def test_every_shipped_problem_still_checks(capsys):
    for path in sorted(PROBLEMS.glob("*.yaml")):
        assert main(["check", str(path)]) == 0, (path, capsys.readouterr().err)
    assert os.path.isdir(PROBLEMS)


# --- data files and locked joints ---------------------------------------------------------------


def _winter_rows() -> list[str]:
    return (ROOT / "springocp" / "data" / "winter_normal_gait.csv").read_text(encoding="utf-8-sig").splitlines()


def test_gait_table_in_another_layout(tmp_path, capsys):
    """A table in another layout was exit 3 (a StopIteration or an IndexError) and its message echoed a
    cell of the file; now keyed ``data.file``, naming the line and column, never the content."""
    other = tmp_path / "other.csv"
    other.write_text("time,angle,moment\n0,1,2\n")
    assert main(["check", ANKLE, "--set", f"data.file={other}"]) == 2
    assert "Gait cycle duration" in _keyed(capsys, "data.file:")
    rows = _winter_rows()
    line = next(i for i, r in enumerate(rows) if r.split(",")[0].strip().isdigit()) + 5
    cells = rows[line].split(",")
    cells[11] = "SECRET-CELL"
    rows[line] = ",".join(cells)
    tampered = tmp_path / "tampered.csv"
    tampered.write_text("\n".join(rows) + "\n")
    assert main(["check", ANKLE, "--set", f"data.file={tampered}"]) == 2
    err = _keyed(capsys, "data.file:")
    assert f"line {line + 1}, column 12 (ankle moment): not a finite number" in err and "SECRET" not in err


def test_gait_table_copy_reads_the_same():
    """The hardened reader reads the shipped table as before: Winter's 51 samples, T = 1.1396 s, the ankle
    moment at 0 % and 50 % as printed in the CSV."""
    from springocp.workflows.gait_spring import default_data_file, read_gait_table

    period, angle, moment = read_gait_table(default_data_file(), "ankle")
    rows = [r.split(",") for r in _winter_rows() if r.split(",")[0].strip().isdigit()]
    assert period == 1.1396 and angle.size == moment.size == len(rows) == 51
    assert moment[0] == float(rows[0][11]) and moment[25] == float(rows[25][11])
    assert angle[25] == math.radians(float(rows[25][6]))


@pytest.mark.parametrize("file,path", [(SPINDLE, "transcription.position"), (ANKLE, "transcription.prescribed")])
def test_locked_joint_under_position_and_prescribed(tmp_path, capsys, file, path):
    """Was silently ignored; the transcriptions with one joint (or none) have nothing to lock."""
    assert main(["check", file, "--expand"]) == 0
    expanded = tmp_path / "expanded.yaml"
    expanded.write_text(capsys.readouterr().out)
    assert main(["check", str(expanded)]) == 0
    capsys.readouterr()
    assert main(["check", str(expanded), "--set", "locked.nope=0.0"]) == 2
    assert "lock" in _keyed(capsys, "locked.nope:")


def test_payload_default_frame_on_a_urdf_robot(capsys):
    """A payload without ``frame`` on a URDF robot rides the first actuated joint's child link (was the
    non-existent ``shoulder_body``): the same model as naming that link, read from the URDF here."""
    import xml.etree.ElementTree as ET

    from springocp.workflows.system import build_system

    payload = "phases[0].payload={mass: 0.5, com: [0.1, 0.0, 0.0]}"
    assert main(["check", THROW, "--set", payload]) == 0
    problem = springocp.load_problem(THROW, [payload])
    joint = problem.actuation[0].joint
    urdf = ET.parse(PROBLEMS / problem.robot.urdf).getroot()
    child = next(j.find("child").get("link") for j in urdf.findall("joint") if j.get("name") == joint)
    named = springocp.load_problem(THROW, [payload.replace("{mass", "{frame: " + child + ", mass")])
    default, explicit = build_system(problem).robot.model, build_system(named).robot.model
    bare = build_system(springocp.load_problem(THROW)).robot.model
    masses = [[i.mass for i in m.inertias] for m in (default, explicit, bare)]
    assert masses[0] == masses[1] and sum(masses[0]) == pytest.approx(sum(masses[2]) + 0.5)


def test_solver_log_from_the_cli(tmp_path, capsys):
    """``solve`` with ``solver.log: true``: the log in ``<out>/ipopt.log``, mode 0644 under umask 000."""
    out = tmp_path / "o"
    old = os.umask(0)
    try:
        assert main(["solve", CASE_A, "--set", "collocation.intervals=40", "--set", "solver.log=true",
                     "--out", str(out), "--no-figures", "--quiet"]) == 0
    finally:
        os.umask(old)
    log = out / "ipopt.log"
    assert "EXIT: Optimal Solution Found" in log.read_text() and (log.stat().st_mode & 0o777) == 0o644


def test_controls_figure_has_units():
    """controls.png: one panel per control with its unit (case H: θ̇ command in rad/s, σ in rad), not
    one unitless axis (issue 22, defect 15)."""
    import matplotlib

    matplotlib.use("Agg")
    from springocp.report.figures import time_series_figure
    from springocp.workflows.elastic_joint import expanded
    from springocp.workflows.system import build_system

    system = build_system(expanded(springocp.load_problem(str(PROBLEMS / "haddadin_2011_case_h.yaml"))))
    assert system.control_names == ["u", "sigma"] and system.control_units == ["rad/s", "rad"]
    t = np.linspace(0, 1, 5)
    fig = time_series_figure(t, np.ones((5, 2)), system.control_names, "control", units=system.control_units)
    labels = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert labels == ["control [rad/s]", "control [rad]"]
