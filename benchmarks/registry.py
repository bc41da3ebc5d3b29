"""The problems the suite benchmarks: one entry per problem, each a small case object.

An entry names the module it needs; if that module is missing or the case fails to load, the entry is
reported as unavailable in every table instead of stopping the run. Cases expose one protocol:

- ``pair``: the two formulations compared (or one, for a problem without springs);
- ``measure(formulation) -> dict``: one fresh build and solve from the default start (status, success,
  objective, iterations, graph_s, build_s, solve_s, sizes);
- ``multistart(formulation, seeds) -> list[dict]``: solves from seeded random starts (``None`` = the
  default start), the NLP built once.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from benchmarks.common import ReusableSolver, per_iteration
from springocp.solve.nlp import NlpBuilder, ipopt_options

#: How far a random start moves the non-stop nodes, as a fraction of each joint's position range.
PERTURBATION = 0.25


@contextlib.contextmanager
def graph_type(graph: str | None) -> Iterator[None]:
    """Build ``multibody_trajectory`` NLPs on an SX or MX graph for the options study; ``None`` keeps the
    problem's own ``solver.graph`` (the toolkit default: MX, not expanded)."""
    from springocp.workflows import multibody_trajectory as mt

    original = mt.NlpBuilder
    if graph is not None:
        mt.NlpBuilder = lambda *_args, **_kw: NlpBuilder(graph)  # type: ignore[misc]
    try:
        yield
    finally:
        mt.NlpBuilder = original


# --------------------------------------------------------------------------------------------------
@dataclass
class TrajectoryCase:
    """A ``multibody_trajectory`` problem (Schmit & Okada 2013 and the spine's arm)."""

    name: str
    loader: Callable[[list[str]], Any]  # overrides -> validated problem
    pair: tuple[str, ...] = ("joint", "reduced")
    overrides: tuple[str, ...] = ()
    note: str = ""

    def problem(self, formulation: str, extra: tuple[str, ...] | list[str] = ()):
        return self.loader(list(self.overrides) + [f"formulation={formulation}"] + list(extra))

    def setup(self, problem) -> dict[str, Any]:
        """Robot, grid, springs, bounds and the default start (IK + smoothstep), timed."""
        from springocp.workflows import multibody_trajectory as mt

        t0 = time.perf_counter()
        robot = mt.build_robot(problem)
        grid = mt.HermiteTimeGrid(problem.horizon, problem.trajectory.intervals, problem.trajectory.quadrature_points)
        springs = mt.build_springs(problem, robot)
        lo, hi = mt.position_bounds(problem, robot, springs)
        x0, v0 = mt.initial_trajectory(problem, robot, grid, lo, hi)
        return {"robot": robot, "grid": grid, "springs": springs, "lo": lo, "hi": hi, "x0": x0, "v0": v0,
                "setup_s": time.perf_counter() - t0}

    def build(self, formulation: str, extra=(), graph: str | None = None, options: dict | Callable | None = None,
              plugin: str = "ipopt", ctx: dict | None = None) -> tuple[ReusableSolver, dict, Any]:
        """The package's NLP and its solver, with graph and solver-creation times: the path ``run`` takes
        (``solver.derivatives``: the stage-wise build with structured derivatives by default,
        :func:`springocp.workflows.multibody_trajectory.derivatives_path`), or the whole-graph build
        (``build_trajectory_nlp``) when ``graph`` (``MX``/``SX``) is given or the file says ``graph``.
        ``options`` replace IPOPT's options from the file; on the structured path the derivative
        functions join them, and their assembly counts as build time."""
        from springocp.solve.structured import structured_options, with_structured_defaults
        from springocp.workflows import multibody_trajectory as mt
        from springocp.workflows.hermite_stages import build_stage_trajectory_nlp

        problem = self.problem(formulation, extra)
        ctx = ctx or self.setup(problem)
        qp0 = mt.optimal_springs(problem, ctx["robot"], ctx["grid"], ctx["springs"], ctx["x0"], ctx["v0"])
        active = [a for _, _, a in qp0]
        structured = graph is None and mt.derivatives_path(problem, formulation, ctx["robot"])[0] == "structured"
        args = (problem, ctx["robot"], ctx["grid"], ctx["springs"], ctx["x0"], ctx["v0"], formulation, active)
        t0 = time.perf_counter()
        if structured:
            tnlp = build_stage_trajectory_nlp(*args)
        else:
            with graph_type(graph):
                tnlp = mt.build_trajectory_nlp(*args)
        graph_s = time.perf_counter() - t0
        opts = options if options is not None else ipopt_options(problem.solver)
        if callable(opts):
            opts = opts(tnlp.nlp)
        derivatives_s = 0.0
        if structured:
            if options is None:  # the file's options, completed as solve_structured completes them
                opts = with_structured_defaults(tnlp.nlp, opts, plugin)
            t0 = time.perf_counter()
            opts = structured_options(tnlp.nlp, opts)
            derivatives_s = time.perf_counter() - t0
        solver = ReusableSolver(tnlp.nlp, opts, plugin)
        solver.build_s += derivatives_s
        ctx = {**ctx, "graph_s": graph_s, "problem": problem, "derivatives": "structured" if structured else "graph"}
        return solver, ctx, tnlp

    def start(self, solver: ReusableSolver, ctx: dict, formulation: str, x, v) -> np.ndarray:
        """Packed start: nodes, and for ``joint`` the closed-form springs of that trajectory (as ``run`` does)."""
        from springocp.workflows import multibody_trajectory as mt

        values = {"positions": x, "scaled_velocities": v}
        if formulation == "joint":
            qp = mt.optimal_springs(ctx["problem"], ctx["robot"], ctx["grid"], ctx["springs"], x, v)
            values.update({f"spring_{s.name}": y for s, (y, _, _) in zip(ctx["springs"], qp)})
        return solver.nlp.pack(values)

    def random_nodes(self, ctx: dict, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The default node trajectory with its non-stop nodes perturbed within the joint bounds (seeded).

        Nodes inside stop and rest windows (including the periodic end node) keep their values, so the
        stop constraints hold at the start; the path constraints between nodes may not, IPOPT restores.
        """
        problem, grid = ctx["problem"], ctx["grid"]
        x, v = np.array(ctx["x0"], float), np.array(ctx["v0"], float)
        keep = np.zeros(grid.intervals + 1, bool)
        spans = [s.span for s in problem.constraints.frame_stops] + [tuple(w) for w in problem.constraints.rest_windows]
        for t0, t1 in spans:
            keep[grid.node_index(t0): grid.node_index(t1) + 1] = True
        if problem.constraints.periodic:
            keep[[0, -1]] = keep[0] or keep[-1]
        lo, hi = ctx["lo"], ctx["hi"]
        width = np.where(np.isfinite(hi - lo), hi - lo, 2 * np.pi)
        rng = np.random.default_rng(seed)
        free = np.flatnonzero(~keep)
        dx = rng.uniform(-1, 1, (x.shape[0], free.size)) * PERTURBATION * width[:, None]
        dv = rng.uniform(-1, 1, (x.shape[0], free.size)) * PERTURBATION * width[:, None] * grid.dt
        margin = 1e-3 * width[:, None]
        x[:, free] = np.clip(x[:, free] + dx, np.where(np.isfinite(lo), lo, -np.inf)[:, None] + margin,
                             np.where(np.isfinite(hi), hi, np.inf)[:, None] - margin)
        v[:, free] += dv
        return x, v

    def measure(self, formulation: str, extra=(), graph: str | None = None, options: dict | Callable | None = None,
                plugin: str = "ipopt") -> dict[str, Any]:
        solver, ctx, _ = self.build(formulation, extra, graph, options, plugin)
        out = solver.solve(self.start(solver, ctx, formulation, ctx["x0"], ctx["v0"]))
        out.pop("x", None)
        return {**out, "setup_s": ctx["setup_s"], "graph_s": ctx["graph_s"], "build_s": solver.build_s,
                "sizes": solver.sizes, "per_iter_s": per_iteration(out["solve_s"], out["iterations"]),
                "derivatives": ctx["derivatives"]}

    def cross_check(self) -> dict[str, Any]:
        """``run`` each formulation, then each warm-started (primal-dual) at the other's optimum: a pair that
        disagrees from the same start but where each stays at the other's point has the same minimizers."""
        from springocp.workflows import multibody_trajectory as mt

        a, b = self.pair
        ra, rb = mt.run(self.problem(a)), mt.run(self.problem(b))
        b_at_a = mt.run(self.problem(b), warm_start=ra)
        a_at_b = mt.run(self.problem(a), warm_start=rb)
        return {a: ra.objective, b: rb.objective, f"{b} warm-started at {a}": b_at_a.objective,
                f"{a} warm-started at {b}": a_at_b.objective,
                "statuses": [ra.status, rb.status, b_at_a.status, a_at_b.status]}

    def multistart(self, formulation: str, seeds: list[int | None], extra=()) -> list[dict[str, Any]]:
        solver, ctx, _ = self.build(formulation, extra)
        out = []
        for seed in seeds:
            x, v = (ctx["x0"], ctx["v0"]) if seed is None else self.random_nodes(ctx, seed)
            r = solver.solve(self.start(solver, ctx, formulation, x, v))
            r.pop("x", None)
            out.append({"seed": seed, **r, "build_s": solver.build_s})
        return out


# --------------------------------------------------------------------------------------------------
@dataclass
class PluglessCase:
    """van der Spaa et al. 2019, the plugless spindle arm (``kind: spindle_cycle``), joint vs reduced.

    One start = the workflow's ``solve_start`` (build, seeded guess, smoothing continuation, polish);
    the build and solve are not separated there, so ``solve_s`` is the whole start and ``build_s`` NaN.
    Seed 0 is the problem file's default first start.
    """

    name: str
    quick_grid: bool
    pair: tuple[str, ...] = ("joint", "reduced")
    note: str = "one start = build + continuation solves (not separable)"
    fields: dict = field(default_factory=dict)

    def problem(self, formulation: str):
        from springocp.reproduce import vanderspaa_2019 as vs

        return vs._plugless(self.quick_grid, formulation=formulation, **self.fields)

    def _one(self, formulation: str, seed: int) -> dict[str, Any]:
        from springocp.workflows import spindle_cycle as sc

        s = sc.solve_start(self.problem(formulation), seed)
        return {"seed": seed, "status": s["status"], "success": bool(s["success"]), "objective": float(s["objective"]),
                "iterations": int(s["iterations"]), "solve_s": float(s["time"]), "build_s": math.nan,
                "graph_s": math.nan, "violation": float(s["violation"]), "sizes": s["sizes"],
                "per_iter_s": per_iteration(s["time"], s["iterations"])}

    def measure(self, formulation: str) -> dict[str, Any]:
        return self._one(formulation, 0)

    def multistart(self, formulation: str, seeds: list[int | None]) -> list[dict[str, Any]]:
        return [self._one(formulation, 0 if s is None else int(s) + 1) for s in seeds]


# --------------------------------------------------------------------------------------------------
@dataclass
class ElasticJointCase:
    """Haddadin et al. 2011 (``kind: elastic_joint``): switching times (reduced) vs collocation."""

    name: str
    case: str
    pair: tuple[str, ...] = ("switching_times", "collocation")
    note: str = "different discretizations (RK4 arcs vs Hermite–Simpson): agreement to discretization error"
    overrides: tuple[str, ...] = ()

    def problem(self, formulation: str):
        from springocp.problem import load_problem
        from springocp.reproduce.haddadin_2011 import PROBLEMS

        return load_problem(PROBLEMS / f"haddadin_2011_case_{self.case}.yaml",
                            list(self.overrides) + [f"formulation={formulation}"])

    def measure(self, formulation: str) -> dict[str, Any]:
        from springocp.workflows import elastic_joint as ej

        t0 = time.perf_counter()
        r = ej.run(self.problem(formulation))
        wall = time.perf_counter() - t0
        return {"status": r.status, "success": bool(r.success), "objective": float(r.objective),
                "iterations": int(r.iterations), "graph_s": math.nan, "build_s": float(r.build_time_s),
                "solve_s": float(r.solve_time_s), "wall_s": wall, "sizes": dict(r.nlp),
                "per_iter_s": per_iteration(r.solve_time_s, r.iterations),
                "link_velocity_final": float(r.metrics["link_velocity_final"])}

    def multistart(self, formulation: str, seeds: list[int | None]) -> list[dict[str, Any]]:
        raise NotImplementedError("no seeded starts for the elastic-joint transcriptions")


# --------------------------------------------------------------------------------------------------
def schmit_loader(quick: bool, extra: tuple[str, ...] = ()) -> Callable[[list[str]], Any]:
    def load(overrides: list[str]):
        from springocp.reproduce import schmit_okada_2013 as so

        return so.load([*extra, *overrides], quick)

    return load


def file_loader(stem: str) -> Callable[[list[str]], Any]:
    def load(overrides: list[str]):
        from springocp.problem import load_problem
        from springocp.reproduce.haddadin_2011 import PROBLEMS

        return load_problem(PROBLEMS / f"{stem}.yaml", overrides)

    return load


LAMBDA0 = tuple(f"springs[{i}].curvature_weight=0" for i in range(3))


@dataclass
class Entry:
    """One registry row: a name, the module it needs, and how to make its case."""

    name: str
    module: str
    make: Callable[[], Any]
    full_only: bool = False  # skipped by --quick
    multistart: bool = True  # random starts for this entry
    repeats: int | None = None  # fewer repeats than the mode's (an expensive build)
    cross_check: bool = False  # warm-start each formulation at the other's optimum (full runs)


def registry(mode: str) -> list[Entry]:
    """Every benchmarked problem for ``mode`` (``full``, ``quick``: cheap entries, ``tiny``: smoke test)."""
    quick = mode != "full"
    entries = [
        Entry("schmit_okada_2013_3dof (coarse)", "springocp.reproduce.schmit_okada_2013",
              lambda: TrajectoryCase("schmit_okada_2013_3dof (coarse)", schmit_loader(True),
                                     note="20 time / 4 spring intervals, 3 Gauss points"), cross_check=True),
        Entry("schmit_okada_2013_3dof (coarse, λ=0)", "springocp.reproduce.schmit_okada_2013",
              lambda: TrajectoryCase("schmit_okada_2013_3dof (coarse, λ=0)", schmit_loader(True), overrides=LAMBDA0,
                                     note="no curvature penalty: the formulations' local optima differ"),
              cross_check=True),
        Entry("schmit_okada_2013_3dof (full)", "springocp.reproduce.schmit_okada_2013",
              lambda: TrajectoryCase("schmit_okada_2013_3dof (full)", schmit_loader(False),
                                     note="the shipped file: 40 time / 8 spring intervals, 4 Gauss points"),
              full_only=True, multistart=False, repeats=2),
        Entry("arm_3dof_waypoints", "springocp.workflows.multibody_trajectory",
              lambda: TrajectoryCase("arm_3dof_waypoints", file_loader("arm_3dof_waypoints"), pair=("joint",),
                                     note="no springs: one formulation"), multistart=False),
        Entry("vanderspaa_2019_plugless", "springocp.workflows.spindle_cycle",
              lambda: PluglessCase("vanderspaa_2019_plugless", quick_grid=quick,
                                   note=f"{24 if quick else 50} position intervals; one start = build + "
                                        "continuation solves")),
        Entry("haddadin_2011_case_a", "springocp.workflows.elastic_joint",
              lambda: ElasticJointCase("haddadin_2011_case_a", "a"), multistart=False),
        Entry("haddadin_2011_case_b", "springocp.workflows.elastic_joint",
              lambda: ElasticJointCase("haddadin_2011_case_b", "b"), multistart=False),
    ]
    if mode == "tiny":
        keep = ("arm_3dof_waypoints", "haddadin_2011_case_a")
        return [e for e in entries if e.name in keep]
    if mode == "quick":
        drop = ("schmit_okada_2013_3dof (coarse, λ=0)", "haddadin_2011_case_b")
        return [e for e in entries if not e.full_only and e.name not in drop]
    return entries


def load_entry(entry: Entry) -> tuple[Any | None, str]:
    """The entry's case, or ``(None, reason)`` when its module is missing or broken."""
    try:
        importlib.import_module(entry.module)
        return entry.make(), ""
    except Exception as exc:  # noqa: BLE001 - reported in the table
        return None, f"unavailable: {type(exc).__name__}: {exc}"
