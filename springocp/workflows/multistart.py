"""Multi-start for every problem: the same problem from seeded initial guesses, the best optimum kept.

``multistart: {starts: N, seed: s, workers: w}`` in any problem file (``--starts N`` on the CLI).
Start 0 is the problem as written (its documented initial guess); start k ≥ 1 changes only the initial
guess, drawn from ``numpy.random.default_rng([s, k])`` (deterministic, independent of the workers):

- Hermite-time trajectories (``multibody_trajectory``, ``system`` with ``hermite_time``): the IK seed
  ``initial_guess.seed`` uniform over the joint box. Inverse kinematics places the first stop nearest to
  it and every later stop nearest to the previous one, so each start's stops lie on one consistent IK
  branch; the spring parameters start from the closed form Y*(X₀) of that start's trajectory, as in
  every start (:mod:`springocp.workflows.multibody_trajectory`).
- Collocation (``system``, ``elastic_joint``): ``initial_guess: random`` with a drawn ``guess_seed`` —
  piecewise-linear random controls within their bounds.
- Switching times: arc durations drawn from the flat Dirichlet distribution over the horizon.
- ``spindle_cycle`` (and ``system`` with ``position``) keep their own multi-start of random rate
  profiles; ``gait_spring`` and ``prescribed`` problems are convex (a closed-form spring): one start.

Every start runs on a local process pool (``workers``, default min(starts, cores)); each start's
changes are recorded as ``--set`` overrides, so any start re-runs alone. Each worker returns its full
result (arrays, the solves it recorded for warm starts), so the best start is not solved twice; only a
result that cannot be pickled is solved once more in this process (deterministic, checked against the
worker's objective). ``details.multistart`` reports every start's objective and status and how many
reached the best within :data:`BEST_RTOL`.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import math
import pickle
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from springocp.problem import ProblemError

#: relative objective difference under which a start counts as having reached the best
BEST_RTOL = 1e-6

#: kinds whose workflow runs its own multi-start, and kinds solved in closed form (one start suffices)
OWN_MULTISTART = {"spindle_cycle"}
CLOSED_FORM = {"gait_spring"}


def at_best(objective: float, best: float) -> bool:
    """Whether ``objective`` reached ``best`` within :data:`BEST_RTOL` (relative, absolute below 1)."""
    return math.isfinite(objective) and abs(objective - best) <= BEST_RTOL * max(1.0, abs(best))


def _generic(problem) -> bool:
    """Whether the generic multi-start applies (not a kind with its own, not a closed-form problem)."""
    if getattr(problem, "multistart", None) is None or problem.kind in OWN_MULTISTART | CLOSED_FORM:
        return False
    return not (problem.kind == "system" and problem.transcription.method in ("position", "prescribed"))


def start_count(problem) -> int:
    """The number of starts the generic multi-start runs for ``problem`` (1: solve it as it is)."""
    if not _generic(problem) or problem.multistart.only is not None:
        return 1
    return int(problem.multistart.starts)


def single_start(problem):
    """``problem`` itself, or with ``multistart.only: k`` the problem of start k (its initial guess)."""
    if not _generic(problem) or problem.multistart.only is None:
        return problem
    return start_problem(problem, start_changes(problem, int(problem.multistart.only)))


def _override(key: str, value: Any) -> str:
    return f"{key}={json.dumps(value)}"


def _joint_box(problem) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Joint names and the box the IK seeds are drawn from (finite limits, else ±π)."""
    from springocp.workflows import multibody_trajectory as mt
    from springocp.workflows.system import trajectory_problem

    mtp = trajectory_problem(problem) if problem.kind == "system" else problem
    robot = mt.build_robot(mtp)
    lo, hi = mt.position_bounds(mtp, robot, [])  # the joint limits where the file uses them
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return list(robot.joint_names), lo, hi


def start_changes(problem, k: int) -> dict[str, Any]:
    """The fields start ``k`` sets (key path -> value); ``{}`` for start 0 (the problem as written)."""
    if k == 0:
        return {}
    spec = problem.multistart
    rng = np.random.default_rng([int(spec.seed), int(k)])
    if problem.kind == "multibody_trajectory" or (problem.kind == "system"
                                                  and problem.transcription.method == "hermite_time"):
        names, lo, hi = _joint_box(problem)
        prefix = "trajectory" if problem.kind == "multibody_trajectory" else "transcription.hermite_time"
        seed = rng.uniform(lo, hi)
        return {f"{prefix}.initial_guess.seed": {n: round(float(v), 6) for n, v in zip(names, seed)}}
    method = problem.formulation if problem.kind == "elastic_joint" else problem.transcription.method
    if problem.kind == "elastic_joint":
        collocation, switching = "collocation", "switching"
    else:
        collocation, switching = "transcription.collocation", "transcription.switching"
    if method == "switching_times":
        sw = problem.switching if problem.kind == "elastic_joint" else problem.transcription.switching
        arcs = len(sw.motor_levels())
        total = float(sum(sw.durations)) if sw.durations else None
        if total is None:
            from springocp.workflows.system import horizon_guess

            total = horizon_guess(problem)
        split = rng.dirichlet(np.ones(arcs)) * total
        return {f"{switching}.durations": [round(float(d), 9) for d in split]}
    return {f"{collocation}.initial_guess": "random", f"{collocation}.guess_seed": int(rng.integers(0, 2**31 - 1))}


def start_problem(problem, changes: dict[str, Any]):
    """A deep copy of ``problem`` with ``changes`` applied (validated as the loader would) and one start."""
    data = problem.model_dump(mode="python")
    for key, value in changes.items():
        node = data
        *parents, last = key.split(".")
        for part in parents:
            node = node[part]
        node[last] = value
    data["multistart"] = {**data["multistart"], "starts": 1, "only": None}
    copy = type(problem).model_validate(data)
    for name in ("_source", "_base_dir", "_overrides", "_source_sha256"):
        setattr(copy, name, getattr(problem, name))
    return copy


def _run_start(args: tuple) -> tuple[dict[str, Any], bytes | None]:
    """One start in a worker: the workflow's ``run`` (no verification) as a summary record, and the result
    itself (its solves recorded), pickled, as ``(record, bytes)``; ``None`` instead of the bytes where it
    failed or will not pickle (the process pool could not send it back)."""
    problem, k, changes = args
    from springocp.solve.warm import recording
    from springocp.workflows import WORKFLOWS

    t0 = time.perf_counter()
    record = {"start": k, "overrides": [_override(key, v) for key, v in changes.items()]}
    result = None
    try:
        with recording() as log:
            result = importlib.import_module(WORKFLOWS[problem.kind]).run(start_problem(problem, changes))
        result.solves = log
        objective = float(result.objective) if result.objective is not None else math.nan
        record |= {"status": result.status, "success": bool(result.success), "objective": objective,
                   "iterations": int(result.iterations or 0)}
    except ProblemError as exc:  # e.g. a stop no IK from this seed reaches
        record |= {"status": "error", "success": False, "objective": math.nan, "iterations": 0,
                   "message": str(exc)}
    record["time_s"] = time.perf_counter() - t0
    return record, _pickled(result)


def _pickled(result) -> bytes | None:
    """``result`` pickled once here (the pool then sends bytes), ``None`` where pickle refuses it."""
    if result is None:
        return None
    try:
        return pickle.dumps(result)
    except Exception:  # noqa: BLE001 - whatever pickle refuses, the best start is re-solved instead
        return None


def run_multistart(problem, run_one, reuse: bool = True):
    """Every start of ``problem`` (see the module docstring). The best start's result comes back from its
    worker (``reuse``) or, where it does not (``reuse=False``, or a result that does not pickle), from
    ``run_one(problem) -> Result`` in this process. Returns it with ``details.multistart`` and three
    metrics; its solves join the active :func:`springocp.solve.warm.recording`."""
    from springocp.solve.progress import bar
    from springocp.solve.warm import note_log
    from springocp.sweep.executors import default_workers

    n = start_count(problem)
    changes = [start_changes(problem, k) for k in range(n)]
    workers = min(n, int(problem.multistart.workers or default_workers()))
    tasks = [(problem, k, changes[k]) for k in range(n)]
    records: list[dict] = []
    results: list = []
    t0 = time.perf_counter()
    with bar(n, "starts", unit="start") as line:
        with contextlib.ExitStack() as stack:
            mapped = (map(_run_start, tasks) if workers <= 1 else
                      stack.enter_context(ProcessPoolExecutor(max_workers=workers)).map(_run_start, tasks))
            for record, result in mapped:
                records.append(record)
                results.append(result if reuse else None)  # pickled bytes, unpickled for the best only
                line.update(1)
    ok = [r for r in records if r["success"] and math.isfinite(r["objective"])]
    pool_ = ok or [r for r in records if math.isfinite(r["objective"])]
    if not pool_:
        messages = "; ".join(f"start {r['start']}: {r.get('message', r['status'])}" for r in records)
        raise ProblemError("multistart", f"no start produced a solution ({messages})")
    best = min(pool_, key=lambda r: r["objective"])
    payload = results[best["start"]]
    result = pickle.loads(payload) if payload is not None else None
    if result is None:
        result = run_one(start_problem(problem, changes[best["start"]]))
    else:
        note_log(result.solves)
    if not at_best(float(result.objective), best["objective"]):
        result.message = "; ".join(filter(None, [result.message, (
            f"the best start re-solved here reached {float(result.objective):.9g}, not the worker's "
            f"{best['objective']:.9g}")]))
    reached = sum(at_best(r["objective"], best["objective"]) for r in ok)
    result.details["multistart"] = {
        "starts": records, "best_start": best["start"], "best_objective": best["objective"],
        "starts_at_best": reached, "successful_starts": len(ok), "rtol": BEST_RTOL,
        "seed": int(problem.multistart.seed), "workers": workers, "wall_s": time.perf_counter() - t0}
    result.metrics |= {"starts": n, "starts_at_best": reached, "best_start": best["start"]}
    return result
