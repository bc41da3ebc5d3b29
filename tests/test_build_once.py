"""Build once, solve many: a compiled solver re-solved for another point gives the rebuilt solve's answer.

References computed independently of the cache: the closed-form minimizer of a parametric quadratic
program, and every point of a case-H style sweep rebuilt from scratch (``--rebuild``, the path without the
cache). Builds are counted by wrapping ``casadi.nlpsol`` (the serial executor runs in this process).
"""

from __future__ import annotations

import csv
import json
import math
import threading
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from springocp.solve import NlpBuilder, solve_nlp
from springocp.solve import nlp as nlp_module
from springocp.solve.nlp import SolverCache, reusing_solvers

ROOT = Path(__file__).resolve().parents[1]
CASE_H = ROOT / "problems" / "haddadin_2011_case_h.yaml"
#: the case-H style point of benchmarks/sweep.py (velocity-source motor, 16 intervals, ~0.2 s a point)
CASE_H_STYLE = ["motor.model=velocity_source", "motor.inertia=null", "motor.kp=null", "motor.kd=null",
                "motor.torque_feedback=false", "motor.torque_max=null", "collocation.intervals=16",
                "collocation.refine_limits=false"]


@pytest.fixture
def nlpsol_calls(monkeypatch):
    """Count ``casadi.nlpsol`` calls; a fresh process cache (earlier tests may have compiled these graphs)."""
    calls = []
    real = ca.nlpsol

    def counting(*args, **kwargs):
        calls.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(nlp_module.ca, "nlpsol", counting)
    monkeypatch.setattr(nlp_module, "_PROCESS_CACHE", threading.local())
    return calls


def _quadratic(p_value: float, lower: float):
    """min (x − p)² + (y − 2p)²  s.t.  x + y ≥ 1,  x ≥ lower; p a CasADi parameter."""
    b = NlpBuilder("SX")
    x = b.variable("x", 1, lb=lower)
    y = b.variable("y", 1)
    p = b.parameter("p", p_value)
    b.constraint("sum", x + y, lb=1.0, ub=np.inf)
    b.objective = (x - p) ** 2 + (y - 2 * p) ** 2
    return b.build()


def _closed_form(p: float, lower: float) -> tuple[float, float]:
    """The minimizer of :func:`_quadratic` by hand: the unconstrained (p, 2p), else the projection onto
    x + y = 1 ((1 − 3p)/2 added to each), with x clamped at ``lower`` (then y = max(2p, 1 − lower))."""
    x, y = p, 2 * p
    if x + y < 1:
        x, y = x + (1 - 3 * p) / 2, y + (1 - 3 * p) / 2
    if x < lower:
        x, y = lower, max(2 * p, 1 - lower)
    return x, y


def test_parameter_and_bounds_reuse_one_solver(nlpsol_calls):
    cache = SolverCache()
    cases = [(1.0, -5.0), (0.1, -5.0), (0.2, 0.7), (-1.0, 0.3)]  # p moves the optimum, lower is a bound
    with reusing_solvers(cache):
        solutions = [solve_nlp(_quadratic(p, lower)) for p, lower in cases]
    assert len(nlpsol_calls) == 1  # one solver for the four solves
    assert (cache.builds, cache.reuses) == (1, 3)
    assert [s.solver_reused for s in solutions] == [False, True, True, True]
    for (p, lower), sol in zip(cases, solutions):
        x, y = _closed_form(p, lower)
        assert sol.success
        assert sol.values["x"] == pytest.approx(x, abs=1e-7) and sol.values["y"] == pytest.approx(y, abs=1e-7)
    # another graph (a coefficient that is a constant, not a parameter) is another solver
    b = NlpBuilder("SX")
    z = b.variable("z", 1)
    b.objective = (z - 3.0) ** 2
    with reusing_solvers(cache):
        assert solve_nlp(b.build()).values["z"] == pytest.approx(3.0, abs=1e-8)
    assert cache.builds == 2
    with reusing_solvers(False):  # off: a fresh build, no graph key
        assert solve_nlp(_quadratic(1.0, -5.0)).graph_key == ""
    m = NlpBuilder("MX")  # MX graphs are not keyed (their serialization can cost more than the build)
    w = m.variable("w", 1)
    m.objective = (w - 1.0) ** 2
    with reusing_solvers(cache):
        assert solve_nlp(m.build()).graph_key == "" and solve_nlp(m.build()).graph_key == ""
    assert (cache.builds, cache.reuses) == (2, 3)
    other: list = []  # a thread of the same process (a multi-threaded Dask worker) has its own solvers
    thread = threading.Thread(target=lambda: other.append(nlp_module.process_solver_cache()))
    thread.start()
    thread.join()
    assert other[0] is not nlp_module.process_solver_cache()


#: the one-cycle throw of the Figs. 7-8 sweep (switching times, free launch time) on the velocity-source motor
#: and 20 RK4 steps per arc, without the limit refinement (~0.2 s a solve)
SWITCHING_STYLE = CASE_H_STYLE[:6] + ["formulation=switching_times", "horizon.final_time=null",
                                      "horizon.final_time_min=0.1", "horizon.final_time_max=0.8",
                                      "switching.stiffness=null", "switching.motor=[min, max]",
                                      "switching.durations=[0.15, 0.3]", "switching.steps_per_arc=20",
                                      "switching.refine_limits=false"]


def _sweep(tmp_path: Path, name: str, grid: list[str], extra: list[str], style: list[str] = CASE_H_STYLE
           ) -> tuple[dict, dict]:
    from springocp.cli import main

    out = tmp_path / name
    argv = ["sweep", str(CASE_H), *[a for s in style for a in ("--set", s)],
            *[a for g in grid for a in ("--grid", g)], "--serial", "--no-verify", "--no-figure", "--quiet",
            "--out", str(out), *extra]
    assert main(argv) == 0
    with open(out / "sweep.csv") as fh:
        rows = {r["point"]: float(r["objective"]) for r in csv.DictReader(fh)}
    return rows, json.loads((out / "sweep.json").read_text())


def test_build_once_sweep_matches_rebuild(tmp_path, nlpsol_calls):
    """A 2 × 2 × 2 case-H style grid: σ (eq. 36) and the link inertia M are CasADi parameters of the ODE and
    the fixed horizon one of the grid (h = t_f/N), so one solver serves the eight points; the reference
    rebuilds each point with its numbers as constants of the graph (M in the Pinocchio model). The interval
    count changes the NLP's structure: a solver per value."""
    grid = ["joint.sigma=radians(3,15)", "link.inertia=0.8,1.2", "horizon.final_time=0.5,0.6"]
    rebuilt, manifest_rebuilt = _sweep(tmp_path, "rebuild", grid, ["--rebuild"])
    rebuilds = len(nlpsol_calls)
    once, manifest = _sweep(tmp_path, "once", grid, [])
    builds = len(nlpsol_calls) - rebuilds
    assert rebuilds == 8 and builds == 1  # one solver for every σ, inertia and horizon
    assert manifest["last_run"]["solver_builds"] == 1 and manifest["last_run"]["solver_reuses"] == 7
    assert manifest["key_roles"] == {"joint.sigma": "re-solved", "link.inertia": "re-solved",
                                     "horizon.final_time": "re-solved"}
    assert set(manifest_rebuilt["key_roles"].values()) == {"unknown"}
    assert rebuilt.keys() == once.keys() and len(once) == 8
    for point, value in rebuilt.items():
        assert math.isfinite(value)
        assert abs(once[point] - value) <= 1e-9 * abs(value), point
    assert len(set(once.values())) == 8  # eight different optima: no point read another's answer
    md = (tmp_path / "once" / "sweep.md").read_text()
    assert "`link.inertia` moves only bounds" in md and "`horizon.final_time` moves only bounds" in md
    nlp_module.process_solver_cache().clear()
    before = len(nlpsol_calls)
    _, structural = _sweep(tmp_path, "intervals", ["joint.sigma=radians(3,15)", "collocation.intervals=12,16"], [])
    assert len(nlpsol_calls) - before == 2  # one per interval count
    assert structural["key_roles"] == {"joint.sigma": "re-solved", "collocation.intervals": "rebuilt"}


def test_switching_times_build_once(tmp_path, nlpsol_calls):
    """The MX switching-time NLP keyed before it is built: a σ × θ̇_max grid of the one-cycle throw with two
    starts per point builds one graph and one solver for the eight solves, and reaches the objectives of
    every start rebuilt with constants (1e-9)."""
    from springocp.solve.nlp import process_solver_cache

    grid = ["joint.sigma=radians(3,15)", "motor.velocity_max=radians(20,45)"]
    rebuilt, _ = _sweep(tmp_path, "rebuild", grid, ["--rebuild", "--starts", "2"], SWITCHING_STYLE)
    rebuilds = len(nlpsol_calls)
    once, manifest = _sweep(tmp_path, "once", grid, ["--starts", "2"], SWITCHING_STYLE)
    assert rebuilds == 8 and len(nlpsol_calls) - rebuilds == 1
    assert (process_solver_cache().graph_builds, process_solver_cache().graph_reuses) == (1, 7)
    assert manifest["key_roles"] == {"joint.sigma": "re-solved", "motor.velocity_max": "re-solved"}
    for point, value in rebuilt.items():
        assert math.isfinite(value)
        assert abs(once[point] - value) <= 1e-9 * abs(value), point
    assert len(set(once.values())) == 4
    for point in once:  # every start, not only the best
        starts = [json.loads((tmp_path / m / "points" / point / "result.json").read_text())["provenance"]["sweep"]
                  ["starts"] for m in ("rebuild", "once")]
        for a, b in zip(*starts):
            assert abs(a["objective"] - b["objective"]) <= 1e-9 * abs(a["objective"]), point


def test_build_once_key_in_sweep_file(tmp_path):
    import yaml

    from springocp.problem import ProblemError
    from springocp.sweep.spec import SweepSpec, read_sweep_file

    assert SweepSpec(problem=CASE_H).build_once is True
    path = ROOT / "problems" / "sweeps" / "haddadin_2011_case_a.sweep.yaml"
    assert read_sweep_file(path).build_once is True
    data = yaml.safe_load(path.read_text())
    data["sweep"]["build_once"] = "sometimes"
    bad = tmp_path / "bad.sweep.yaml"
    data["sweep"]["problem"] = str(ROOT / "problems" / "haddadin_2011_case_a.yaml")
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ProblemError, match="sweep.build_once"):
        read_sweep_file(bad)
