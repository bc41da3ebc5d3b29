"""The capability matrix (tests/capability_matrix.py, docs/capabilities.md): every element × transcription ×
cost cell is accepted or refused with a keyed line — never a traceback — and the documented table is the
one the code produces: the refusals (fast), and which accepted cells solve and verify (slow)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import capability_matrix as cm  # noqa: E402


@pytest.fixture(scope="module")
def cells():
    return cm.matrix()


@pytest.fixture(scope="module")
def documented():
    return cm.documented_outcomes(cm.DOC.read_text())


def test_no_cell_crashes_and_every_refusal_is_keyed(cells):
    """A refusal names the offending key (``key.path: message``, one line); a crash is a bug."""
    crashes = {k: r for k, (ok, r) in cells.items() if r.startswith("CRASH")}
    assert not crashes, crashes
    for key, (ok, reason) in cells.items():
        if not ok:
            path = reason.split(": ", 1)[0]
            assert path and " " not in path and "\n" not in reason, (key, reason)


def test_the_documented_refusals_are_the_code_s(cells, documented):
    """Each cell the code refuses is documented ✗ with that refusal, and each accepted cell as ✓ or ⚠
    (regenerate with ``python tests/capability_matrix.py``)."""
    assert set(documented) == set(cells)
    for key, (ok, reason) in cells.items():
        if ok:
            assert documented[key][0] in "✓⚠", (key, documented[key])
        else:
            assert documented[key] == f"✗ {reason}", key


def test_the_matrix_sees_a_refusal_and_an_acceptance():
    """The classifier is not vacuous: a cell known to be refused is, with its key; a known one passes."""
    ok, reason = cm.classify(cm.cell_problem("series, PT2 motor", "hermite time", "effort"))
    assert not ok and reason.startswith("actuation[0].series:")
    assert cm.classify(cm.cell_problem("series, PT2 motor", "collocation (Hermite–Simpson)", "effort")) == (True, "")


@pytest.mark.slow
def test_the_documented_outcomes_of_accepted_cells_are_the_solves(cells, documented):
    """Each accepted cell is solved (IPOPT, at most ``MAX_ITER`` iterations) and verified independently
    (re-simulation, energy ledger): ✓ cells verify, ⚠ cells fail as their footnote says — a ✓ is a claim
    about results, and a ⚠ that starts to verify must be promoted in the docs."""
    solved = cm.solved_matrix(cells)
    wrong = {}
    for key, outcome in solved.items():
        expected = documented[key]
        if (outcome == "" and expected != "✓") or (outcome and expected != f"⚠ {outcome}"):
            wrong[key] = (expected, outcome or "✓")
    assert not wrong, "\n".join(f"{k}: documented {e!r}, now {o!r}" for k, (e, o) in wrong.items())
