"""Benchmark 1: the two formulations of each problem side by side.

Per entry and formulation: ``repeats`` fresh builds and solves from the default start (median and
spread of build, solve, iterations, time per iteration; NLP sizes and non-zeros; the objective), the
agreement of the two objectives from that same start (1e-6 relative, else flagged with the lower one),
and — for entries with seeded starts — the same pair from the default and ``seeds`` random starts:
per start which formulation ends lower, and how often each reaches the best optimum found.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from benchmarks.common import AGREEMENT_RTOL, agreement, isolated, spread
from benchmarks.registry import Entry, load_entry


def _measure(case: Any, formulation: str) -> dict[str, Any]:
    return case.measure(formulation)


def _multistart(case: Any, formulation: str, seeds: list[int | None]) -> list[dict[str, Any]]:
    return case.multistart(formulation, seeds)


def _cross_check(case: Any) -> dict[str, Any]:
    return case.cross_check()


def summarize_formulation(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Median/spread of the timings of repeated runs, sizes and objective of the first good one."""
    good = [r for r in runs if "error" not in r]
    if not good:
        return {"available": False, "error": runs[0].get("error", "no run") if runs else "no run"}
    first = good[0]
    return {
        "available": True, "runs": len(good), "status": first["status"], "success": all(r["success"] for r in good),
        "objective": first["objective"],
        "objective_spread": float(np.ptp([r["objective"] for r in good])) if len(good) > 1 else 0.0,
        "iterations": int(first["iterations"]), "sizes": first.get("sizes", {}),
        **{k: spread([r.get(k, math.nan) for r in good]) for k in ("graph_s", "build_s", "solve_s", "per_iter_s")},
        "total_s": spread([sum(v for v in (r.get("graph_s"), r.get("build_s"), r.get("solve_s"))
                               if v is not None and np.isfinite(v)) for r in good]),
    }


def compare_starts(a: list[dict], b: list[dict], names: tuple[str, str], rtol: float = AGREEMENT_RTOL) -> dict:
    """Per start, which formulation ended lower; how often each reached the best optimum found overall."""
    per_start, counts = [], {"agree": 0, names[0]: 0, names[1]: 0, "failed": 0}
    for ra, rb in zip(a, b):
        if not (ra.get("success") and rb.get("success")):
            counts["failed"] += 1
            per_start.append({"seed": ra.get("seed"), "agree": False, "lower": None, "flag": "a solve failed",
                              names[0]: ra.get("objective"), names[1]: rb.get("objective")})
            continue
        ag = agreement(ra["objective"], rb["objective"], names, rtol)
        counts["agree" if ag["agree"] else ag["lower"]] += 1
        per_start.append({"seed": ra.get("seed"), **ag, names[0]: ra["objective"], names[1]: rb["objective"]})
    objs = [r["objective"] for r in a + b if r.get("success")]
    best = min(objs) if objs else math.nan
    reach = {}
    for name, runs in ((names[0], a), (names[1], b)):
        ok = [r for r in runs if r.get("success")]
        hits = [r for r in ok if abs(r["objective"] - best) <= rtol * max(abs(best), 1e-300)]
        reach[name] = {"starts": len(runs), "converged": len(ok), "reached_best": len(hits),
                       "median_solve_s": spread([r["solve_s"] for r in runs])["median"],
                       "median_iterations": spread([r["iterations"] for r in runs])["median"],
                       "objectives": [r.get("objective") for r in runs]}
    return {"best_objective": best, "counts": counts, "reach": reach, "per_start": per_start}


def run_entry(entry: Entry, repeats: int, seeds: int, timeout: float) -> dict[str, Any]:
    """All measurements of one entry; a missing or broken entry comes back with ``available: False``."""
    case, reason = load_entry(entry)
    if case is None:
        return {"name": entry.name, "available": False, "error": reason}
    out: dict[str, Any] = {"name": entry.name, "available": True, "pair": list(case.pair), "note": case.note,
                           "formulations": {}}
    for form in case.pair:
        runs = []
        for _ in range(min(repeats, entry.repeats or repeats)):
            res = isolated(_measure, case, form, timeout=timeout)
            runs.append(res["value"] if res["ok"] else {"error": res["error"]})
            if not res["ok"]:
                break
        out["formulations"][form] = summarize_formulation(runs)
    forms = out["formulations"]
    if len(case.pair) == 2 and all(forms[f].get("available") for f in case.pair):
        a, b = (forms[f] for f in case.pair)
        out["agreement"] = agreement(a["objective"], b["objective"], tuple(case.pair))
        out["ratios"] = {
            "build": _ratio(b["build_s"]["median"] + _nz(b["graph_s"]["median"]),
                            a["build_s"]["median"] + _nz(a["graph_s"]["median"])),
            "solve": _ratio(b["solve_s"]["median"], a["solve_s"]["median"]),
            "per_iter": _ratio(b["per_iter_s"]["median"], a["per_iter_s"]["median"]),
            "total": _ratio(b["total_s"]["median"], a["total_s"]["median"]),
        }
    if entry.cross_check and seeds >= 20 and len(case.pair) == 2:  # full runs only
        res = isolated(_cross_check, case, timeout=timeout)
        if res["ok"]:
            c = res["value"]
            a, b = case.pair
            c["check"] = {f"{b} at {a}": agreement(c[f"{b} warm-started at {a}"], c[a], (f"{b} warm", a)),
                          f"{a} at {b}": agreement(c[f"{a} warm-started at {b}"], c[b], (f"{a} warm", b))}
            out["cross_check"] = c
        else:
            out["cross_check"] = {"error": res["error"]}
    if entry.multistart and seeds > 0 and len(case.pair) == 2:
        seed_list: list[int | None] = [None] + list(range(seeds))
        ms = {}
        for form in case.pair:
            res = isolated(_multistart, case, form, seed_list, timeout=timeout * 2)
            ms[form] = res["value"] if res["ok"] else [{"seed": s, "success": False, "error": res["error"]}
                                                         for s in seed_list]
        out["multistart"] = compare_starts(ms[case.pair[0]], ms[case.pair[1]], tuple(case.pair))
        out["multistart"]["random_starts"] = seeds
    return out


def _nz(x: float) -> float:
    return x if x is not None and np.isfinite(x) else 0.0


def _ratio(num: float, den: float) -> float:
    """``num / den`` (the second formulation over the first); NaN when undefined."""
    if not (np.isfinite(num) and np.isfinite(den)) or den <= 0:
        return math.nan
    return float(num / den)


def run(entries: list[Entry], repeats: int, seeds: int, timeout: float = 600.0) -> list[dict[str, Any]]:
    """Benchmark 1 over the registry."""
    results = []
    for entry in entries:
        print(f"  joint vs reduced: {entry.name}", flush=True)
        results.append(run_entry(entry, repeats, seeds, timeout))
    return results
