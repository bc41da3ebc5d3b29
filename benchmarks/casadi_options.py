"""Benchmark 4: CasADi graph and solver options that matter, on the Schmit & Okada NLPs.

Each configuration builds the package's NLP (``build_trajectory_nlp``; MX graphs by swapping the
builder's graph type) and solves it from the default start, isolated with a time cap. A plugin that
does not load, rejects the problem's structure or crashes is reported as "not applicable" with the
reason. Never JIT an expanded SX NLP (see DESIGN: a 94 MB C file gcc did not finish in 15 min); JIT is
tried on the MX graph of the coarse problem only.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

from benchmarks.common import agreement, isolated
from benchmarks.registry import TrajectoryCase, schmit_loader
from springocp.solve.nlp import ipopt_options

JIT = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"]}}


@dataclass
class Config:
    """One option set: formulation, graph, how to change the problem's IPOPT options, plugin."""

    label: str
    formulation: str = "joint"
    graph: str | None = None  # None: the problem's own solver.graph (default MX, not expanded)
    plugin: str = "ipopt"
    ipopt: dict = field(default_factory=dict)  # merged into the "ipopt" dict
    top: dict = field(default_factory=dict)  # merged into the nlpsol options (expand, jit, ...)
    options: Any = None  # full plugin options (non-IPOPT plugins), or a function of the NLP giving them
    timeout: float = 300.0


SQP = {"qpsol": "qrqp", "convexify_strategy": "regularize",
       "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False},
       "max_iter": 300, "tol_pr": 1e-8, "tol_du": 1e-8, "print_time": False, "print_iteration": False,
       "print_header": False, "print_status": False, "expand": True}


def FATROP(nlp) -> dict:  # noqa: N802 - an options table that needs the NLP (its equality rows)
    return {"structure_detection": "auto", "equality": [bool(e) for e in (nlp.lbg == nlp.ubg)], "expand": True,
            "print_time": False, "fatrop": {"print_level": 0}}


BLOCKSQP = {"linsol": "ldl", "max_iter": 300, "print_time": False, "print_header": False, "print_iteration": False,
            "expand": True}


def configs(mode: str) -> list[Config]:
    base = [
        Config("joint, MX, no expand (default)"),
        Config("joint, SX", graph="SX"),
        Config("joint, MX + expand", graph="MX", top={"expand": True}),
        Config("joint, L-BFGS", ipopt={"hessian_approximation": "limited-memory"}),
        Config("joint, linear solver spral", ipopt={"linear_solver": "spral"}),
        Config("joint, sqpmethod + qrqp", plugin="sqpmethod", options=SQP),
        Config("joint, fatrop (structure detection)", plugin="fatrop", options=FATROP, timeout=120),
        Config("joint, blocksqp (ldl)", plugin="blocksqp", options=BLOCKSQP, timeout=120),
        Config("reduced, exact Hessian (MX, default)", formulation="reduced"),
        Config("reduced, L-BFGS, tol 1e-9", formulation="reduced",
               ipopt={"hessian_approximation": "limited-memory", "max_iter": 1000}),
        Config("reduced, L-BFGS, tol 1e-6", formulation="reduced",
               ipopt={"hessian_approximation": "limited-memory", "tol": 1e-6, "max_iter": 1000}),
        Config("reduced, L-BFGS, tol 1e-4", formulation="reduced",
               ipopt={"hessian_approximation": "limited-memory", "tol": 1e-4, "max_iter": 1000}),
    ]
    if mode == "tiny":
        return [base[0], base[1], base[6]]
    if mode == "quick":
        return [base[i] for i in (0, 1, 3, 5, 6, 10)]
    if mode == "full":
        base.insert(3, Config("joint, MX, JIT (gcc -O1)", graph="MX", top={"expand": False, **JIT}, timeout=240))
        base.append(Config("reduced, SX exact Hessian", formulation="reduced", graph="SX", timeout=120))
    return base


def options_for(cfg: Config, problem) -> dict:
    if callable(cfg.options):
        return cfg.options
    if cfg.options is not None:
        return copy.deepcopy(cfg.options)
    opts = ipopt_options(problem.solver)
    opts["ipopt"].update(cfg.ipopt)
    opts.update(cfg.top)
    return opts


def _measure(case: TrajectoryCase, cfg: Config) -> dict[str, Any]:
    if cfg.top.get("jit"):  # runs in the isolated child: its scratch C files go to a temporary folder
        import os
        import tempfile

        os.chdir(tempfile.mkdtemp(prefix="springocp_jit_"))
    opts = options_for(cfg, case.problem(cfg.formulation))
    m = case.measure(cfg.formulation, graph=cfg.graph, options=opts, plugin=cfg.plugin)
    m["total_s"] = m["graph_s"] + m["build_s"] + m["solve_s"]
    return m


def run_grid(grid: str, mode: str) -> dict[str, Any]:
    """All configurations on one grid (``coarse`` or ``full``) of Schmit & Okada."""
    case = TrajectoryCase(f"schmit_okada_2013_3dof ({grid})", schmit_loader(grid == "coarse"))
    rows = []
    for cfg in configs(mode):
        if grid == "full" and any(k in cfg.label for k in ("JIT", "reduced, exact", "fatrop", "blocksqp", "sqpmethod",
                                                             "spral", "reduced, SX exact")):
            continue  # coarse grid only (reduced exact on the full grid: benchmark 1 measures it)
        print(f"  options ({grid}): {cfg.label}", flush=True)
        res = isolated(_measure, case, cfg, timeout=cfg.timeout, quiet=True)
        if res["ok"]:
            rows.append({"label": cfg.label, "formulation": cfg.formulation, "applicable": True, **res["value"]})
        else:
            reason = res["error"]
            if cfg.plugin == "fatrop":
                reason = ("structure detection rejects the NLP: its variables are grouped by block (all positions, "
                          "all velocities, global spring parameters), not stage by stage, and constraints couple "
                          f"stages ({reason.split(':')[0]})")
            rows.append({"label": cfg.label, "formulation": cfg.formulation, "applicable": False,
                         "reason": reason})
    ref = {f: next((r for r in rows if r["applicable"] and r["formulation"] == f and r.get("success")), None)
           for f in ("joint", "reduced")}
    best_obj = min((r["objective"] for r in rows if r["applicable"] and r.get("success")), default=math.nan)
    for r in rows:
        if not r["applicable"]:
            continue
        base = ref["joint"]
        r["total_vs_default"] = r["total_s"] / base["total_s"] if base else math.nan
        r["solve_vs_default"] = r["solve_s"] / base["solve_s"] if base else math.nan
        r["vs_best_objective"] = agreement(r["objective"], best_obj, (r["label"], "best"))
    return {"grid": grid, "rows": rows, "best_objective": best_obj}


def run(mode: str) -> list[dict[str, Any]]:
    grids = ["coarse", "full"] if mode == "full" else ["coarse"]
    return [run_grid(g, mode) for g in grids]
