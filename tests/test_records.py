"""Frozen solver records (tests/records/, see its README): re-solve every record, compare with what it froze.

Each ``tests/records/<file-stem>__<variant>.json`` holds the status, objective and IPOPT iterations of one
problem file solved with the record's ``--set`` overrides. A refactor that changes no result leaves every
record reproducible: the same ``success`` and ``status``, the objective to 1e-6 relative (absolute floor
1e-9), the iterations within ±max(2, 10 %). Regenerate with ``python tests/records/make_records.py``
only when a change is meant to move an optimum.

Every Hermite-time record is also re-sampled at 100 points per interval by ``tests/limits_resampling.py``
(SciPy's cubic Hermite spline through the saved nodes) and must keep every robot limit to
:data:`LIMITS_RTOL` relative (with ``constraints.continuous_limits: false`` the arm shows 1.5e-2).

That the comparison bites was checked on the records as made (commit b379741), by adding one physical
override to every re-solve through ``RECORDS_EXTRA_SET`` (``;``-separated ``--set`` items appended to each
record's overrides; unset in normal runs, nothing is perturbed in the code):

    RECORDS_EXTRA_SET="link.inertia=1.01" pytest tests/test_records.py -k "case_d or case_h__coll"
        case D collocation  objective -7.58853 vs -7.61918 (rel 4.0e-3), iterations 9 vs 9
        case D switching    objective -7.58870 vs -7.61950 (rel 4.0e-3), iterations 5 vs 5
        case H collocation  objective -6.09557 vs -5.67719 (rel 7.4e-2), iterations 1911 vs 1259
    RECORDS_EXTRA_SET="robot.chain.joints[2].body.mass=0.505" pytest tests/test_records.py -k arm_3dof
        arm joint, reduced  objective 57.4539 vs 56.7992 (rel 1.2e-2), iterations 20 vs 21 (within ±2)
    RECORDS_EXTRA_SET="joint.stiffness=101" ... -k case_e: rel 4.1e-3 (switching: iterations 55 vs 42)
    RECORDS_EXTRA_SET="drive.m_package=1.01" ... -k plugless__joint: rel 1.3e-2
    RECORDS_EXTRA_SET="robot.chain.joints[1].body.mass=0.808" ... -k schmit_okada_2013_3dof__joint: rel 6.4e-3

every one failing on the objective: a 1 % change of one mass, inertia or stiffness moves an optimum by
~1e-3..1e-2 relative, three orders above the tolerance, while iteration counts alone often stay inside
theirs. (``link.inertia`` does not move case A at all, correctly: with t_f = kπ/ω the optimum is 2kθ̇_max.)
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORDS_DIR = ROOT / "tests" / "records"
RECORDS = sorted(RECORDS_DIR.glob("*.json"))
OBJECTIVE_RTOL, OBJECTIVE_ATOL = 1e-6, 1e-9
#: the largest limit violation (relative to the limit, positions to the range) a shipped Hermite-time
#: solution may show when re-sampled at 100 points per interval (tests/limits_resampling.py; issue 10)
LIMITS_RTOL = 1e-6


def iteration_tolerance(recorded: int) -> int:
    return max(2, int(round(0.10 * recorded)))


def resolve(record: dict) -> dict:
    """Solve the record's problem file with its overrides, as ``springocp solve FILE --set ...`` does."""
    import casadi
    import pinocchio

    import springocp

    extra = [s for s in os.environ.get("RECORDS_EXTRA_SET", "").split(";") if s.strip()]
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
        problem = springocp.load_problem(ROOT / record["file"], overrides=list(record["overrides"]) + extra)
        result = springocp.solve_problem(problem)
    limits = None
    if "t_nodes" in result.arrays and "q_nodes" in result.arrays:  # a Hermite-time trajectory
        from limits_resampling import resampled_violations

        limits = resampled_violations(problem, result)
    return {"status": result.status, "success": bool(result.success), "objective": float(result.objective),
            "iterations": int(result.iterations), "casadi": casadi.__version__, "pinocchio": pinocchio.__version__,
            "extra_overrides": extra, "limits": limits, "verification": result.verification}


def mismatches(record: dict, new: dict) -> list[str]:
    """The fields on which ``new`` does not reproduce ``record`` (empty: reproduced)."""
    bad = [key for key in ("success", "status") if new[key] != record[key]]
    if abs(new["objective"] - record["objective"]) > max(OBJECTIVE_RTOL * abs(record["objective"]), OBJECTIVE_ATOL):
        bad.append("objective")
    if abs(new["iterations"] - record["iterations"]) > iteration_tolerance(record["iterations"]):
        bad.append("iterations")
    return bad


def side_by_side(path: Path, record: dict, new: dict, bad: list[str]) -> str:
    diff = abs(new["objective"] - record["objective"])
    rel = diff / abs(record["objective"]) if record["objective"] else float("inf")
    rows = [
        ("status", record["status"], new["status"], ""),
        ("success", record["success"], new["success"], ""),
        ("objective", repr(record["objective"]), repr(new["objective"]),
         f"|diff| {diff:.3g}, rel {rel:.3g} (tol rel {OBJECTIVE_RTOL:g}, abs {OBJECTIVE_ATOL:g})"),
        ("iterations", record["iterations"], new["iterations"], f"tol ±{iteration_tolerance(record['iterations'])}"),
        ("casadi", record["casadi"], new["casadi"], ""),
        ("pinocchio", record["pinocchio"], new["pinocchio"], ""),
    ]
    lines = [f"{path.relative_to(ROOT)} not reproduced ({', '.join(bad)}): {record['file']} --set "
             f"{' '.join(record['overrides']) or '(none)'}"
             + (f" + RECORDS_EXTRA_SET {new['extra_overrides']}" if new["extra_overrides"] else ""),
             f"  {'field':<11} {'record @ ' + record['springocp_commit'][:10]:<26} {'now':<26}"]
    for name, old, now, note in rows:
        mark = "  <--" if name in bad else ""
        lines.append(f"  {name:<11} {str(old):<26} {str(now):<26} {note}{mark}".rstrip())
    stem = path.stem.split("__")[0]
    lines.append(f"  Only if the change is meant to move this optimum: python tests/records/make_records.py "
                 f"--only {path.stem} (or --only {stem}), and say why in the commit.")
    return "\n".join(lines)


def test_every_problem_file_has_a_record():
    files = {p.stem for p in (ROOT / "problems").glob("*.yaml")}
    recorded = {json.loads(p.read_text())["file"].removeprefix("problems/").removesuffix(".yaml") for p in RECORDS}
    assert files - recorded == set(), "problem files without a record: add them to VARIANTS in make_records.py"
    assert recorded - files == set(), "records of problem files that no longer exist"


#: records whose verification fails for the reason given; the test asserts that it still fails (a fix shows)
#: (case H's switching record was one until switching.refine_limits: 0.21 of σ between RK4 nodes)
KNOWN_UNVERIFIED: dict[str, str] = {}
#: the records this file re-solves; tests/test_records_odd.py the others (two files: one per pytest-xdist
#: worker under --dist loadfile)
EVEN = RECORDS[0::2]


@pytest.mark.slow
@pytest.mark.parametrize("path", EVEN, ids=[p.stem for p in EVEN])
def test_record_reproduced(path: Path):
    check_record(path)


def check_record(path: Path) -> None:
    """Re-solve one record: the same status and optimum, a passed verification, limits between samples."""
    record = json.loads(path.read_text())
    assert path.stem == f"{Path(record['file']).stem}__{record['variant']}"
    new = resolve(record)
    bad = mismatches(record, new)
    assert not bad, side_by_side(path, record, new, bad)
    verification = new["verification"] or {}
    failed = {k: c for k, c in (verification.get("checks") or {}).items() if not c.get("passed")}
    if path.stem in KNOWN_UNVERIFIED:
        assert not verification.get("passed"), f"{path.stem} now verifies: drop it from KNOWN_UNVERIFIED"
    else:
        assert verification.get("passed"), f"{path.stem}: verification failed: {failed or verification}"
    if new["limits"] is not None:  # every shipped trajectory keeps the robot's limits between samples
        worst = max(new["limits"].values())
        assert worst <= LIMITS_RTOL, f"{path.stem}: limits violated between samples (relative): {new['limits']}"
