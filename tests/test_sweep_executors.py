"""The sweep executors in worker processes: pool and Dask agree with each other, with the serial executor and
with a direct solve of the same overrides; a killed pool worker loses only its in-flight point; Ctrl-C
stops a sweep cleanly and the re-run solves only what had not finished (counted, and the finished
``result.json`` files untouched).

Points are Haddadin case A at 40 collocation intervals (~0.1–0.4 s each on 2 shared cores).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import springocp
from springocp.sweep import DaskExecutor, PoolExecutor, SerialExecutor, SweepSpec, parse_values, run_sweep
from springocp.sweep.point import CRASH_ENV

ROOT = Path(__file__).resolve().parents[1]
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
SPEC = SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40},
                 grid={"motor.velocity_max": [0.5, 1.0, 2.0], "joint.stiffness": [50, 200]})


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    return run_sweep(SPEC, tmp_path_factory.mktemp("pool"), executor=PoolExecutor(2), progress=False)


def _by_point(run):
    return {r["point"]: (r["status"], r["success"], r["objective"], r["iterations"]) for r in run.rows}


def test_pool_dask_and_serial_give_the_same_results(pool_run, tmp_path):
    assert pool_run.success and pool_run.solves == 6 and pool_run.restarts == 0
    dask_run = run_sweep(SPEC, tmp_path / "dask", executor=DaskExecutor(2), progress=False)
    serial_run = run_sweep(SPEC, tmp_path / "serial", executor=SerialExecutor(), progress=False)
    assert dask_run.success and dask_run.executor.startswith("dask (LocalCluster, 2 workers")
    pool, dask, serial = _by_point(pool_run), _by_point(dask_run), _by_point(serial_run)
    assert set(pool) == set(dask) == set(serial) and len(pool) == 6
    for point, (status, success, objective, iterations) in pool.items():
        for other in (dask[point], serial[point]):
            assert other[:2] == (status, success) and other[3] == iterations
            assert other[2] == pytest.approx(objective, rel=1e-12, abs=0)
    # the work really was spread over two processes
    workers = {json.loads(p.read_text())["provenance"]["sweep"]["worker"]
               for p in (tmp_path / "dask" / "points").glob("*/result.json")}
    assert len(workers) == 2


def test_every_point_equals_a_direct_solve(pool_run):
    """Independent check: each point's overrides, as its result.json records them, solved by the API."""
    for point in pool_run.plan.points:
        data = json.loads((pool_run.out / "points" / point.folder / "result.json").read_text())
        overrides = data["provenance"]["overrides"]
        assert overrides == point.overrides
        direct = springocp.solve_problem(springocp.load_problem(CASE_A, overrides))
        assert direct.success and data["success"]
        assert data["objective"] == pytest.approx(direct.objective, rel=1e-12, abs=0)
        # and the physics: q̇(t_f) = 2k·θ̇_max with k = 4 half periods, whatever the stiffness
        assert data["objective"] == pytest.approx(-8 * point.parameters["motor.velocity_max"], rel=1e-7)


def test_a_killed_pool_worker_loses_only_its_point(tmp_path, monkeypatch):
    marker = tmp_path / "crashed"
    monkeypatch.setenv(CRASH_ENV, f"{marker}:2")  # the worker that picks up point 2 dies with os._exit, once
    run = run_sweep(SPEC, tmp_path / "out", executor=PoolExecutor(2), progress=False)
    assert marker.exists()
    assert run.restarts == 1
    assert run.success and run.solved == 6
    assert run.solves == 6  # no point was solved twice: the other worker's in-flight point went on
    crashed_pid = int(marker.read_text())
    record = json.loads((tmp_path / "out" / "points" / run.plan.points[2].folder / "result.json").read_text())
    assert record["success"] and not record["provenance"]["sweep"]["worker"].endswith(f":{crashed_pid}")


CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever the parent ignored
from springocp.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_interrupted_sweep_resumes_without_resolving_finished_points(tmp_path):
    out = tmp_path / "out"
    args = [str(CASE_A), "--set", "collocation.intervals=40", "--grid", "motor.velocity_max=linspace(0.5,2.5,12)",
            "--workers", "1", "--out", str(out), "--no-figure"]
    child = subprocess.Popen([sys.executable, "-c", CHILD, "sweep", *args], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while len(list(out.glob("points/*/result.json"))) < 3 and time.monotonic() < deadline and child.poll() is None:
        time.sleep(0.05)
    os.killpg(child.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = child.communicate(timeout=30)
    assert child.returncode == 130, err
    assert "re-run the same command to resume" in err
    finished = {p: (p.stat().st_mtime_ns, p.stat().st_ino) for p in out.glob("points/*/result.json")}
    assert 3 <= len(finished) < 12
    rows = (out / "sweep.csv").read_text().splitlines()
    assert sum(line.endswith(",pending") for line in rows) == 12 - len(finished)
    # resume (through the API, counting solves)
    spec = SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40},
                     grid={"motor.velocity_max": parse_values("linspace(0.5,2.5,12)", "test")})
    resumed = run_sweep(spec, out, executor=PoolExecutor(1), progress=False, figure=False)
    assert resumed.success and resumed.skipped == len(finished)
    assert resumed.solves == resumed.solved == 12 - len(finished)
    for path, stamp in finished.items():
        assert (path.stat().st_mtime_ns, path.stat().st_ino) == stamp  # untouched
    assert all(math.isfinite(r["objective"]) for r in resumed.rows)


def test_a_point_that_keeps_killing_its_worker_is_recorded_failed_then_retried(tmp_path, monkeypatch):
    marker = tmp_path / "crashed"
    monkeypatch.setenv(CRASH_ENV, f"{marker}:0")
    spec = SweepSpec(problem=CASE_A, fixed={"collocation.intervals": 40}, grid={"motor.velocity_max": [1.0, 2.0]})
    run = run_sweep(spec, tmp_path / "out", executor=PoolExecutor(1, max_crashes=1), progress=False, figure=False)
    assert run.restarts == 1 and run.failed == 1 and not run.success
    assert [r["status"] for r in run.rows] == ["worker_crashed", "Solve_Succeeded"]
    retry = run_sweep(spec, tmp_path / "out", executor=PoolExecutor(1), retry_failed=True, progress=False,
                      figure=False)  # the hook fires once only: the retry solves it
    assert retry.success and (retry.solved, retry.skipped) == (1, 1)
