"""The capability matrix: every element × transcription × cost cell as a tiny ``kind: system`` problem that
either is accepted (``check`` passes; the slow test solves and verifies it) or is refused with a keyed line.

Issue 19 item 6: "for every element × transcription × cost cell, a tiny problem that either solves and
verifies, or is refused with a keyed line; docs/architecture.md's table is generated from it, so the docs
cannot drift from the code". The table lives in docs/capabilities.md between the markers below and
``tests/test_capability_matrix.py`` fails when it differs from what this module generates. Regenerate:

    python tests/capability_matrix.py            # rewrites the table in docs/capabilities.md

The robot is one revolute joint ``j`` (a chain: 1 kg at 0.2 m, I_zz 0.05 kg m² about its axis, no gravity,
|q̇| ≤ 20 rad/s, |τ| ≤ 5 N m). Each transcription poses its own small task around the element and the cost
term (its scaffolding, :data:`TRANSCRIPTIONS`): collocation and switching times start at rest and add the
joint's final speed to the term (effort and electrical energy alone would have the trivial optimum u = 0);
Hermite time moves the joint rest to rest from 0 to 1 rad in 1 s (it takes one effort or electrical term).
An ``electrical_energy`` cell gives every actuator and stiffness adjuster a DC drive (:data:`DRIVE`).
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "capabilities.md"
BEGIN, END = "<!-- capability-matrix:begin -->", "<!-- capability-matrix:end -->"

ROBOT = {"chain": {"joints": [{
    "name": "j", "type": "revolute", "axis": [0.0, 0.0, 1.0],
    "body": {"mass": 1.0, "com": [0.2, 0.0, 0.0], "inertia": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]},
    "limits": {"velocity": 20.0, "effort": 5.0}}]}, "gravity": [0.0, 0.0, 0.0]}

#: a DC drive with a 10:1 gearbox (values chosen for the matrix, no paper's)
DRIVE = {"motor": {"torque_constant": 0.05, "resistance": 1.0, "no_load_current": 0.05, "rotor_inertia": 1e-5},
         "transmission": {"ratio": 10.0, "eta_forward": 0.9, "eta_backward": 0.85}}

PT2 = {"model": "pt2", "velocity_max": 3.0, "inertia": 0.05, "kp": 20.0, "kd": 1.5}

#: element -> the actuation entry of joint ``j`` (without its drive)
ELEMENTS: dict[str, dict] = {
    "rigid (torque source)": {"actuator": {"model": "torque_source"}},
    "given parallel spring": {"actuator": {"model": "torque_source"}, "parallel": {"type": "given", "stiffness": 2.0,
                                                                                    "rest": 0.0}},
    "designed parallel spring": {"actuator": {"model": "torque_source"},
                                 "parallel": {"type": "hermite", "range": [-0.5, 1.5], "intervals": 3}},
    "series, PT2 motor": {"actuator": PT2, "series": {"model": "linear", "stiffness": 20.0, "deflection_max": 0.5}},
    "series, velocity source": {"actuator": {"model": "velocity_source", "velocity_max": 3.0},
                                "series": {"model": "linear", "stiffness": 20.0, "deflection_max": 0.5}},
    "K(t) as a free control": {"actuator": PT2, "series": {"model": "variable_linear", "stiffness_min": 5.0,
                                                           "stiffness_max": 40.0, "deflection_max": 0.5}},
    "K(t) by a stiffness actuator": {"actuator": PT2, "series": {
        "model": "variable_linear", "stiffness_min": 5.0, "stiffness_max": 40.0, "deflection_max": 0.5,
        "stiffness_actuator": {"rate_max": 100.0, "gain": 10.0}}},
    "QA joint, σ(t) a control": {"actuator": PT2, "series": {"model": "qa"}},
    "designed series characteristic": {"actuator": PT2, "series": {
        "model": "basis", "stiffness": 20.0, "stiffness_min": 5.0, "stiffness_max": 40.0, "deflection_max": 0.5}},
}

#: cost term -> the term as the cell's cost (collocation and switching times add the final speed)
COSTS: dict[str, dict] = {
    "final speed": {"term": "final_joint_speed", "joint": "j"},
    "effort": {"term": "effort", "weight": 0.01},
    "electrical energy": {"term": "electrical_energy", "weight": 0.01},
}

_SPEED = {"term": "final_joint_speed", "joint": "j"}


def _state_space(method: dict):
    def scaffold(entry: dict, cost: dict) -> dict:
        terms = [cost] if cost["term"] == "final_joint_speed" else [_SPEED, cost]
        return {"phases": [{"duration": {"final_time": 1.0}}], "cost": terms, "transcription": method}
    return scaffold


def _hermite(entry: dict, cost: dict) -> dict:
    return {"phases": [{"duration": {"final_time": 1.0}}], "cost": [cost],
            "constraints": {"initial_state": {"q": [0.0], "qd": [0.0]}, "final_state": {"q": [1.0], "qd": [0.0]}},
            "transcription": {"method": "hermite_time", "hermite_time": {"intervals": 12}}}


def _other(method: str):
    def scaffold(entry: dict, cost: dict) -> dict:
        return {"phases": [{"duration": {"final_time": 1.0}}], "cost": [cost], "transcription": {"method": method}}
    return scaffold


#: transcription -> the task it poses around an element and a cost term
TRANSCRIPTIONS = {
    "collocation (Hermite–Simpson)": _state_space(
        {"method": "collocation", "collocation": {"method": "hermite_simpson", "intervals": 60}}),
    "collocation (Radau)": _state_space({"method": "collocation", "collocation": {"method": "radau", "intervals": 30}}),
    "switching times": _state_space({"method": "switching_times", "switching": {
        "motor": {"arcs": 2, "first": "max"}, "steps_per_arc": 40}}),
    "hermite time": _hermite,
    "position": _other("position"),
    "prescribed": _other("prescribed"),
}


def cell_problem(element: str, transcription: str, cost: str) -> dict:
    """The ``kind: system`` mapping of one cell."""
    entry = {"joint": "j", **copy.deepcopy(ELEMENTS[element])}
    term = copy.deepcopy(COSTS[cost])
    if term["term"] == "electrical_energy":
        entry["drive"] = copy.deepcopy(DRIVE)
        adjuster = entry.get("series", {}).get("stiffness_actuator")
        if adjuster is not None:
            adjuster["drive"] = copy.deepcopy(DRIVE)
    data = {"kind": "system", "name": "cell", "robot": copy.deepcopy(ROBOT), "actuation": [entry]}
    data.update(copy.deepcopy(TRANSCRIPTIONS[transcription](entry, term)))
    if "switching" in data["transcription"] and "series" in entry and entry["series"]["model"] in (
            "variable_linear", "qa"):
        data["transcription"]["switching"]["stiffness"] = ["max", "min"]
    return data


def classify(data: dict) -> tuple[bool, str]:
    """(accepted, "" ) or (False, "key: message") from the schema and ``check`` (the model-level checks)."""
    from springocp.problem import ProblemError, validate_problem
    from springocp.workflows import check_problem

    try:
        problem = validate_problem(data, source=str(ROOT / "tests" / "cell.yaml"))
        check_problem(problem, warn=lambda note: None)
    except ProblemError as exc:
        return False, str(exc)
    except Exception as exc:  # noqa: BLE001 - a crash is a finding the test reports, not a refusal
        return False, f"CRASH {type(exc).__name__}: {exc}"
    return True, ""


def matrix() -> dict[tuple[str, str, str], tuple[bool, str]]:
    """Every cell's (accepted, refusal) from the schema and ``check``."""
    return {(e, t, c): classify(cell_problem(e, t, c)) for e in ELEMENTS for t in TRANSCRIPTIONS for c in COSTS}


#: the iteration limit of a cell's solve (a cell that needs more is a finding, not a long test)
MAX_ITER = 300


def solve_cell(data: dict) -> str:
    """"" when the cell solves and its independent verification passes, else what failed: the IPOPT
    status, or the names of the verification checks that did not pass."""
    from springocp import solve_problem
    from springocp.problem import validate_problem

    data = copy.deepcopy(data)
    data.setdefault("solver", {})["max_iter"] = MAX_ITER
    result = solve_problem(validate_problem(data, source=str(ROOT / "tests" / "cell.yaml")))
    if not result.success:
        return f"not solved: {result.status}"
    verification = result.verification or {}
    if verification.get("passed"):
        return ""
    failed = sorted(k for k, v in verification.get("checks", {}).items() if not v.get("passed"))
    return "solved, not verified: " + (", ".join(failed) or verification.get("error", "no checks"))


def solved_matrix(cells: dict[tuple[str, str, str], tuple[bool, str]]) -> dict[tuple[str, str, str], str]:
    """What each accepted cell's solve gives (:func:`solve_cell`)."""
    return {key: solve_cell(cell_problem(*key)) for key, (ok, _) in cells.items() if ok}


def render(cells: dict[tuple[str, str, str], tuple[bool, str]], solved: dict[tuple[str, str, str], str]) -> str:
    """The markdown table: one row per element, one column per transcription; in each cell the cost terms,
    ✓ (solves and verifies), ⚠ (accepted, but the solve or its verification fails: footnote) or ✗ (refused
    with the keyed line of the footnote)."""
    lines = ["| element | " + " | ".join(TRANSCRIPTIONS) + " |",
             "|---|" + "---|" * len(TRANSCRIPTIONS)]
    notes: dict[str, int] = {}
    for e in ELEMENTS:
        row = []
        for t in TRANSCRIPTIONS:
            parts = []
            for c in COSTS:
                ok, reason = cells[(e, t, c)]
                outcome = solved.get((e, t, c), "") if ok else reason
                if ok and not outcome:
                    parts.append(f"{c} ✓")
                else:
                    n = notes.setdefault(outcome, len(notes) + 1)
                    parts.append(f"{c} {'⚠' if ok else '✗'}[{n}]")
            row.append("<br>".join(parts))
        lines.append(f"| {e} | " + " | ".join(row) + " |")
    lines.append("")
    lines += [f"{n}. {reason.replace('|', '/')}" for reason, n in notes.items()]
    return "\n".join(lines)


def documented_outcomes(text: str) -> dict[tuple[str, str, str], str]:
    """The table of docs/capabilities.md read back: per cell "✓", or "⚠ <footnote>", or "✗ <footnote>"."""
    table = document_table(text).splitlines()
    notes = {}
    for line in table:
        head, _, rest = line.partition(". ")
        if head.isdigit():
            notes[int(head)] = rest
    out = {}
    for line in table[2:]:
        if not line.startswith("| "):
            continue
        fields = [f.strip() for f in line.strip("|").split("|")]
        for t, field in zip(TRANSCRIPTIONS, fields[1:]):
            for part, c in zip(field.split("<br>"), COSTS):
                mark = part[len(c):].strip()
                out[(fields[0], t, c)] = "✓" if mark == "✓" else f"{mark[0]} {notes[int(mark[2:-1])]}"
    return out


def document_table(text: str) -> str:
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[start:end].strip("\n")


def write(table: str) -> None:
    text = DOC.read_text()
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    DOC.write_text(text[:start] + "\n" + table + "\n" + text[end:])


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    cells = matrix()
    write(render(cells, solved_matrix(cells)))
    print(f"wrote {DOC.relative_to(ROOT)}")
