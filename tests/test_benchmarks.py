"""Smoke run of every benchmark at tiny size, and the joint/reduced agreement logic. Never asserts a time."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks import joint_vs_reduced, report  # noqa: E402
from benchmarks import run as bench  # noqa: E402
from benchmarks.common import agreement, isolated, loglog_slope  # noqa: E402
from benchmarks.registry import Entry  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    payload = bench.main(["--tiny", "--out", str(out)])
    return out, payload


@pytest.mark.slow  # the tiny run solves every benchmarked problem once (~50 s)
def test_tiny_run_writes_json_markdown_and_png(tiny):
    out, payload = tiny
    stem = f"{payload['meta']['date']}-tiny"
    for suffix in (".json", ".md", "_scaling.png"):
        assert (out / f"{stem}{suffix}").stat().st_size > 0
    data = json.loads((out / f"{stem}.json").read_text())
    assert set(data) >= {"meta", "headline", "joint_vs_reduced", "scaling", "baselines", "casadi_options"}
    assert data["meta"]["machine"]["cores"] >= 1
    md = (out / f"{stem}.md").read_text()
    for section in ("## 1. Joint vs reduced", "## 2. Scaling", "## 3. Baselines", "## 4. CasADi / IPOPT options",
                    "Fastest configuration per problem"):
        assert section in md


@pytest.mark.slow
def test_tiny_run_table_fields(tiny):
    _, payload = tiny
    entries = {e["name"]: e for e in payload["joint_vs_reduced"]}
    had = entries["haddadin_2011_case_a"]
    assert had["available"] and set(had["formulations"]) == {"switching_times", "collocation"}
    for f in had["formulations"].values():
        assert f["success"]
        assert {"objective", "iterations", "sizes", "build_s", "solve_s", "per_iter_s", "total_s"} <= set(f)
        assert {"variables", "constraints", "jacobian_nonzeros", "hessian_nonzeros"} <= set(f["sizes"])
        assert {"median", "min", "max", "n"} <= set(f["solve_s"])
    assert {"agree", "relative_gap", "lower", "flag"} <= set(had["agreement"])
    series = payload["scaling"][0]
    assert len(series["points"]) >= 2 and {"solve_s", "per_iter_s"} <= set(series["slopes"])
    b = payload["baselines"]
    assert {"slsqp", "opti", "nelder_mead"} <= set(b)
    opti = b["opti"]["coarse/MX"]
    assert opti["baseline"]["status"] == "Solve_Succeeded"
    assert opti["vs"]["objective"]["agree"]  # the hand-written Opti transcription is the same NLP
    rows = payload["casadi_options"][0]["rows"]
    assert {r["label"] for r in rows} >= {"joint, MX, no expand (default)", "joint, SX"}
    assert all(r["applicable"] or r["reason"] for r in rows)


def test_agreement_flags_the_lower_formulation():
    assert agreement(1.0, 1.0 + 1e-9, ("joint", "reduced"))["agree"]
    a = agreement(0.1433, 0.1580, ("joint", "reduced"))
    assert not a["agree"] and a["lower"] == "joint" and "joint lower" in a["flag"]
    b = agreement(-6.4417, -6.4416, ("joint", "reduced"))
    assert not b["agree"] and b["lower"] == "joint"
    c = agreement(2.0, 1.0, ("joint", "reduced"))
    assert c["lower"] == "reduced" and math.isclose(c["relative_gap"], 0.5)
    assert not agreement(math.nan, 1.0, ("a", "b"))["agree"]


def test_compare_starts_counts_and_best():
    a = [{"seed": None, "success": True, "objective": 1.0, "solve_s": 1, "iterations": 5},
         {"seed": 0, "success": True, "objective": 1.2, "solve_s": 1, "iterations": 5},
         {"seed": 1, "success": False, "objective": 9.0, "solve_s": 1, "iterations": 5}]
    b = [{"seed": None, "success": True, "objective": 1.0 + 1e-9, "solve_s": 2, "iterations": 4},
         {"seed": 0, "success": True, "objective": 1.1, "solve_s": 2, "iterations": 4},
         {"seed": 1, "success": True, "objective": 1.0, "solve_s": 2, "iterations": 4}]
    m = joint_vs_reduced.compare_starts(a, b, ("joint", "reduced"))
    assert m["counts"] == {"agree": 1, "joint": 0, "reduced": 1, "failed": 1}
    assert m["best_objective"] == 1.0
    assert m["reach"]["joint"]["reached_best"] == 1 and m["reach"]["reduced"]["reached_best"] == 2


def test_missing_entry_is_reported_not_raised():
    entry = Entry("not_yet_written", "springocp.workflows.no_such_module", lambda: None)
    res = joint_vs_reduced.run([entry], repeats=1, seeds=0)
    assert res[0]["available"] is False and "unavailable" in res[0]["error"]
    assert "not_yet_written" in report.joint_vs_reduced_md(res)


def test_isolated_reports_crash_and_timeout():
    assert isolated(pow, 2, 3, timeout=30) == {"ok": True, "value": 8}
    bad = isolated(int, "x", timeout=30)
    assert not bad["ok"] and "ValueError" in bad["error"]
    import time

    slow = isolated(time.sleep, 5, timeout=0.5)
    assert not slow["ok"] and "timeout" in slow["error"]


def test_loglog_slope():
    assert math.isclose(loglog_slope([10, 20, 40], [1.0, 4.0, 16.0]), 2.0)
    assert math.isnan(loglog_slope([10], [1.0]))


def test_parity_verdict_criterion():
    from benchmarks.parity import verdict

    g = {"objective": 14.587888071, "iterations": 193}
    s = {"objective": 14.587136439, "iterations": 158}
    assert verdict({"objective": 1.0, "iterations": 20}, {"objective": 1.0 + 5e-10, "iterations": 21}, {}) == "same"
    assert verdict({"objective": 1.0, "iterations": 20}, {"objective": 1.0, "iterations": 40}, {}) == \
        "same optimum, other path"
    stays = {"graph": {"from": "structured", "objective": s["objective"], "iterations": 1},
             "structured": {"from": "graph", "objective": g["objective"], "iterations": 1}}
    assert verdict(g, s, stays) == "two KKT points"
    assert verdict(g, s, {}) == "DIFFERENT"  # no cross-check: not shown to be two optima
    moves = {**stays, "graph": {"from": "structured", "objective": g["objective"], "iterations": 30}}
    assert verdict(g, s, moves) == "DIFFERENT"  # the graph path left the structured optimum
    wrong = {**stays, "structured": {"from": "graph", "objective": s["objective"], "iterations": 1}}
    assert verdict(g, s, wrong) == "DIFFERENT"  # stayed at its own optimum, not the other's


def test_parity_switches_a_real_schema_key_of_every_shipped_variant():
    """Each shipped variant's derivative key is one the schema accepts and sets (a misspelt key is refused
    by the loader). That the key is the one the workflow reads is shown by the benchmark's own rows: a path
    that did not switch would give identical solves where the table shows other iteration counts."""
    import springocp
    from benchmarks.parity import _records, derivative_key

    paths = 0
    for stem, _, overrides, _ in _records():
        problem = springocp.load_problem(ROOT / "problems" / f"{stem}.yaml", overrides=list(overrides))
        key = derivative_key(problem)
        if key is None:
            continue
        for path in ("graph", "structured"):
            loaded = springocp.load_problem(ROOT / "problems" / f"{stem}.yaml", overrides=[*overrides, f"{key}={path}"])
            value = loaded
            for part in key.split("."):
                value = getattr(value, part)
            assert value == path, (stem, key)
        paths += 1
    assert paths >= 15  # Hermite-time, collocation and position problems all have the two paths
