"""Executors: who runs the points. One interface, three implementations, the same results.

``executor.run(tasks, on_outcome)`` runs :func:`springocp.sweep.point.solve_point` on every task and calls
``on_outcome(outcome)`` in the calling thread as each finishes (any order). A task whose worker process
died ``max_crashes`` times comes back as a *lost* outcome (``status: worker_crashed``, ``lost: true``);
the engine writes its failure record. ``KeyboardInterrupt`` stops the workers and propagates.

- :class:`SerialExecutor`: in this process, one point after the other.
- :class:`PoolExecutor` (the default, workers = cores): long-lived worker processes, one pipe each. A
  worker that dies (killed, segfault, ``os._exit``) is replaced and only *its* in-flight point is
  re-queued; the other workers' points go on. A worker dies with this process, even SIGKILLed
  (``PR_SET_PDEATHSIG`` on Linux and a parent-PID watchdog: :func:`springocp.sweep.guard.die_with_parent`).
  (``concurrent.futures.ProcessPoolExecutor`` marks the whole pool broken and fails every in-flight point
  when one worker dies, hence this small pool.)
- :class:`DaskExecutor`: ``distributed`` — a ``LocalCluster`` of n single-threaded worker processes, or
  a running scheduler (``tcp://host:port``: dask-jobqueue, dask-kubernetes, ``dask scheduler`` by hand).
  A killed worker's task is rescheduled by the scheduler (up to ``distributed.scheduler.allowed-failures``
  worker deaths), an exception retried ``retries`` times. Workers must see the base problem file and the
  output folder at the same paths (a shared filesystem).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import signal
import uuid
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

Outcome = dict[str, Any]
OnOutcome = Callable[[Outcome], None]


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


#: thread pools of a worker process (one point per worker and core: a BLAS pool each would oversubscribe);
#: a value the user set is kept
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _worker_environment():
    """Start worker processes with SIGINT ignored (inherited through fork and exec; Python then installs no
    KeyboardInterrupt handler: a terminal's Ctrl-C reaches the whole process group, and only this process
    should act on it: stop the workers, write the tables) and single-threaded BLAS (:data:`THREAD_ENV`)."""
    import threading

    added = [name for name in THREAD_ENV if name not in os.environ]
    for name in added:
        os.environ[name] = "1"
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
        for name in added:
            os.environ.pop(name, None)


def lost_outcome(task: dict, message: str) -> Outcome:
    """The outcome of a point no worker could finish (its worker kept dying, or Dask gave up on it)."""
    return {"id": task["id"], "index": task["index"], "status": "worker_crashed", "success": False,
            "objective": float("nan"), "iterations": 0, "wall_s": 0.0, "solves": 0, "starts_at_best": 0,
            "worker": "", "lost": True, "message": message}


class Executor:
    """The interface (see the module docstring)."""

    name = "executor"
    workers = 1
    #: worker processes that died and were replaced during the last run (None: not known, e.g. Dask)
    restarts: int | None = 0

    def run(self, tasks: list[dict], on_outcome: OnOutcome) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def describe(self) -> str:
        """One line for logs and ``sweep.json``."""
        return f"{self.name} ({self.workers} worker{'s' if self.workers != 1 else ''})"


class SerialExecutor(Executor):
    """Every point in this process, in order."""

    name = "serial"

    def run(self, tasks: list[dict], on_outcome: OnOutcome) -> None:
        from springocp.sweep.point import solve_point

        self.restarts = 0
        for task in tasks:
            on_outcome(solve_point(task))


# ------------------------------------------------------------------------------------------ process pool
def _worker_main(conn, parent_pid: int | None = None) -> None:
    """A pool worker: receive a task, send its outcome, until ``None`` or the pipe closes. Ignores SIGINT
    (a terminal's Ctrl-C reaches the whole process group; the parent decides and terminates us), lives in
    its own process group and dies with its parent (:func:`springocp.sweep.guard.die_with_parent`), holds
    the task's ``workers_lock`` while it lives, and exits quietly when the parent is gone (no
    BrokenPipeError traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from springocp.sweep.guard import die_with_parent, hold_workers_lock

    if parent_pid is not None:
        die_with_parent(parent_pid)
    from springocp.sweep.point import solve_point

    held: dict[str, int] = {}
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        hold_workers_lock(task.get("workers_lock"), held)
        outcome = solve_point(task)
        try:
            conn.send(outcome)
        except (OSError, EOFError, ValueError):  # the parent is gone (BrokenPipeError): its result is on disk
            return


@dataclass
class _Slot:
    proc: Any
    conn: Any
    task: dict | None = None


class PoolExecutor(Executor):
    """Long-lived worker processes (``spawn`` by default: the same on Linux and macOS, no inherited
    threads), each fed one point at a time; a dead worker is replaced and its point re-queued, at most
    ``max_crashes`` times per point."""

    name = "pool"

    def __init__(self, workers: int | None = None, max_crashes: int = 3, start_method: str = "spawn"):
        self.workers = max(1, int(workers or default_workers()))
        self.max_crashes = max_crashes
        self.start_method = start_method
        self.restarts = 0

    def _start(self, ctx) -> _Slot:
        parent, child = ctx.Pipe(duplex=True)
        proc = ctx.Process(target=_worker_main, args=(child, os.getpid()), daemon=True,
                           name="springocp-sweep-worker")
        with _worker_environment():
            proc.start()
        child.close()
        return _Slot(proc, parent)

    @staticmethod
    def _stop(slots: list[_Slot], graceful: bool) -> None:
        for slot in slots:
            if graceful and slot.task is None and slot.proc.is_alive():
                try:
                    slot.conn.send(None)
                except (OSError, ValueError):
                    pass
        for slot in slots:
            if graceful and slot.task is None:
                slot.proc.join(timeout=5)
            if slot.proc.is_alive():
                slot.proc.terminate()
                slot.proc.join(timeout=5)
            if slot.proc.is_alive():
                slot.proc.kill()
                slot.proc.join(timeout=5)
            slot.conn.close()

    def run(self, tasks: list[dict], on_outcome: OnOutcome) -> None:
        ctx = mp.get_context(self.start_method)
        queue = deque(tasks)
        crashes: Counter[str] = Counter()
        slots: list[_Slot] = []
        self.restarts = 0
        graceful = False
        try:
            while queue or any(s.task is not None for s in slots):
                while queue:  # hand out work: idle workers first, then new ones up to `workers`
                    idle = next((s for s in slots if s.task is None), None)
                    if idle is None and len(slots) < min(self.workers, len(tasks)):
                        idle = self._start(ctx)
                        slots.append(idle)
                    if idle is None:
                        break
                    task = queue.popleft()
                    try:
                        idle.conn.send(task)
                        idle.task = task
                    except (OSError, ValueError):  # died while idle: replace it, keep the task
                        queue.appendleft(task)
                        self._replace(slots, idle)
                busy = {}
                for slot in slots:
                    if slot.task is not None:
                        busy[slot.conn] = slot
                        busy[slot.proc.sentinel] = slot
                seen: set[int] = set()
                for ready in wait(list(busy)):
                    slot = busy[ready]
                    if id(slot) in seen:
                        continue
                    seen.add(id(slot))
                    outcome = None
                    try:
                        if slot.conn.poll():
                            outcome = slot.conn.recv()
                    except (EOFError, OSError):
                        outcome = None
                    if outcome is not None:
                        slot.task = None
                        on_outcome(outcome)
                        continue
                    slot.proc.join(timeout=5)
                    if slot.proc.is_alive():
                        continue  # woken without news (should not happen); wait again
                    task, slot.task = slot.task, None
                    self.restarts += 1
                    crashes[task["id"]] += 1
                    self._replace(slots, slot)
                    if crashes[task["id"]] >= self.max_crashes:
                        on_outcome(lost_outcome(task, f"its worker process died {crashes[task['id']]} times "
                                                      f"(last exit code {slot.proc.exitcode})"))
                    else:
                        queue.appendleft(task)  # only this point is re-run
            graceful = True
        finally:
            self._stop(slots, graceful)

    def _replace(self, slots: list[_Slot], slot: _Slot) -> None:
        """Drop a dead worker; a new one is started when there is work for it."""
        slots.remove(slot)
        slot.conn.close()
        if slot.proc.is_alive():
            slot.proc.kill()
        slot.proc.join(timeout=5)


# ------------------------------------------------------------------------------------------ Dask
class DaskExecutor(Executor):
    """``distributed``: a local cluster of ``workers`` processes (``scheduler=None``) or a running scheduler:
    an address ``tcp://host:port``, a scheduler file (``dask scheduler --scheduler-file F``, a path ending in
    ``.json``) or a cluster object (``dask_jobqueue.SLURMCluster``, ``dask_kubernetes.operator.KubeCluster``:
    anything ``distributed.Client`` accepts)."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: Any = None, retries: int = 1):
        self.workers = max(1, int(workers or default_workers()))
        self.scheduler = scheduler
        self.retries = retries
        self.restarts = None

    def describe(self) -> str:
        if self.scheduler is not None:
            where = getattr(self.scheduler, "scheduler_address", None) or self.scheduler
            return f"dask (scheduler {where})"
        return f"dask (LocalCluster, {self.workers} worker{'s' if self.workers != 1 else ''})"

    def run(self, tasks: list[dict], on_outcome: OnOutcome) -> None:
        try:
            from distributed import Client, LocalCluster, as_completed
        except ImportError as exc:  # pragma: no cover - a dependency of springocp
            raise RuntimeError("the Dask executor needs the 'distributed' package (pip install distributed)") from exc
        from springocp.sweep.point import solve_point

        if not tasks:
            return
        cluster = None
        client = None
        futures = []
        try:
            if self.scheduler is None:
                with _worker_environment():  # nannies and workers leave Ctrl-C to this process
                    cluster = LocalCluster(n_workers=min(self.workers, len(tasks)), threads_per_worker=1,
                                           processes=True, dashboard_address=None, silence_logs=logging.ERROR)
                client = Client(cluster)
            elif isinstance(self.scheduler, str) and self.scheduler.endswith(".json"):
                client = Client(scheduler_file=self.scheduler, timeout="30s")
            else:
                client = Client(self.scheduler, timeout="30s")
            run = uuid.uuid4().hex[:8]
            keys = [f"springocp-point-{t['id'][:16]}-{k}-{run}" for k, t in enumerate(tasks)]  # unique: a point's
            # start and continuation tasks share its id's first 16 hex digits
            futures = client.map(solve_point, tasks, key=keys, pure=False, retries=self.retries)
            task_of = {f.key: t for f, t in zip(futures, tasks)}
            for future in as_completed(futures):
                try:
                    outcome = future.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker, a worker-side error, ...
                    outcome = lost_outcome(task_of[future.key], f"dask: {exc.__class__.__name__}: {exc}")
                on_outcome(outcome)
        finally:
            if client is not None:
                try:
                    if futures:
                        client.cancel(futures)
                finally:
                    client.close()
            if cluster is not None:
                cluster.close()


def make_executor(kind: str = "pool", workers: int | None = None, scheduler: Any = None) -> Executor:
    """``serial`` | ``pool`` | ``dask`` (``scheduler`` None: a LocalCluster of ``workers``; else see
    :class:`DaskExecutor`)."""
    if scheduler is not None:
        return DaskExecutor(workers, scheduler=scheduler)
    if kind == "serial":
        return SerialExecutor()
    if kind == "pool":
        return PoolExecutor(workers)
    if kind == "dask":
        return DaskExecutor(workers)
    raise ValueError(f"unknown executor {kind!r}")
