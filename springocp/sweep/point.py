"""Solving one sweep point, in whatever process an executor runs it: every start, the best one written.

:func:`solve_point` takes a plain ``task`` mapping (picklable, JSON-able: it travels to process-pool and
Dask workers) and returns a small ``outcome`` mapping; the point's folder is a normal result folder
(``result.json`` written atomically and last, through :meth:`springocp.report.Result.write`) whose
``provenance.sweep`` records the point (see :func:`point_record`). It never raises: an exception in a
start is that start's status ``error``; a point whose every start failed to run still gets a
``result.json`` (status ``error``), so a re-run knows it was tried (``--retry-failed`` re-runs it).

Build once, solve many: with ``task["build_once"]`` (the default) every solve of the point runs inside
:func:`springocp.solve.nlp.reusing_solvers` on the worker process's solver cache, so a point (or start)
whose NLP graph an earlier point of this worker compiled re-solves that solver with its own start,
bounds and parameter values; there the model values are CasADi parameters of the graph (``build_system``),
so one solver serves every value of a model key (``tests/test_build_once.py`` compares with every point
rebuilt, its values constants: the same objectives to 1e-9).
Each start records ``solver_builds``, ``solver_reuses`` and the ``graphs`` (16-hex graph keys) it solved;
the sweep derives from them which grid keys change the NLP (:func:`springocp.sweep.tables.key_roles`).

Test hook (fault injection, used by ``tests/test_sweep*.py``): with ``SPRINGOCP_SWEEP_TEST_CRASH`` set
to ``<marker file>:<point index>``, the worker process (never the main process) that picks up that point
creates the marker and dies with ``os._exit`` — once, because the marker then exists. With
``SPRINGOCP_SWEEP_TEST_SLOW`` set to ``<marker file>:<point index>:<seconds>``, a worker process that picks up
that point writes its PID to the marker and sleeps that long before solving it (every time): a point still
in flight when a test kills the sweep.
"""

from __future__ import annotations

import contextlib
import math
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

from springocp.sweep.guard import make_dirs
from springocp.sweep.seal import unseal, write_sealed
from springocp.workflows.multistart import BEST_RTOL, at_best

CRASH_ENV = "SPRINGOCP_SWEEP_TEST_CRASH"
SLOW_ENV = "SPRINGOCP_SWEEP_TEST_SLOW"
__all__ = ["BEST_RTOL", "solve_point"]


def _maybe_crash(task: dict) -> None:
    """The fault-injection hook (module docstring): only in a child process, only once."""
    spec = os.environ.get(CRASH_ENV)
    if not spec or ":" not in spec:
        return
    import multiprocessing

    if multiprocessing.parent_process() is None:
        return  # never kill the main process (serial executor)
    marker, index = spec.rsplit(":", 1)
    if str(task.get("index")) != index.strip():
        return
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    os.write(fd, f"{os.getpid()}\n".encode())
    os.close(fd)
    os._exit(17)


def _maybe_sleep(task: dict) -> None:
    """The slow-point hook (module docstring): only in a child process."""
    spec = os.environ.get(SLOW_ENV, "")
    parts = spec.rsplit(":", 2)
    import multiprocessing

    if len(parts) != 3 or multiprocessing.parent_process() is None or str(task.get("index")) != parts[1].strip():
        return
    Path(parts[0]).write_text(f"{os.getpid()}\n")
    time.sleep(float(parts[2]))


def point_record(task: dict, starts: list[dict], best: int | None, wall_s: float) -> dict[str, Any]:
    """``provenance.sweep`` of a point's ``result.json``: what the sweep needs to skip or tabulate it."""
    best_obj = starts[best]["objective"] if best is not None else math.nan
    ok = [s for s in starts if s["success"]]
    return {
        "id": task["id"], "key": task["key"], "index": task["index"], "sweep": task.get("sweep", ""),
        "base": task["problem"], "base_sha256": task["base_sha256"],
        "parameters": task["parameters"], "overrides": task["overrides"],
        "starts": starts, "best_start": best,
        "starts_at_best": sum(at_best(s["objective"], best_obj) for s in ok) if best is not None else 0,
        "successful_starts": len(ok), "wall_s": wall_s,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def failure_result(task: dict, status: str, message: str, starts: list[dict] | None = None, wall_s: float = 0.0):
    """A :class:`springocp.report.Result` for a point that produced no solve (all starts raised, or its
    worker died too often): status ``status``, success false, objective NaN."""
    from springocp.report import Result
    from springocp.report.provenance import versions

    result = Result(problem=task.get("name", ""), kind=task.get("kind", ""), formulation="", status=status,
                    success=False, objective=math.nan, message=message, source=task["problem"])
    result.provenance = {"overrides": list(task["overrides"]),
                         "source": {"path": task["problem"], "resolved": task["problem"],
                                    "sha256": task["base_sha256"]},
                         "versions": dict(versions()), "command": list(task.get("command") or []),
                         "sweep": point_record(task, starts or [], None, wall_s)}
    return result


def _outcome(task: dict, result, solves: int, wall_s: float, record: dict) -> dict[str, Any]:
    objective = float(result.objective) if result.objective is not None else math.nan
    builds = sum(int(s.get("solver_builds") or 0) for s in record["starts"])
    reuses = sum(int(s.get("solver_reuses") or 0) for s in record["starts"])
    return {"id": task["id"], "index": task["index"], "status": result.status, "success": bool(result.success),
            "objective": objective, "iterations": int(result.iterations or 0), "wall_s": wall_s,
            "solves": solves, "starts_at_best": record["starts_at_best"], "worker": record["worker"],
            "solver_builds": builds, "solver_reuses": reuses}


def solve_point(task: dict) -> dict[str, Any]:
    """Solve every start of one point, write the best start's result to ``task["folder"]``, return the outcome
    (id, index, status, success, objective, iterations, wall_s, solves, starts_at_best, worker)."""
    _maybe_crash(task)
    _maybe_sleep(task)
    t0 = time.perf_counter()
    try:
        return _solve_point(task, t0)
    except BaseException as exc:  # noqa: BLE001 - a worker reports, it never dies of a point
        if isinstance(exc, KeyboardInterrupt):
            raise
        wall = time.perf_counter() - t0
        message = f"{exc.__class__.__name__}: {exc}"
        result = failure_result(task, "error", message, wall_s=wall)
        try:
            write_sealed(result, task["folder"])
        except OSError:
            pass
        return {"id": task["id"], "index": task["index"], "status": "error", "success": False,
                "objective": math.nan, "iterations": 0, "wall_s": wall, "solves": 0, "starts_at_best": 0,
                "worker": f"{socket.gethostname()}:{os.getpid()}", "error": traceback.format_exc(limit=3)}


def best_start(starts: list[dict], ran: list[bool]) -> int | None:
    """The kept start: the lowest objective of the successful starts; without a success the lowest finite
    objective of a start that ran (produced a result), else the first that ran; None if none ran."""
    candidates = [k for k, s in enumerate(starts) if s["success"] and math.isfinite(s["objective"])]
    if not candidates:
        candidates = [k for k, s in enumerate(starts) if ran[k] and math.isfinite(s["objective"])]
        candidates = candidates or [k for k in range(len(starts)) if ran[k]]
    if not candidates:
        return None
    return min(candidates, key=lambda k: starts[k]["objective"] if math.isfinite(starts[k]["objective"]) else math.inf)


def _solved_start(folder: Path) -> tuple[dict[str, Any], dict[str, Any], bool]:
    """A one-start task's folder: its start entry (with ``worker``; a failure entry if it holds no start),
    its ``provenance.sweep`` and whether the start ran (produced a result)."""
    from springocp.sweep.tables import read_point

    data = read_point(folder) or {}
    record = (data.get("provenance") or {}).get("sweep") or {}
    entry = dict((record.get("starts") or [{}])[0]) or {
        "status": data.get("status", "error"), "success": False, "objective": math.nan, "iterations": 0,
        "time_s": 0.0, "message": data.get("message", "")}
    entry["worker"] = record.get("worker", "")
    return entry, record, bool(record.get("starts")) and entry["status"] != "error"


def merge_starts(task: dict, start_folders: list[Path], previous: dict | None = None) -> dict[str, Any]:
    """One task per (point, start): the point's result from its starts' folders (each a one-start point
    written by :func:`solve_point`), as :func:`solve_point` writes it for all starts at once — the best
    start's result (verified here when the task verifies), ``provenance.sweep`` over every start, the
    point's wall time the sum of its starts'. ``previous``: the ``provenance.sweep`` of the point's folder
    when it was finished with some of the starts (a sweep given more starts): those starts are taken from it
    (the recorded best's result from the point's folder, kept as it is when it stays best) and only the
    others from their folders. Returns the point's outcome (``solves`` 0: counted per start)."""
    import shutil

    from springocp.report import Result, invalidate_result

    recorded = {tuple(s.get("overrides") or []): s for s in (previous or {}).get("starts") or [] if not s.get("from")}
    kept = (previous or {}).get("best_start")
    kept = tuple(previous["starts"][kept].get("overrides") or []) if kept is not None else None
    starts: list[dict] = []
    ran: list[bool] = []
    sources: list[Path | None] = []
    wall = float((previous or {}).get("wall_s") or 0.0)
    for k, (folder, extra) in enumerate(zip(start_folders, task["starts"])):
        if tuple(extra) in recorded:
            entry = dict(recorded[tuple(extra)])
            entry.setdefault("worker", (previous or {}).get("worker", ""))
            ran.append(entry.get("status") != "error")
            sources.append(Path(task["folder"]) if tuple(extra) == kept else None)
        else:
            entry, record, solved = _solved_start(folder)
            ran.append(solved)
            sources.append(folder)
            wall += float(record.get("wall_s") or 0.0)
        entry.update({"start": k, "overrides": list(extra)})
        entry["objective"] = float(entry.get("objective") if entry.get("objective") is not None else math.nan)
        starts.append(entry)
    best = best_start(starts, ran)
    if best is None or sources[best] is None:
        result = failure_result(task, "error", "; ".join(s.get("message", "") for s in starts), starts, wall)
    else:
        result = Result.read(sources[best])
        if task.get("verify", True) and sources[best] != Path(task["folder"]):
            import springocp

            verify_result(springocp.load_problem(task["problem"], list(task["overrides"]) + list(task["starts"][best])),
                          result)
        result.provenance["command"] = list(task.get("command") or [])
        result.provenance["sweep"] = point_record(task, starts, best, wall)
    if best is None or sources[best] != Path(task["folder"]):
        invalidate_result(Path(task["folder"]))  # the folder's files change: never a finished-looking mix
    write_sealed(result, task["folder"])
    for folder in start_folders:
        shutil.rmtree(folder, ignore_errors=True)
    for parent in {folder.parent for folder in start_folders}:
        with contextlib.suppress(OSError):
            parent.rmdir()  # the emptied ``starts/``
    return _outcome(task, result, 0, wall, result.provenance["sweep"])


def continuation_summary(starts: list[dict], best: int | None) -> dict[str, Any]:
    """``provenance.sweep.continuation`` of a point: its continuation solves (``links``), the best of its own
    starts (``objective_before``), whether a continuation start is the kept one (``improved``) and by how
    much it lowered the objective (``gain`` = before − after, ≥ 0; 0 when not improved)."""
    own = [s for s in starts if not s.get("from")]
    ok = [s["objective"] for s in own if s["success"] and math.isfinite(s["objective"])]
    before = min(ok) if ok else math.nan
    improved = best is not None and bool(starts[best].get("from"))
    after = starts[best]["objective"] if best is not None else math.nan
    gain = (before - after if math.isfinite(before) else math.nan) if improved else 0.0
    return {"links": len(starts) - len(own), "objective_before": before, "improved": improved, "gain": gain}


def merge_continuation(task: dict, folder: Path, link: dict[str, str]) -> dict[str, Any]:
    """Merge one continuation solve (a one-start result in ``folder``, solved from the neighbour
    ``link["from"]``'s saved solves) into its point's folder ``task["folder"]``, like another start: the
    solve's entry (``from``: the neighbour's id, ``link``: the link's key, ``overrides`` []) is appended to
    the point's ``provenance.sweep.starts``; it becomes the kept start only when it succeeded and beats the
    point's best by more than :data:`BEST_RTOL` relative (or the point had no success), so a failed or
    equal continuation solve never replaces the earlier best (the point's folder is then kept as it is,
    only its record rewritten). Returns the point's outcome (``solves`` 0: counted by the solve's task)."""
    import shutil

    from springocp.report import Result, invalidate_result
    from springocp.sweep.tables import read_point

    target = Path(task["folder"])
    current = read_point(target) or {}
    record = (current.get("provenance") or {}).get("sweep") or {}
    starts = [dict(s) for s in record.get("starts") or []]
    kept = record.get("best_start")
    entry, solved, ran = _solved_start(folder)
    # a retried link (``--retry-failed``) replaces its failed entry; a new link is one more start
    slot = next((i for i, s in enumerate(starts) if s.get("link") == link["key"] and i != kept), len(starts))
    entry.update({"start": slot, "overrides": [], "from": link["from"], "link": link["key"]})
    entry["objective"] = float(entry.get("objective") if entry.get("objective") is not None else math.nan)
    starts[slot:slot + 1] = [entry]
    before = starts[kept]["objective"] if kept is not None else math.nan
    wins = ran and entry["success"] and math.isfinite(entry["objective"]) and (
        kept is None or not starts[kept]["success"]
        or (entry["objective"] < before and not at_best(entry["objective"], before)))
    best = slot if wins else kept
    wall = float(record.get("wall_s") or 0.0) + float(solved.get("wall_s") or 0.0)
    if wins:
        result = Result.read(folder)
        if task.get("verify", True):
            import springocp

            verify_result(springocp.load_problem(task["problem"], list(task["overrides"])), result)
        invalidate_result(target)  # the folder's files change: never a finished-looking mix
    elif current:
        result = Result.read(target)
    else:
        result = failure_result(task, "error", entry.get("message", ""), starts, wall)
    result.provenance["command"] = list(task.get("command") or [])
    result.provenance["sweep"] = {**point_record(task, starts, best, wall),
                                  "continuation": continuation_summary(starts, best)}
    write_sealed(result, target)
    shutil.rmtree(folder, ignore_errors=True)
    with contextlib.suppress(OSError):
        folder.parent.rmdir()  # the emptied ``continuation/``
    return {**_outcome(task, result, 0, wall, result.provenance["sweep"]), "improved": bool(wins)}


def verify_result(problem, result) -> None:
    """``result.verification`` as :func:`springocp.workflows.run_problem` sets it (successful results only;
    a verification error is recorded as failed, never raised)."""
    from springocp.analysis.verification import error_block
    from springocp.workflows import verify

    if result.success:
        try:
            result.verification = verify(problem, result)
        except Exception as exc:  # noqa: BLE001 - the result must survive a failing verification
            result.verification = error_block(exc)


def _solve_point(task: dict, t0: float) -> dict[str, Any]:
    from springocp.solve.nlp import process_solver_cache, reusing_solvers

    with reusing_solvers(process_solver_cache() if task.get("build_once", True) else False) as cache:
        if cache is not None:
            cache.log.clear()  # one point at a time per process: the log is this point's
        return _solve_starts(task, t0, cache)


def _warm(task: dict) -> dict[str, Any]:
    """A continuation task (``task["warm_from"]``: a neighbour's point folder) solves from that folder's saved
    solves (``saved_solves=``, :func:`springocp.workflows.run_problem`); raises when it has none."""
    if not task.get("warm_from"):
        return {}
    from springocp.report import Result

    solves = Result.read(task["warm_from"]).solves
    if solves is None or not solves.entries:
        raise RuntimeError(f"{task['warm_from']} holds no saved solves (warm_start.npz) to continue from")
    return {"saved_solves": solves}


def _solver_use(cache, mark: int) -> dict[str, Any]:
    """A start's builds, re-solves and graph keys: the cache's log after ``mark``."""
    if cache is None:
        return {}
    entries = cache.log[mark:]
    return {"solver_builds": sum(not reused for _, reused in entries),
            "solver_reuses": sum(reused for _, reused in entries),
            "graphs": list(dict.fromkeys(key[:16] for key, _ in entries))}


def _solve_starts(task: dict, t0: float, cache) -> dict[str, Any]:
    import springocp
    from springocp.report import invalidate_result

    folder = make_dirs(task["folder"], task.get("root"))  # 0755, inside the sweep's output root
    unseal(folder)
    invalidate_result(folder)  # an interrupted re-run never leaves a finished-looking stale result
    for stale in folder.glob(".*"):  # temporaries of a writer killed mid-way (write_atomic's ".<name>.*")
        if stale.is_file():
            stale.unlink(missing_ok=True)
    results: list = []
    problems: list = []
    starts: list[dict] = []
    solves = 0
    verifying = task.get("verify", True)
    several = len(task["starts"]) > 1 or not verifying
    for k, extra in enumerate(task["starts"]):
        overrides = list(task["overrides"]) + list(extra)
        ts = time.perf_counter()
        mark = len(cache.log) if cache is not None else 0
        problems.append(None)
        try:
            problem = springocp.load_problem(task["problem"], overrides)
            if problem._source_sha256 != task["base_sha256"]:
                raise RuntimeError(f"{task['problem']} changed during the sweep (SHA-256 differs); re-run the sweep")
            problems[-1] = problem
            # several starts: each solved unverified, only the kept one verified below (the verification's
            # re-simulation costs about as much as a solve, e.g. 2.9 s of 6 s for a Haddadin case-H point)
            result = springocp.solve_problem(problem, verify_result=not several, **_warm(task))
            solves += 1
            objective = float(result.objective) if result.objective is not None else math.nan
            starts.append({"start": k, "overrides": list(extra), "status": result.status,
                           "success": bool(result.success), "objective": objective,
                           "iterations": int(result.iterations or 0), "time_s": time.perf_counter() - ts,
                           **_solver_use(cache, mark)})
            results.append(result)
        except Exception as exc:  # noqa: BLE001 - one start's failure is that start's status
            starts.append({"start": k, "overrides": list(extra), "status": "error", "success": False,
                           "objective": math.nan, "iterations": 0, "time_s": time.perf_counter() - ts,
                           "message": f"{exc.__class__.__name__}: {exc}", **_solver_use(cache, mark)})
            results.append(None)
    best = best_start(starts, [r is not None for r in results])
    wall = time.perf_counter() - t0
    if best is None:
        messages = "; ".join(s.get("message", "") for s in starts)
        result = failure_result(task, "error", messages, starts, wall)
    else:
        result = results[best]
        if several and verifying:
            verify_result(problems[best], result)
        result.provenance["command"] = list(task.get("command") or [])
        result.provenance["sweep"] = point_record(task, starts, best, wall)
    write_sealed(result, folder, figures=bool(task.get("point_figures")))
    return _outcome(task, result, solves, wall, result.provenance["sweep"])
