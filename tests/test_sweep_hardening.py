"""Issue 22, sweeps (defects 8 and 9, build item 6): a sweep survives its own death and distrusts its files.

- SIGTERM / SIGHUP of a running ``springocp sweep``: exit 143 / 129, the tables of what finished written,
  and a resume solves exactly the points not finished (counted), leaving the finished ones untouched.
- SIGKILL of the main process: its pool workers are gone within seconds (their PIDs checked), and a resume
  started at once solves each unfinished point once and reports every point.
- A tampered point (objective edited in result.json, arrays.npz or warm_start.npz deleted) is solved again.
- ``sweep.lock``: a live owner is refused (exit 2, one line naming its PID), a dead owner's lock taken over.
- A sweep file's unsafe ``name:``, a grid of more than 100,000 points, more workers than cores, an alias
  bomb: keyed errors, exit 2. Folders 0755 and files 0644 under umask 000.

Points are Haddadin case A at 40 collocation intervals (~0.1–0.4 s each; the optimum −8·θ̇_max is exact).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from springocp.problem import ProblemError
from springocp.sweep import PoolExecutor, SerialExecutor, SweepSpec, parse_values, plan_sweep, run_sweep
from springocp.sweep.guard import LOCK_FILE, inside, process_start, safe_name, sweep_lock
from springocp.sweep.point import SLOW_ENV
from springocp.sweep.seal import SEAL_FILE, read_sealed

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc, signals and flock: Linux")

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
GRID = "linspace(0.5,2.5,14)"
POINTS = 14
CHILD = "import sys; from springocp.cli import main; sys.exit(main(sys.argv[1:]))"


def _spec(grid: str = GRID) -> SweepSpec:
    return SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40},
                     grid={"motor.velocity_max": parse_values(grid, "test")})


def _start_cli(out: Path, workers: int, slow: int) -> tuple[subprocess.Popen, Path]:
    """``springocp sweep`` of the 14-point grid in a child process (its own session, as a service would be),
    point ``slow`` held in its worker for 300 s (``SLOW_ENV``); returns the process and the hook's marker."""
    marker = out.parent / f"slow-{out.name}"
    args = ["sweep", str(CASE_A), "--set", "collocation.intervals=40", "--grid", f"motor.velocity_max={GRID}",
            "--workers", str(workers), "--out", str(out), "--no-figure", "--quiet"]
    child = subprocess.Popen([sys.executable, "-c", CHILD, *args], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True,
                             env={**os.environ, SLOW_ENV: f"{marker}:{slow}:300"})
    return child, marker


def _sealed(out: Path) -> dict[Path, tuple[int, int]]:
    """The finished point folders (seal holds) -> (mtime_ns, inode) of their result.json."""
    found = {}
    for folder in (out / "points").glob("*"):
        if read_sealed(folder) is not None:
            st = (folder / "result.json").stat()
            found[folder] = (st.st_mtime_ns, st.st_ino)
    return found


def _wait_for(child: subprocess.Popen, marker: Path) -> None:
    """Until a worker holds the slow point (its marker written)."""
    deadline = time.monotonic() + 90
    while not marker.exists() and time.monotonic() < deadline and child.poll() is None:
        time.sleep(0.05)
    assert child.poll() is None, child.communicate()[1]
    assert marker.exists()


def _workers(pid: int) -> list[int]:
    """The pool worker processes (multiprocessing spawn children) of process ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == pid and b"spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    """Process ``pid`` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _resume_solves_only_the_unfinished(out: Path, workers: int) -> None:
    before = _sealed(out)
    assert 1 <= len(before) < POINTS
    resumed = run_sweep(_spec(), out, executor=PoolExecutor(workers), progress=False, figure=False)
    assert resumed.success and resumed.skipped == len(before)
    assert resumed.solves == resumed.solved == POINTS - len(before)  # each unfinished point once, no other
    for folder, stamp in before.items():
        st = (folder / "result.json").stat()
        assert (st.st_mtime_ns, st.st_ino) == stamp  # finished points untouched
    assert [r["state"] for r in resumed.rows] == ["done"] * POINTS
    for row in resumed.rows:
        assert row["objective"] == pytest.approx(-8 * row["motor.velocity_max"], rel=1e-7)


def test_sigterm_stops_workers_writes_tables_exits_143_and_resume_solves_the_rest_once(tmp_path):
    out = tmp_path / "out"
    child, marker = _start_cli(out, workers=2, slow=4)
    _wait_for(child, marker)
    workers = _workers(child.pid)
    assert len(workers) == 2
    child.send_signal(signal.SIGTERM)  # the main process only, as `kill PID` or a service manager
    _, err = child.communicate(timeout=60)
    assert child.returncode == 143, err
    assert "interrupted (SIGTERM)" in err and "re-run the same command to resume" in err and "Traceback" not in err
    assert not any(_alive(pid) for pid in workers)
    finished = _sealed(out)
    rows = (out / "sweep.csv").read_text().splitlines()
    assert sum(line.endswith(",pending") for line in rows) == POINTS - len(finished)
    last = json.loads((out / "sweep.json").read_text())["last_run"]
    assert last["interrupted"] and last["interrupted_by"] == "SIGTERM"
    assert (out / LOCK_FILE).read_text() == ""  # released: no owner recorded
    _resume_solves_only_the_unfinished(out, workers=1)


def test_sighup_is_handled_like_ctrl_c_and_exits_129(tmp_path):
    out = tmp_path / "out"
    child, marker = _start_cli(out, workers=1, slow=1)
    _wait_for(child, marker)
    child.send_signal(signal.SIGHUP)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 129, err
    assert "interrupted (SIGHUP)" in err
    assert json.loads((out / "sweep.json").read_text())["last_run"]["interrupted_by"] == "SIGHUP"
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 1 + POINTS and sum(line.endswith(",done") for line in rows) == 1  # point 0 only
    assert (out / "sweep.md").exists()


def test_sigkill_of_the_main_process_kills_its_workers_and_an_immediate_resume_solves_no_point_twice(tmp_path):
    out = tmp_path / "out"
    child, marker = _start_cli(out, workers=2, slow=3)
    _wait_for(child, marker)
    workers = _workers(child.pid)
    assert len(workers) == 2 and int(marker.read_text()) in workers
    child.kill()
    child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 10  # the slow worker would sleep 300 s more
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers)
    _, err = child.communicate(timeout=30)  # EOF: no orphan holds the pipes
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    _resume_solves_only_the_unfinished(out, workers=2)
    # no folder was written by a worker of the killed run after the resume began: every result names either
    # a killed worker (finished before the kill, untouched above) or a worker of the resume
    for result in (out / "points").glob("*/result.json"):
        worker = json.loads(result.read_text())["provenance"]["sweep"]["worker"]
        assert int(worker.rsplit(":", 1)[1]) != child.pid


def _run_under_umask(mask: int, spec: SweepSpec, out: Path):
    old = os.umask(mask)
    try:
        return run_sweep(spec, out, executor=SerialExecutor(), progress=False, figure=False)
    finally:
        os.umask(old)


def _assert_modes(out: Path) -> None:
    for path in [out, *out.rglob("*")]:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o755 if path.is_dir() else 0o644), path


def test_a_tampered_point_is_solved_again_and_folders_are_0755_files_0644(tmp_path):
    out = tmp_path / "out"
    spec = _spec("0.5,1,2,2.5")
    first = _run_under_umask(0o077, spec, out)
    assert first.success and first.solves == 4
    _assert_modes(out)
    folders = [out / "points" / p.folder for p in first.plan.points]
    edited = json.loads((folders[0] / "result.json").read_text())
    edited["objective"] = 12345.0
    (folders[0] / "result.json").write_text(json.dumps(edited))
    (folders[1] / "arrays.npz").unlink()
    untouched = (folders[2] / "result.json").stat().st_mtime_ns
    shutil.rmtree(folders[3])  # re-created under the other extreme umask
    again = _run_under_umask(0o000, spec, out)
    _assert_modes(out)
    assert (again.solved, again.solves, again.skipped) == (3, 3, 1)
    assert (folders[1] / "arrays.npz").exists() and (folders[2] / "result.json").stat().st_mtime_ns == untouched
    for row, point in zip(again.rows, first.plan.points):
        assert row["state"] == "done"
        assert row["objective"] == pytest.approx(-8 * point.parameters["motor.velocity_max"], rel=1e-7)
    (folders[2] / "warm_start.npz").unlink()  # it seeds continuation: a point without it is not finished
    (folders[0] / SEAL_FILE).unlink()  # unsealed (e.g. written before seals): not finished either
    third = run_sweep(spec, out, executor=SerialExecutor(), progress=False, figure=False)
    assert (third.solved, third.skipped) == (2, 2) and (folders[2] / "warm_start.npz").exists()


LOCK_HOLDER = """
import sys, time
from springocp.sweep.guard import sweep_lock
with sweep_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(120)
"""


def _cli_sweep(out: Path, *extra: str) -> list[str]:
    return ["sweep", str(CASE_A), "--set", "collocation.intervals=40", "--grid", "motor.velocity_max=1",
            "--serial", "--quiet", "--no-figure", "--out", str(out), *extra]


def test_a_live_lock_owner_is_refused_and_a_dead_ones_lock_taken_over(tmp_path, capsys):
    from springocp.cli import main

    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", LOCK_HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        record = json.loads((out / LOCK_FILE).read_text())
        assert record["pid"] == holder.pid and record["start_time"] == process_start(holder.pid) is not None
        assert main(_cli_sweep(out)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("springocp: --out: another sweep")
        assert f"pid {holder.pid}" in err[0]
    finally:
        holder.kill()
        holder.wait()
    # SIGKILLed: its record stays, the owner is dead: the lock is taken over (and released after)
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == holder.pid
    assert main(_cli_sweep(out)) == 0
    assert (out / LOCK_FILE).read_text() == ""
    # a record naming a live process (not holding the flock: e.g. another host's view) is respected unless the
    # start time shows the PID was reused
    live = {"pid": os.getppid(), "start_time": process_start(os.getppid()), "host": socket.gethostname()}
    (out / LOCK_FILE).write_text(json.dumps(live))
    with pytest.raises(ProblemError, match="another sweep"):
        with sweep_lock(out):
            pass
    (out / LOCK_FILE).write_text(json.dumps({**live, "start_time": live["start_time"] + 1}))
    with sweep_lock(out) as stale:
        assert stale["pid"] == live["pid"]
        assert json.loads((out / LOCK_FILE).read_text())["pid"] == os.getpid()


def _sweep_file(tmp_path: Path, text: str, name: str = "bad") -> Path:
    path = tmp_path / f"{name}.sweep.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["../evil", "ABS", "a/b", "..", ".", "x y", "\ud800"])
def test_an_unsafe_sweep_name_is_a_keyed_error(tmp_path, capsys, monkeypatch, name):
    from springocp.cli import main

    cwd = tmp_path / "cwd"  # where out/<name> would land (were the name taken): nothing may appear here
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    name = str(tmp_path / "abs" / "evil") if name == "ABS" else name
    path = _sweep_file(tmp_path, f"name: {json.dumps(name)}\nsweep:\n  problem: {CASE_A}\n"
                                 "  grid: {motor.velocity_max: [1.0]}\n")
    assert main(["sweep", str(path), "--serial", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    if name == "\ud800":  # the bounded YAML reader already refuses a lone surrogate, keyed by file and line
        assert "not valid Unicode at line 1" in err[0]
    else:
        assert err[0].startswith("springocp: name: ") and "not a safe name" in err[0]
    assert list(cwd.iterdir()) == [] and not (tmp_path / "abs").exists()


def test_sizes_and_bad_yaml_are_keyed_errors(tmp_path, capsys):
    from springocp.cli import main

    out = str(tmp_path / "out")
    twice = _sweep_file(tmp_path, "sweep:\n  problem: x.yaml\n  grid: &a {k: 1}\n  grid: *a\n", "twice")
    levels = "".join(f"{k}: &{k} [{','.join([f'*{j}'] * 8)}]\n" for j, k in zip("abcde", "bcdef"))
    bomb = _sweep_file(tmp_path, "a: &a [x,x,x,x,x,x,x,x]\n" + levels + "sweep: {}\n", "bomb")  # 8^6 values
    big = ["--grid", "motor.velocity_max=linspace(0.5,2,400)", "--grid", "joint.stiffness=linspace(10,100,300)"]
    cases = [
        (_cli_sweep(out, *big), "springocp: sweep.grid.motor.velocity_max: 120,000 points"),
        (_cli_sweep(out, "--grid", "joint.stiffness=linspace(10,100,1000000)"), "springocp: --grid joint.stiffness:"),
        (_cli_sweep(out, "--grid", "joint.stiffness=range(0,10000000000000000000000)"), "more than a sweep's"),
        (_cli_sweep(out, "--workers", str((os.cpu_count() or 1) + 1)), "springocp: --workers: "),
        (["sweep", str(twice), "--out", out], "given twice"),
        (["sweep", str(bomb), "--out", out], "alias bomb"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)
    assert not (tmp_path / "out" / "points").exists()  # refused before anything was solved


def test_every_folder_of_a_task_lies_inside_the_output_root(tmp_path):
    assert [safe_name(n) for n in ("a.b-c_1", "...x")] == ["a.b-c_1", "...x"]
    for bad in ("\ud800", "", "a\x00b", "é"):
        with pytest.raises(ProblemError, match="not a safe name"):
            safe_name(bad)
    assert inside(tmp_path, tmp_path / "points" / "a") == (tmp_path / "points" / "a").resolve()
    (tmp_path / "link").symlink_to("/tmp")
    for outside in (tmp_path / ".." / "x", Path("/etc/passwd"), tmp_path / "link" / "x"):
        with pytest.raises(ProblemError, match="outside the output folder"):
            inside(tmp_path, outside)
    # a point folder (or the lock) planted as a symlink out of the sweep's folder: refused before any solve
    plan = plan_sweep(_spec("1"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    (out / "points").mkdir(parents=True)
    (out / "points" / plan.points[0].folder).symlink_to(elsewhere)
    with pytest.raises(ProblemError, match="outside the output folder"):
        run_sweep(plan, out, executor=SerialExecutor(), progress=False, figure=False)
    (out / "points" / plan.points[0].folder).unlink()
    (out / LOCK_FILE).unlink()
    (out / LOCK_FILE).symlink_to(elsewhere / "victim")
    with pytest.raises(ProblemError, match="cannot open"):
        run_sweep(plan, out, executor=SerialExecutor(), progress=False, figure=False)
    assert list(elsewhere.iterdir()) == []
