"""Sweep throughput: the same Haddadin case-H style grid on the serial, process-pool and Dask executors,
each building once (a worker re-solves its compiled solver where a point's NLP graph is one it built) and
rebuilding every point's NLP.

``python benchmarks/sweep.py [--points 100] [--workers 2] [--only serial,pool,dask] [--build once,rebuild]
[--case h|a]`` prints a table (solves per second, wall time, the median point, solver builds) and checks
that every row reached the same objectives. Never fails on a timing. Also run by ``benchmarks/run.py``
(``--only sweep``; full and quick: 100 points, tiny: 4).

Grids (product, about ``--points`` points):

- ``h`` (default), *case-H style*: ``problems/haddadin_2011_case_h.yaml``'s QA joint at a fixed preset
  σ ∈ [3°, 15°] × commanded motor velocity ∈ [20, 130] °/s (the Figs. 7–8 axes), its 0.6 s horizon, coarse
  collocation (16 Hermite–Simpson intervals, no between-node limit refinement), the motor a velocity
  source (case H's PT2 motor with K_P = 5000 makes a coarse grid stiff: 20 intervals took 400–3000
  iterations and 6–60 s a point, measured) and no per-point verification (``verify: false``, about the cost
  of the solve). Measured 0.2–0.4 s a point at load 7–8 on 2 cores, 1 s at load 15 (docs/sweeps.md).
- ``a``: case A at 40 collocation intervals, motor velocity limit × joint stiffness (0.17 s a point, with
  the verification).

Build once against rebuild per point (``springocp sweep --rebuild``): on the case-H grid σ is a CasADi
parameter of the ODE and the velocity limit a control bound, so a worker builds one solver for the whole
grid and re-solves it (``springocp.model.system.System.parameters``); rebuilt, each point's numbers are
constants of its graph.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: points of the grid per mode of benchmarks/run.py
POINTS = {"full": 100, "quick": 100, "tiny": 4}

#: the case-H style grid's fixed overrides
CASE_H_STYLE = {"motor.model": "velocity_source", "motor.inertia": None, "motor.kp": None, "motor.kd": None,
                "motor.torque_feedback": False, "motor.torque_max": None, "collocation.intervals": 16,
                "collocation.refine_limits": False}
CASES = {
    "h": {"problem": "haddadin_2011_case_h.yaml", "fixed": CASE_H_STYLE, "verify": False,
          "label": "Haddadin case-H style (QA joint, σ × θ̇_d, 16 intervals, no verification)"},
    "a": {"problem": "haddadin_2011_case_a.yaml", "fixed": {"collocation.intervals": 40}, "verify": True,
          "label": "Haddadin case A (K_J × θ̇_max, 40 intervals, verified)"},
}


def _sides(points: int) -> tuple[int, int]:
    n_v = max(1, math.ceil(math.sqrt(points)))
    return n_v, max(1, math.ceil(points / n_v))


def grid(points: int, case: str = "h") -> dict[str, list[float]]:
    """A product grid of at least ``points`` points (two parameters of about √points values each)."""
    from springocp.sweep import parse_values

    n_v, n_k = _sides(points)
    if case == "h":
        return {"joint.sigma": [math.radians(v) for v in parse_values(f"linspace(3, 15, {n_k})", "grid")],
                "motor.velocity_max": [math.radians(v) for v in parse_values(f"linspace(20, 130, {n_v})", "grid")]}
    return {"motor.velocity_max": parse_values(f"linspace(0.5, 2.5, {n_v})", "grid"),
            "joint.stiffness": parse_values(f"geomspace(25, 400, {n_k})", "grid")}


def spec(points: int, case: str = "h", build_once: bool = True):
    """The benchmark's :class:`~springocp.sweep.SweepSpec`."""
    from springocp.sweep import SweepSpec

    c = CASES[case]
    return SweepSpec(problem=ROOT / "problems" / c["problem"], fixed=dict(c["fixed"]), grid=grid(points, case),
                     name=f"bench_sweep_{case}", verify=c["verify"], build_once=build_once)


def measure(executor_name: str, points: int, workers: int, case: str = "h", build: str = "once") -> dict[str, Any]:
    """One sweep of the grid into a fresh folder (``build``: ``once`` | ``rebuild``); wall time, solves/s,
    solver builds, objectives by point."""
    from springocp.solve.nlp import process_solver_cache
    from springocp.sweep import make_executor, run_sweep
    from springocp.sweep.tables import key_roles

    process_solver_cache().clear()  # the serial executor solves in this process: no solver of an earlier row
    executor = make_executor(executor_name, workers=1 if executor_name == "serial" else workers)
    with tempfile.TemporaryDirectory(prefix="springocp-bench-sweep-") as out:
        t0 = time.perf_counter()
        try:
            run = run_sweep(spec(points, case, build == "once"), out, executor=executor, progress=False, figure=False)
        except Exception as exc:  # noqa: BLE001 - a broken executor is a row, not a failed suite
            return {"executor": executor_name, "build": build, "ok": False,
                    "error": f"{exc.__class__.__name__}: {exc}"}
        wall = time.perf_counter() - t0
    solve_times = sorted(r["time_s"] for r in run.rows if r.get("time_s") is not None)
    return {"executor": executor_name, "build": build, "ok": True, "description": run.executor,
            "points": len(run.plan.points), "solves": run.solves, "failed": run.failed, "wall_s": wall,
            "sweep_s": run.wall_s, "solver_builds": run.solver_builds if build == "once" else run.solves,
            "solver_reuses": run.solver_reuses, "key_roles": key_roles(run.plan, run.rows),
            "points_in_60s": len(run.plan.points) * 60.0 / wall if wall > 0 else math.nan,
            "solves_per_s": run.solves / wall if wall > 0 else math.nan,
            "median_point_s": solve_times[len(solve_times) // 2] if solve_times else math.nan,
            "objectives": {r["point"]: r["objective"] for r in run.rows}}


def run(mode: str = "full", workers: int = 2, points: int | None = None,
        executors: tuple[str, ...] = ("serial", "pool", "dask"), case: str = "h",
        builds: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Measure every executor (serial and pool both ways, Dask building once; ``tiny``: building once only,
    as the test suite's smoke run) on the same grid; ``agree``: all reached the same objectives (1e-9 rel)."""
    n = points or POINTS.get(mode, 100)
    builds = builds or (("once",) if mode == "tiny" else ("rebuild", "once"))
    if mode != "tiny":  # warm-up, not a row: imports and first-call costs of this process
        measure("serial", 1, 1, case, "rebuild")
    load_before = _load()
    plan = [(name, b) for name in executors for b in builds if name != "dask" or b == "once" or builds == ("rebuild",)]
    rows = [measure(name, n, workers, case, b) for name, b in plan]
    ok = [r for r in rows if r["ok"]]
    agree = True
    if ok:
        ref = ok[0]["objectives"]
        for r in ok[1:]:
            for key, value in ref.items():
                other = r["objectives"].get(key, math.nan)
                finite = math.isfinite(value) and math.isfinite(other)
                if not finite or abs(other - value) > 1e-9 * max(1.0, abs(value)):
                    agree = False
    for r in rows:
        r.pop("objectives", None)
    return {"mode": mode, "workers": workers, "points": n, "case": case, "label": CASES[case]["label"],
            "rows": rows, "agree": agree,
            "load_average": {"before": load_before, "after": _load()}}


def _load() -> float | None:
    """The 1-minute load average (other processes compete for the cores; the numbers need it)."""
    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


def markdown(result: dict[str, Any]) -> str:
    """The table (one row per executor)."""
    label = result.get("label") or CASES["a"]["label"]
    lines = [f"## Sweep throughput ({result['points']} points, {label}, {result['workers']} workers)", "",
             "| executor | NLP | points | solves | solver builds | failed | wall s | solves/s | median point s | "
             "≤ 60 s for 100? |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        build = "build once" if r.get("build", "once") == "once" else "rebuild per point"
        if not r["ok"]:
            lines.append(f"| {r['executor']} | {build} | – | – | – | – | – | – | – | error: {r['error']} |")
            continue
        goal = "yes" if r["solves"] >= 100 and r["wall_s"] <= 60 else (
            "no" if r["solves"] >= 100 else "(fewer points)")
        lines.append(f"| {r['description']} | {build} | {r['points']} | {r['solves']} | {r.get('solver_builds', '–')} "
                     f"| {r['failed']} | {r['wall_s']:.1f} | {r['solves_per_s']:.2f} | {r['median_point_s']:.3f} | "
                     f"{goal} |")
    roles = next((r["key_roles"] for r in result["rows"] if r.get("ok") and r.get("build") == "once"), None)
    if roles:
        lines += ["", "Build once, by grid key: " + ", ".join(f"`{k}` {v}" for k, v in roles.items())
                  + " (re-solved: the key moves only bounds or parameter values, so a worker re-solves its compiled "
                    "solver; rebuilt: the key changes the NLP graph)."]
    load = result.get("load_average") or {}
    if load.get("before") is not None:
        lines += ["", f"Machine: {os.cpu_count()} cores, 1-min load average {load['before']:.1f} before, "
                      f"{load['after']:.1f} after (other processes compete for the cores)."]
    lines += ["", "Wall time includes planning (validating every point), worker start-up and the tables. "
              + ("Every row reached the same objectives (1e-9 relative)." if result["agree"]
                 else "**The rows' objectives differ** (see the sweep tests).")]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--only", default="serial,pool,dask", help="comma list of serial,pool,dask")
    parser.add_argument("--build", default="rebuild,once", help="comma list of once,rebuild (Dask: once only)")
    parser.add_argument("--case", default="h", choices=sorted(CASES), help="h: case-H style grid, a: case A")
    args = parser.parse_args(argv)
    result = run("full", workers=args.workers, points=args.points,
                 executors=tuple(filter(None, args.only.split(","))), case=args.case,
                 builds=tuple(filter(None, args.build.split(","))))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
