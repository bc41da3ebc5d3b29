"""Running a sweep: plan, skip what is finished, hand the rest to an executor, tabulate.

Layout of ``--out DIR``::

    DIR/sweep.json          the plan (spec, points with id, key, parameters, overrides) and the last run
    DIR/sweep.csv, .md      one row per point (springocp.sweep.tables), rewritten at the end of every run
    DIR/sweep.png           objective (and chosen metrics) against the parameter, a heat map for two
    DIR/points/<id16>/      one normal result folder per point (result.json last), id = SHA-256 of the
                            point's resolved overrides
    DIR/points/<id16>/starts/<k>/   with ``split_starts``: start k's one-start result, until the point's
                            starts are merged into its folder (:func:`springocp.sweep.point.merge_starts`)
    DIR/points/<id16>/continuation/<nb id16>/   with ``continuation``: the point solved from neighbour nb's
                            saved solves, until merged into the point's folder as one more start
                            (:func:`springocp.sweep.point.merge_continuation`)

A point is *finished* when its folder's seal holds (:mod:`springocp.sweep.seal`: ``result.json``,
``arrays.npz`` and ``warm_start.npz`` with the SHA-256 recorded last in ``point.sha256.json``; an edited or
missing file makes the point unfinished) and its ``result.json`` carries the point's key (SHA-256 of its id, of
the base file's bytes and of its starts) in ``provenance.sweep.key``; finished points are skipped,
unsuccessful ones too unless ``retry_failed``. A point whose base file changed since is *stale* and re-run.
A point finished for the same base file with a subset of its starts (the sweep was given more starts) is
*extended*: only the starts it has not solved run, each as a start task, and the merge takes the best of
the recorded and the new ones (the recorded best's folder is kept when it stays best).

One task per (point, start) (``split_starts``): each start of an unfinished point is its own task (so a
point's starts spread over the workers); a start whose folder holds its finished result is skipped on a
re-run; when a point's last start finishes, this process merges its starts into the point's folder.

Continuation (``spec.continuation`` passes, :func:`_continue`): after the starts, every finished point is
solved again from each finished, successful grid neighbour's ``warm_start.npz`` (``run_problem(...,
saved_solves=...)``), each link keyed by the neighbour's best (:func:`link_key`) so a re-run solves only
links not yet in the point's record; passes repeat while one improved a point. See ``docs/sweeps.md``.

Surviving its own death (:mod:`springocp.sweep.guard`): one owner per folder (``sweep.lock``: PID and start
time; a live owner is refused, a dead one's lock taken over once its workers are gone), SIGTERM and SIGHUP
stop a run as Ctrl-C does (tables written, :class:`SweepInterrupted` with the signal), pool workers die
with this process. Every folder is created 0755 inside ``out`` (checked after resolving).
"""

from __future__ import annotations

import datetime as _dt
import signal as _signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from springocp.report import invalidate_result, write_json_atomic
from springocp.sweep import tables
from springocp.sweep.executors import Executor, PoolExecutor
from springocp.sweep.guard import LOCK_FILE, WORKERS_LOCK_FILE, inside, interrupt_on_signals, make_dirs, signal_number
from springocp.sweep.guard import sweep_lock as _lock
from springocp.sweep.point import failure_result, merge_continuation, merge_starts
from springocp.sweep.progress import Progress
from springocp.sweep.seal import write_sealed
from springocp.sweep.spec import Plan, Point, SweepSpec, plan_sweep, sha256_text

POINTS_DIR = "points"
STARTS_DIR = "starts"
CONTINUATION_DIR = "continuation"
MANIFEST = "sweep.json"
__all__ = ["CONTINUATION_DIR", "LOCK_FILE", "MANIFEST", "POINTS_DIR", "STARTS_DIR", "SweepInterrupted", "SweepRun",
           "continuation_tasks", "link_key", "point_state", "run_sweep", "start_tasks"]


@dataclass
class SweepRun:
    """What one invocation did, and the table of every point after it."""

    plan: Plan
    out: Path
    executor: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    solved: int = 0  # points run to an outcome in this invocation
    solves: int = 0  # starts solved in this invocation
    solver_builds: int = 0  # nlpsol builds in this invocation (build once: one per graph and worker)
    solver_reuses: int = 0  # solves that re-solved a worker's compiled solver
    skipped: int = 0  # points finished by an earlier run
    failed: int = 0  # points without success, after this run (whoever ran them)
    pending: int = 0  # points not finished (interrupted)
    interrupted: bool = False
    #: the signal that interrupted the run (SIGINT: Ctrl-C; SIGTERM, SIGHUP), None when not interrupted
    signal: int | None = None
    restarts: int | None = 0
    wall_s: float = 0.0
    #: continuation passes of this invocation: pass, solves, improved (points), wall_s
    continuation: list[dict[str, Any]] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Every point finished, successfully."""
        return not self.interrupted and self.pending == 0 and self.failed == 0

    def summary(self) -> dict[str, Any]:
        return {"executor": self.executor, "points": len(self.plan.points), "solved": self.solved,
                "solves": self.solves, "solver_builds": self.solver_builds, "solver_reuses": self.solver_reuses,
                "build_once": self.plan.spec.build_once, "skipped": self.skipped, "failed": self.failed,
                "pending": self.pending,
                "interrupted": self.interrupted,
                "interrupted_by": _signal.Signals(self.signal).name if self.signal else None,
                "worker_restarts": self.restarts, "wall_s": self.wall_s,
                "solves_per_s": self.solves / self.wall_s if self.wall_s > 0 and self.solves else None,
                "continuation": self.continuation}


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP during a sweep: the tables were written for what finished; ``run`` says how
    far it got, ``signum`` which signal it was."""

    def __init__(self, run: SweepRun):
        super().__init__("sweep interrupted")
        self.run = run
        self.signum = run.signal or int(_signal.SIGINT)


def point_state(point: Point, folder: Path, base_sha256: str | None = None) -> str:
    """``done`` | ``failed`` (finished, unsuccessful) | ``extend`` (finished for this base file with some of
    its starts: ``base_sha256`` given) | ``stale`` (finished for another base file or other starts) | ``new``."""
    data = tables.read_point(folder)
    if data is None:
        return "new"
    record = (data.get("provenance") or {}).get("sweep") or {}
    if record.get("key") != point.key:
        return "extend" if base_sha256 is not None and _extendable(point, record, base_sha256) else "stale"
    return "done" if data.get("success") else "failed"


def _recorded_starts(record: dict[str, Any]) -> set[tuple[str, ...]]:
    """The point's own starts a record holds (not its continuation solves)."""
    return {tuple(s.get("overrides") or []) for s in record.get("starts") or [] if not s.get("from")}


def _extendable(point: Point, record: dict[str, Any], base_sha256: str) -> bool:
    """The record is this point's for this base file, and its starts are some of the point's (not all)."""
    recorded = _recorded_starts(record)
    wanted = {tuple(s) for s in point.starts}
    won_by_continuation = bool(tables.kept_start(record).get("from"))
    return (record.get("id") == point.id and record.get("base_sha256") == base_sha256 and bool(recorded)
            and recorded < wanted and not won_by_continuation)  # else re-run: the own best's result is gone


def _task(plan: Plan, point: Point, out: Path, command: list[str] | None) -> dict[str, Any]:
    """A point's task: what a worker needs to solve it (a plain mapping). ``root``: the output root every
    folder of the task lies in; ``workers_lock``: what a pool worker holds while it lives (engine docstring)."""
    root = out.resolve()
    return {"root": str(root), "workers_lock": str(root / WORKERS_LOCK_FILE),
            "id": point.id, "key": point.key, "index": point.index, "problem": str(plan.problem_path),
            "base_sha256": plan.base_sha256, "parameters": point.parameters, "overrides": point.overrides,
            "starts": point.starts, "folder": str(inside(root, root / POINTS_DIR / point.folder)),
            "point_figures": plan.spec.point_figures, "verify": plan.spec.verify, "build_once": plan.spec.build_once,
            "command": list(command or []),
            "sweep": plan.spec.name, "kind": plan.kind, "name": plan.spec.name or plan.problem_path.stem}


def start_tasks(task: dict[str, Any]) -> list[dict[str, Any]]:
    """The one-start tasks of a point's task (``split_starts``): start k in ``<point>/starts/<k>``, not
    verified (the merge verifies the kept start), keyed by the point's key and k."""
    base = Path(task["folder"]) / STARTS_DIR
    return [{**task, "id": f"{task['id']}-s{k}", "key": f"{task['key']}:s{k}", "starts": [list(start)],
             "folder": str(inside(task.get("root") or base, base / str(k))), "verify": False, "point_figures": False,
             "start_of": task["id"]}
            for k, start in enumerate(task["starts"])]


def link_key(neighbour: Point, record: dict[str, Any]) -> str:
    """The key of a continuation link from ``neighbour`` (``record``: its ``provenance.sweep``): its resume
    key and which start it keeps with what objective, so a neighbour that improved is a new link."""
    best, entry = record.get("best_start"), tables.kept_start(record)
    return sha256_text(f"{neighbour.key}:{best}:{entry.get('from') or ''}:{entry.get('objective')!r}")


def continuation_tasks(plan: Plan, out: Path, command: list[str] | None,
                       retry_failed: bool = False) -> list[tuple[dict, dict, dict]]:
    """One pass's continuation solves: for every finished point, each finished, successful grid neighbour
    (:meth:`Plan.neighbours`) whose link (:func:`link_key`) the point's record does not hold yet (or holds
    as an unsuccessful solve, with ``retry_failed``: solved again, its entry replaced). Returns
    (point task, solve task, link) triples; the solve task is the point's with one start (its overrides
    alone), solved from the neighbour folder's saved solves (``warm_from``) into
    ``<point>/continuation/<neighbour id16>``, unverified (the merge verifies a start it keeps)."""
    records = {}
    for p in plan.points:
        data = tables.read_point(out / POINTS_DIR / p.folder) or {}
        record = (data.get("provenance") or {}).get("sweep") or {}
        records[p.id] = (data, record) if record.get("key") == p.key else None
    triples = []
    for point, near in plan.neighbours().items():
        if records[point] is None:
            continue
        have = {s.get("link") for s in records[point][1].get("starts") or []
                if s.get("from") and (s.get("success") or not retry_failed)}
        p = next(q for q in plan.points if q.id == point)
        task = _task(plan, p, out, command)
        for q in near:
            if records[q.id] is None or not records[q.id][0].get("success"):
                continue
            key = link_key(q, records[q.id][1])
            if key in have:
                continue
            solve = {**task, "id": sha256_text(f"{p.id}:{key}"), "key": key, "starts": [[]],
                     "folder": str(inside(task["root"], Path(task["folder"]) / CONTINUATION_DIR / q.folder)),
                     "verify": False,
                     "point_figures": False, "warm_from": str((out / POINTS_DIR / q.folder).resolve())}
            triples.append((task, solve, {"from": q.id, "key": key}))
    return triples


def _continue(plan: Plan, out: Path, executor: Executor, command, run: SweepRun, progress: Progress,
              retry_failed: bool = False) -> None:
    """Continuation passes (``spec.continuation`` of them at most, while a pass improves some point): solve
    every pass's :func:`continuation_tasks` on the executor, then merge each into its point
    (:func:`springocp.sweep.point.merge_continuation`; merged after the pass, so no solve reads a neighbour
    folder being rewritten). A solve whose folder holds its finished result (an interrupted pass) is merged
    without solving again. ``retry_failed`` (``--retry-failed``): the first pass also solves again the links
    that ended unsuccessfully in an earlier run (once per run: a link failing again is not retried by the
    next pass)."""
    for k in range(plan.spec.continuation):
        t0 = time.perf_counter()
        triples = continuation_tasks(plan, out, command, retry_failed and k == 0)
        if not triples:
            break
        todo = {solve["id"]: solve for _, solve, _ in triples if not _finished(solve)}
        progress.line(f"sweep: continuation pass {k + 1}: {len(triples)} neighbour links, {len(todo)} to solve")
        counted = [0]

        def on_outcome(outcome: dict[str, Any], todo: dict[str, dict] = todo, counted: list[int] = counted) -> None:
            task = todo[outcome["id"]]
            if outcome.get("lost"):
                write_sealed(failure_result(task, outcome["status"], outcome.get("message", "")), task["folder"])
            counted[0] += int(outcome.get("solves") or 0)
            run.solver_builds += int(outcome.get("solver_builds") or 0)
            run.solver_reuses += int(outcome.get("solver_reuses") or 0)

        try:
            executor.run(list(todo.values()), on_outcome)
        finally:
            run.solves += counted[0]
        solves = counted[0]
        improved = set()
        for task, solve, link in triples:
            try:
                if merge_continuation(task, Path(solve["folder"]), link).get("improved"):
                    improved.add(task["id"])
            except Exception as exc:  # noqa: BLE001 - the point keeps its record; the solve is tried again
                progress.line(f"sweep: merging a continuation solve of point {task['id'][:16]} failed: "
                              f"{exc.__class__.__name__}: {exc}")
        run.continuation.append({"pass": k + 1, "links": len(triples), "solves": solves, "improved": len(improved),
                                 "wall_s": time.perf_counter() - t0})
        progress.line(f"sweep: continuation pass {k + 1}: {solves} solves, {len(improved)} points improved")
        if not improved:
            break


def _finished(task: dict[str, Any]) -> bool:
    record = ((tables.read_point(Path(task["folder"])) or {}).get("provenance") or {}).get("sweep") or {}
    return record.get("key") == task["key"]


def _manifest(plan: Plan, run: SweepRun | None) -> dict[str, Any]:
    spec = plan.spec
    return {
        "name": spec.name, "description": spec.description, "sweep_file": spec.source,
        "problem": str(plan.problem_path), "base_sha256": plan.base_sha256, "kind": plan.kind,
        "mode": spec.mode, "grid": spec.grid, "fixed": spec.fixed, "build_once": spec.build_once,
        "continuation": spec.continuation,
        "starts": plan.points[0].starts if plan.points else [], "metrics": spec.metrics, "verify": spec.verify,
        "points": [{"folder": p.folder, "id": p.id, "key": p.key, "parameters": p.parameters,
                    "overrides": p.overrides} for p in plan.points],
        "duplicates_dropped": plan.duplicates,
        "last_run": run.summary() if run is not None else {"state": "running"},
        "key_roles": tables.key_roles(plan, run.rows) if run is not None else {},
        "written_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def run_sweep(sweep: SweepSpec | Plan, out: str | Path, executor: Executor | None = None, retry_failed: bool = False,
              progress: Progress | None | bool = None, command: list[str] | None = None,
              figure: bool = True) -> SweepRun:
    """Run (or resume) a sweep into ``out`` and write its tables; returns a :class:`SweepRun`.

    ``executor`` defaults to a process pool with one worker per core. ``progress``: a :class:`Progress`,
    None (a bar on a terminal, plain lines otherwise) or False (silent). Raises :class:`SweepInterrupted`
    on Ctrl-C, SIGTERM or SIGHUP (its ``signum``) after stopping the workers and writing the tables of what
    finished; :class:`ProblemError` keyed ``--out`` while another live sweep owns ``out``.
    """
    plan = sweep if isinstance(sweep, Plan) else plan_sweep(sweep)
    executor = executor or PoolExecutor()
    out = Path(out)
    make_dirs(out / POINTS_DIR, root=out)
    with interrupt_on_signals(), _lock(out):
        return _run_locked(plan, out, executor, retry_failed, progress, command, figure)


def _run_locked(plan: Plan, out: Path, executor: Executor, retry_failed: bool, progress, command, figure) -> SweepRun:
    t0 = time.perf_counter()
    states = {p.id: point_state(p, out / POINTS_DIR / p.folder, plan.base_sha256) for p in plan.points}
    todo = [p for p in plan.points
            if states[p.id] in ("new", "stale", "extend") or (retry_failed and states[p.id] == "failed")]
    run = SweepRun(plan=plan, out=out, executor=executor.describe(), skipped=len(plan.points) - len(todo))
    write_json_atomic(out / MANIFEST, _manifest(plan, None))
    if progress is None or progress is True:
        progress = Progress(len(todo), skipped=run.skipped)
    elif progress is False:
        progress = Progress(len(todo), skipped=run.skipped, quiet=True)
    else:
        progress.total, progress.skipped = len(todo), run.skipped
    tasks = {p.id: _task(plan, p, out, command) for p in todo}
    points = {p.id: p for p in todo}
    # extended points: the record of the starts they have (its best start's result stays in the folder)
    previous = {p.id: (tables.read_point(out / POINTS_DIR / p.folder) or {}).get("provenance", {}).get("sweep")
                for p in todo if states[p.id] == "extend"}
    runnable: dict[str, dict[str, Any]] = {}
    waiting: dict[str, list[dict[str, Any]]] = {}  # split starts: point id -> its start tasks
    left: dict[str, set[str]] = {}  # point id -> its unfinished start tasks
    for pid, task in tasks.items():
        old = previous.get(pid)
        if not plan.spec.split_starts and old is None:
            runnable[pid] = task
            continue
        if old is None:
            invalidate_result(Path(task["folder"]))
        recorded = _recorded_starts(old or {})
        waiting[pid] = start_tasks(task)
        left[pid] = {t["id"] for t, start in zip(waiting[pid], task["starts"])
                     if tuple(start) not in recorded and not _finished(t)}
        runnable.update({t["id"]: t for t in waiting[pid] if t["id"] in left[pid]})
    owner = {t["id"]: t.get("start_of", t["id"]) for t in runnable.values()}
    progress.line(f"sweep: {len(plan.points)} points, {run.skipped} finished before, {len(todo)} to run on "
                  f"{run.executor}" + (f" as {len(runnable)} start tasks" if plan.spec.split_starts else "")
                  + (f" ({len(previous)} given more starts)" if previous else ""))

    def finish(pid: str, outcome: dict[str, Any]) -> None:
        run.solved += 1
        progress.update(points[pid].label(), outcome)

    def merge(pid: str) -> None:
        task = tasks[pid]
        try:
            outcome = merge_starts(task, [Path(t["folder"]) for t in waiting[pid]], previous.get(pid))
        except Exception as exc:  # noqa: BLE001 - the point is recorded as failed, the sweep goes on
            write_sealed(failure_result(task, "error", f"merging its starts: {exc.__class__.__name__}: {exc}"),
                         task["folder"])
            outcome = {"id": pid, "status": "error", "success": False, "objective": float("nan")}
        finish(pid, outcome)

    def on_outcome(outcome: dict[str, Any]) -> None:
        task = runnable[outcome["id"]]
        if outcome.get("lost"):  # its worker kept dying: record it, so the sweep (and a re-run) knows
            write_sealed(failure_result(task, outcome["status"], outcome.get("message", "")), task["folder"])
        run.solves += int(outcome.get("solves") or 0)
        run.solver_builds += int(outcome.get("solver_builds") or 0)
        run.solver_reuses += int(outcome.get("solver_reuses") or 0)
        pid = owner[outcome["id"]]
        if pid not in left:
            finish(pid, outcome)
            return
        left[pid].discard(outcome["id"])
        if not left[pid]:
            merge(pid)

    try:
        for pid in [pid for pid, unfinished in left.items() if not unfinished]:  # every start finished before
            merge(pid)
        executor.run(list(runnable.values()), on_outcome)
        if plan.spec.continuation:
            _continue(plan, out, executor, command, run, progress, retry_failed)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (guard.interrupt_on_signals)
        run.interrupted, run.signal = True, signal_number(exc)
    finally:
        run.restarts = executor.restarts
        run.wall_s = time.perf_counter() - t0
        run.rows = tables.rows(plan, out)
        run.failed = sum(r["state"] == "failed" for r in run.rows)
        run.pending = sum(r["state"] == "pending" for r in run.rows)
        tables.write_tables(plan, out, run.summary(), run.rows, with_figure=figure)
        write_json_atomic(out / MANIFEST, _manifest(plan, run))
    if run.interrupted:
        raise SweepInterrupted(run)
    return run

