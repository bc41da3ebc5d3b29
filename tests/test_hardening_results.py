"""Issue 22, results side: results first (a closed stdout, a failing realization or export never loses a
solved result), one output root (safe names, paths inside --out, modes 0644/0755 under umask 000), a
``verify`` that notices tampering (hashes and re-computation to 1e-8), and the minor defects (CSV recipe,
the electrical label, controls.png's axes, ``check --expand`` keeping ``multistart``).

Each test compares with something computed independently of the code under test (the hashes with
hashlib on the file bytes, the CSV with numpy's own reader, the spools' tension from their columns)."""

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from springocp.cli import main
from springocp.report.result import RESULT_FILE, Result, canonical_sha256, save_exports

ROOT = Path(__file__).resolve().parents[1]
CASE_A = str(ROOT / "problems" / "haddadin_2011_case_a.yaml")
ARM = str(ROOT / "problems" / "arm_3dof_waypoints.yaml")
FAST = ["--set", "collocation.intervals=20"]


def _cable_problem() -> dict:
    """tests/test_outputs.py's fixed-trajectory shoulder + slide (closed-form springs, no NLP), the shoulder
    moved from 0.5 to 2.5 rad: gravity's torque, which its spring takes, changes sign at π/2."""
    sys.path.insert(0, str(Path(__file__).parent))
    from test_outputs import two_joint_problem

    p = two_joint_problem()
    p["name"] = "cable"
    p["springs"][0]["range"] = [0.3, 2.7]
    p["constraints"]["initial_state"]["q"] = [0.5, 0.0]
    p["constraints"]["final_state"]["q"] = [2.5, 0.2]
    p["output"] = {"animation": False}
    return p


def _write_yaml(path: Path, data: dict) -> str:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


# --- A. results first -----------------------------------------------------------------------------------------


def test_closed_stdout_keeps_the_result(tmp_path):
    """stdout's reader is gone before the solve prints a line (``… | head -2`` at its worst): exit 0, no
    traceback, result.json / arrays.npz / warm_start.npz on disk and readable."""
    out = tmp_path / "o"
    read, write = os.pipe()
    os.close(read)  # nobody will ever read: every write to stdout is EPIPE
    try:
        proc = subprocess.run([sys.executable, "-m", "springocp.cli", "solve", CASE_A, *FAST, "--no-figures",
                               "--quiet", "--out", str(out)], stdout=write, stderr=subprocess.PIPE, text=True,
                              timeout=300, cwd=ROOT)
    finally:
        os.close(write)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr, proc.stderr
    for name in ("result.json", "arrays.npz", "warm_start.npz"):
        assert (out / name).is_file(), name
    back = Result.read(out)
    assert back.success and back.verification["passed"] and back.solves is not None


def test_spring_whose_torque_changes_sign_is_realized(tmp_path):
    """The designed shoulder torque changes sign on the visited range: the spool file holds a pair of
    cables that both pull (radii and elongations > 0) and whose torques add up to the design."""
    out = tmp_path / "o"
    assert main(["solve", _write_yaml(tmp_path / "cable.yaml", _cable_problem()), "--out", str(out), "--quiet"]) == 0
    data = json.loads((out / RESULT_FILE).read_text())
    names = (out / "spring_shoulder_spool.csv").read_text().splitlines()[0].split(",")
    cols = np.genfromtxt(out / "spring_shoulder_spool.csv", delimiter=",", names=True, comments="#")
    designed = cols["torque_designed"]
    assert designed.min() < 0 < designed.max()  # the case: one cable could not do it
    assert data["metrics"]["spring_realization"]["shoulder"]["mode"] == "antagonistic"
    assert {"radius_2", "elongation_2"} <= set(names)
    for i in (1, 2):
        assert np.all(cols[f"radius_{i}"] > 0) and np.all(cols[f"elongation_{i}"] > 0)
    total = cols["torque_1"] + cols["torque_2"]
    assert np.max(np.abs(total - designed)) / np.max(np.abs(designed)) < 1e-5


def test_near_zero_positive_torque_gets_positive_preloads():
    """0 < min w < 0.1 max w: the old split c = −min w + δ(max w − min w) gave the counter cable a
    negative tension (``ValueError: a cable only pulls``, issue 22 defect 12); both preloads are positive."""
    from springocp.analysis.realization import realize_spring

    q = np.linspace(0.0, 1.0, 2001)
    for w in (0.099 + 0.901 * q, -(0.099 + 0.901 * q)):
        real = realize_spring(q, w, "j")
        assert real.mode == "antagonistic"
        for sp in real.spools:  # a cable's tension k s with s > 0, and its arm r > 0
            assert sp.stiffness > 0 and np.all(sp.elongation > 0) and np.all(sp.radius > 0)
        assert np.max(np.abs(sum(sp.torque for sp in real.spools) - w)) < 1e-6


def test_a_failing_realization_or_export_never_fails_the_run(tmp_path, monkeypatch, capsys):
    """Every spool raises (what the UR10 hit): the solve still exits 0 with its result, the spring is
    ``unrealized`` with a note in result.json and in the summary; an export that raises is a note."""
    import springocp.analysis.realization as rz

    def refuse(*args, **kwargs):
        raise ValueError("a cable only pulls: the torque must be positive on the whole range (min -0.117)")

    monkeypatch.setattr(rz, "spool_for", refuse)
    out = tmp_path / "o"
    assert main(["solve", _write_yaml(tmp_path / "cable.yaml", _cable_problem()), "--out", str(out), "--quiet"]) == 0
    data = json.loads((out / RESULT_FILE).read_text())
    entry = data["metrics"]["spring_realization"]["shoulder"]
    assert entry["mode"] == "unrealized" and "a cable only pulls" in entry["note"]
    assert "note: spring shoulder: not realized" in capsys.readouterr().out
    assert (out / "arrays.npz").is_file() and (out / "spring_shoulder.csv").is_file()

    def broken(path):
        raise OSError("disk full")

    result = Result("p", "system", "f", "ok", True, 1.0, arrays={"t": np.arange(3.0)},
                    exports={"good.csv": lambda p: Path(p).write_text("a\n1\n"), "bad.csv": broken})
    result.write(tmp_path / "w")
    written = json.loads((tmp_path / "w" / RESULT_FILE).read_text())
    assert written["files"] == ["good.csv"] and "bad.csv not written (OSError: disk full)" in written["notes"][0]
    assert not (tmp_path / "w" / "bad.csv").exists()


# --- B. one output root -----------------------------------------------------------------------------------------


UNSAFE = ["/ABS/dir", "../../x", "\ud800", "..", ".", "a/b", "evil name", "x\\y", ""]


@pytest.mark.parametrize("name", [n for n in UNSAFE if n])
def test_default_folder_name_is_checked(name):
    """The check where the folder name is made (a name reaching it by any route: file, --set, API)."""
    from springocp.cli import _default_out
    from springocp.problem import ProblemError

    with pytest.raises(ProblemError) as exc:
        _default_out(name, "p.yaml")
    assert exc.value.path == "name" and "\n" not in exc.value.message
    assert _default_out("ok_Name-1.2", "p.yaml") == Path("out") / "ok_Name-1.2"
    assert _default_out(None, "dir/my file.yaml") == Path("out") / "my_file"  # no name: the stem, slugged


@pytest.mark.parametrize("name", ["/ABS/dir", "../../x", "\ud800", "..", "a/b", "evil name"])
def test_unsafe_name_is_a_keyed_error(tmp_path, monkeypatch, capsys, name):
    """Without --out the folder is out/<name>: a name that is not one [A-Za-z0-9_.-] component is refused
    with the key ``name`` (exit 2) before anything is created."""
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    name = name.replace("/ABS", str(tmp_path / "abs"))
    problem = yaml.safe_load(Path(CASE_A).read_text())
    problem["name"] = name
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(problem, allow_unicode=False))
    assert main(["solve", str(path), *FAST, "--no-figures", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    key = f"springocp: {path}: " if name == "\ud800" else "springocp: name: "  # the YAML reader refuses it first
    assert err.startswith(key) and len(err.splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "p.yaml"]  # no x/, no abs/
    assert list(work.iterdir()) == []  # not even out/


def test_files_inside_out_with_fixed_modes_under_umask_000(tmp_path):
    """Under umask 000 every file written is 0644 and every folder created 0755 (the new parents too), and
    each resolves inside --out."""
    out = tmp_path / "new" / "deeper"
    old = os.umask(0)
    try:
        assert main(["solve", CASE_A, *FAST, "--quiet", "--out", str(out)]) == 0
    finally:
        os.umask(old)
    data = json.loads((out / RESULT_FILE).read_text())
    assert data["figures"], "figures were written"
    for folder in (tmp_path / "new", out):
        assert oct(folder.stat().st_mode & 0o777) == "0o755"
    root = out.resolve()
    for path in out.rglob("*"):
        assert root in path.resolve().parents
        assert oct(path.stat().st_mode & 0o777) == ("0o755" if path.is_dir() else "0o644"), path
    assert not any(p.name.startswith(".") for p in out.iterdir())  # no temporary left


def test_file_names_are_slugged_and_kept_inside(tmp_path):
    """A joint called ``../../evil`` names ``spring_.._.._evil.csv`` inside the folder; a link pointing out of
    it is refused (a note), nothing is written outside."""
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (out / "link.csv").symlink_to(outside / "target.csv")
    notes: list[str] = []
    written = save_exports(out, {"spring_../../evil.csv": lambda p: Path(p).write_text("x\n"),
                                 "link.csv": lambda p: Path(p).write_text("x\n")}, notes)
    assert written == ["spring_.._.._evil.csv"] and (out / "spring_.._.._evil.csv").is_file()
    assert not (tmp_path / "evil.csv").exists() and not (outside / "target.csv").exists()
    assert len(notes) == 1 and "outside the output folder" in notes[0]


# --- C. verify notices -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("verify") / "case_a"
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--quiet", "--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def solved_arm(tmp_path_factory):
    folder = tmp_path_factory.mktemp("verify") / "arm"
    assert main(["solve", ARM, "--no-figures", "--quiet", "--out", str(folder)]) == 0
    return folder


def _tampered(source: Path, tmp_path: Path, edit, rehash: bool = False) -> Path:
    """A copy of a result folder edited by ``edit(data, arrays)``; ``rehash``: the hashes in provenance
    recomputed after the edit (a tamperer who knows them), so only the re-computation can notice."""
    folder = tmp_path / "t"
    shutil.copytree(source, folder)
    data = json.loads((folder / RESULT_FILE).read_text())
    with np.load(folder / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    if edit(data, arrays):
        np.savez(folder / "arrays.npz", **arrays)
    if rehash:
        prov = data["provenance"]
        prov["arrays_sha256"] = hashlib.sha256((folder / "arrays.npz").read_bytes()).hexdigest()
        prov["problem_sha256"] = hashlib.sha256(json.dumps(prov["problem"], sort_keys=True).encode()).hexdigest()
        prov["record_sha256"] = canonical_sha256({k: data[k] for k in
                                                  ("status", "success", "objective", "metrics", "details")})
    (folder / RESULT_FILE).write_text(json.dumps(data))
    return folder


def test_hashes_are_the_files(solved):
    """provenance's hashes are SHA-256 of arrays.npz's bytes and of the stored problem's canonical JSON."""
    data = json.loads((solved / RESULT_FILE).read_text())
    prov = data["provenance"]
    assert prov["arrays_sha256"] == hashlib.sha256((solved / "arrays.npz").read_bytes()).hexdigest()
    assert prov["problem_sha256"] == hashlib.sha256(json.dumps(prov["problem"], sort_keys=True).encode()).hexdigest()


def test_untampered_result_verifies(solved, tmp_path, capsys):
    assert main(["verify", str(_tampered(solved, tmp_path, lambda d, a: False))]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith(": verified") and "verification: passed" in out


def _scale_objective(d, a):
    d["objective"] *= 1 + 1e-6


def _change_metric(d, a):
    d["metrics"]["final_time"] *= 1 + 1e-9


def _scale_final_speed(d, a):
    a["states"][:, -1] *= 1.01  # every state at the end by 1 %, the final link speed (the objective) too
    return True


def _double_velocity_bound(d, a):
    d["provenance"]["problem"]["actuation"][0]["actuator"]["velocity_max"] *= 2


@pytest.mark.parametrize("edit", [_scale_objective, _change_metric, _scale_final_speed, _double_velocity_bound])
def test_each_tampering_fails_verify(solved, tmp_path, capsys, edit):
    assert main(["verify", str(_tampered(solved, tmp_path, edit))]) == 1
    out = capsys.readouterr().out
    assert out.splitlines()[0].endswith(": NOT VERIFIED") and "verification: FAILED" in out


@pytest.mark.parametrize("edit, check", [(_scale_objective, "recomputed_objective"),
                                         (_scale_final_speed, "recomputed_objective")])
def test_recomputation_notices_without_the_hashes(solved, tmp_path, capsys, edit, check):
    """With the hashes recomputed after the edit, the same arithmetic still sees a 1e-6 objective."""
    assert main(["verify", str(_tampered(solved, tmp_path, edit, rehash=True))]) == 1
    out = capsys.readouterr().out
    assert f"{check}: " in out and out.split(f"{check}: ")[1].split("\n")[0].endswith("FAILED")


def test_hermite_metric_recomputed(solved_arm, tmp_path, capsys):
    """The arm's cost_actuator edited by 1e-6 (hashes recomputed): the Gauss–Legendre re-computation on the
    nodes fails it; untouched, it agrees to 1e-12."""
    assert main(["verify", str(solved_arm)]) == 0
    out = capsys.readouterr().out
    value = float(out.split("recomputed_cost_actuator: ")[1].split()[0])
    assert value < 1e-12

    def edit(d, a):
        d["metrics"]["cost_actuator"] *= 1 + 1e-6

    assert main(["verify", str(_tampered(solved_arm, tmp_path, edit, rehash=True))]) == 1
    out = capsys.readouterr().out
    assert out.split("recomputed_cost_actuator: ")[1].split("\n")[0].endswith("FAILED")


def test_not_verified_solve_exits_4_and_says_so_first(tmp_path, monkeypatch, capsys):
    import springocp.workflows as wf
    from springocp.analysis.verification import block, check

    monkeypatch.setattr(wf, "verify", lambda problem, result: block("planted", {"x": check(1.0, 0.5)}))
    out = tmp_path / "o"
    assert main(["solve", CASE_A, *FAST, "--no-figures", "--quiet", "--out", str(out)]) == 4
    captured = capsys.readouterr()
    assert captured.out.splitlines()[0].startswith("solved, NOT VERIFIED: ")
    assert "not verified" in captured.err and (out / RESULT_FILE).is_file()


# --- D. minor -----------------------------------------------------------------------------------------------------


def test_csv_recipe_of_the_readme(tmp_path):
    """The README's recipe, literally, on every CSV written: the names are the header's, the rows the file's."""
    from springocp.problem import validate_problem
    from springocp.workflows import run_problem

    result = run_problem(validate_problem(_cable_problem()))
    result.write(tmp_path)
    csvs = [n for n in json.loads((tmp_path / RESULT_FILE).read_text())["files"] if n.endswith(".csv")]
    assert len(csvs) == 5
    readme = (ROOT / "README.md").read_text()
    assert 'numpy.genfromtxt(path, delimiter=",", names=True, comments="#")' in readme
    for name in csvs:
        path = tmp_path / name
        data = np.genfromtxt(path, delimiter=",", names=True, comments="#")
        lines = path.read_text().splitlines()
        rows = [ln for ln in lines[1:] if not ln.startswith("#")]
        assert list(data.dtype.names) == lines[0].split(",")
        assert data.shape == (len(rows),)
        first = np.array(rows[0].split(","), float)
        assert np.array_equal(np.array(list(data[0])), first)


def test_electrical_objective_label():
    result = Result("p", "system", "f", "ok", True, 2.0, metrics={"objective_terms": {"effort": 2.0}},
                    provenance={"problem": {"cost": [{"term": "electrical_energy", "weight": 1.0}]}})
    assert "objective terms: electrical_energy 2" in result.summary()
    assert "effort" not in result.summary()
    plain = Result("p", "system", "f", "ok", True, 2.0, metrics={"objective_terms": {"effort": 2.0}},
                   provenance={"problem": {"cost": {"type": "effort"}}})
    assert "objective terms: effort 2" in plain.summary()
    both = Result("p", "system", "f", "ok", True, 3.0, metrics={"objective_terms": {"effort": 2.0, "running": 1.0}},
                  provenance={"problem": {"cost": [{"term": "effort"}, {"term": "electrical_energy"}]}})
    assert "objective terms: effort 2, running 1" in both.summary()  # a real effort term keeps its name


def test_controls_of_different_units_get_their_own_axes():
    from springocp.report.figures import time_series_figure

    t = np.linspace(0, 1, 5)
    fig = time_series_figure(t, np.column_stack([t, 2 * t]), ["θ̇_d [rad/s]", "σ [N m/rad]"], "control")
    assert len([ax for ax in fig.axes if ax.lines]) == 2
    same = time_series_figure(t, np.column_stack([t, 2 * t]), ["a", "b"], "velocity [rad/s]")
    assert len(same.axes) == 1


def test_check_expand_keeps_multistart(capsys):
    assert main(["check", CASE_A, "--expand", "--set", "multistart.starts=3", "--set", "multistart.seed=7"]) == 0
    expanded = yaml.safe_load(capsys.readouterr().out)
    assert expanded["kind"] == "system"
    assert expanded["multistart"]["starts"] == 3 and expanded["multistart"]["seed"] == 7
    # and the provenance of a run records the same block (and its seed)
    import springocp
    from springocp.report.provenance import problem_provenance

    record = problem_provenance(springocp.load_problem(CASE_A, ["multistart.starts=3", "multistart.seed=7"]))
    assert record["seed"] == 7 and record["problem"]["multistart"]["starts"] == 3


def test_reproduce_tables_are_written_atomically(tmp_path, monkeypatch):
    """A table write that dies half way leaves the previous table whole and no temporary; a finished one is
    0644 in a 0755 folder under umask 000."""
    from springocp.reproduce.common import write_table

    folder = tmp_path / "tables"
    write_table(folder, "t", "| old |\n", {"v": 1})
    real = Path.write_text

    def dies_half_way(self, text, *args, **kwargs):
        real(self, text[: len(text) // 2], *args, **kwargs)
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", dies_half_way)
    with pytest.raises(OSError):
        write_table(folder, "t", "| new new new new |\n", {"v": 2})
    monkeypatch.undo()
    assert (folder / "t.md").read_text() == "| old |\n" and json.loads((folder / "t.json").read_text()) == {"v": 1}
    assert sorted(p.name for p in folder.iterdir()) == ["t.json", "t.md"]
    old = os.umask(0)
    try:
        write_table(tmp_path / "fresh", "t", "| a |\n", {"v": 3})
    finally:
        os.umask(old)
    assert oct((tmp_path / "fresh").stat().st_mode & 0o777) == "0o755"
    assert {oct(p.stat().st_mode & 0o777) for p in (tmp_path / "fresh").iterdir()} == {"0o644"}
