"""The plugless arm (van der Spaa et al. 2019, section IV, Table II): position-domain NLP checks."""

import numpy as np
import pytest

from springocp.problem import load_problem
from springocp.workflows import spindle_cycle as sc

FILE = "problems/vanderspaa_2019_plugless.yaml"
PAPER = sc.PAPER_TABLE2


def _run(*sets, intervals=30, starts=2):
    problem = load_problem(FILE, [f"grid.intervals={intervals}", f"multistart.starts={starts}",
                                  "multistart.workers=1", *sets])
    return problem, sc.run(problem)


def _ledger_identities(m):
    assert m["net_energy"] == pytest.approx(-m["recovered_energy"] + m["overhead_energy"], abs=1e-9)
    assert m["recovered_energy"] == pytest.approx(9.81 - m["mechanical_loss"] - m["i2r_loss"], abs=1e-9)
    assert m["overhead_energy"] == pytest.approx(4.0 * m["cycle_time"], abs=1e-9)


@pytest.fixture(scope="module")
def fixed_rows():
    return {spring: _run(f"spring={spring}")[1] for spring in ("linear", "none")}


@pytest.mark.parametrize("spring", ["linear", "none"])
def test_fixed_spring_rows_beat_the_paper_and_the_ledger_adds_up(fixed_rows, spring):
    res = fixed_rows[spring]
    m = res.metrics
    assert res.success
    assert m["net_energy"] <= PAPER[spring]["net_energy"]
    _ledger_identities(m)
    # supplied potential energy = recovered + mechanical + I²R, and the mechanical loss is physical:
    # transmission (eq. 6) + Coulomb + viscous friction, on the transcription's own quadrature
    assert m["mechanical_loss"] == pytest.approx(m["transmission_loss"] + m["friction_loss"], abs=1e-9)
    assert 3.0 < m["cycle_time"] < 5.0  # paper: 4.17 s / 4.00 s


@pytest.mark.parametrize("spring", ["linear", "none"])
def test_rk4_reevaluation_agrees_within_one_percent(fixed_rows, spring):
    m = fixed_rows[spring].metrics
    for key in ("net_energy", "cycle_time", "mechanical_loss", "i2r_loss"):
        assert m["rk4"][key] == pytest.approx(m[key], rel=0.01), key
    _ledger_identities(m["rk4"])


def test_joint_and_reduced_reach_the_same_net_energy():
    """Model as printed (a): both formulations to 1e-3 J, below the paper's −0.06 J."""
    _, joint = _run(intervals=20)
    _, reduced = _run("formulation=reduced", intervals=20, starts=3)
    assert joint.metrics["net_energy"] == pytest.approx(reduced.metrics["net_energy"], abs=1e-3)
    assert joint.metrics["net_energy"] <= PAPER["optimal"]["net_energy"]
    assert joint.metrics["rk4"]["net_energy"] == pytest.approx(joint.metrics["net_energy"], rel=0.01)
    _ledger_identities(joint.metrics)
    assert joint.metrics["mechanical_loss"] == pytest.approx(
        joint.metrics["transmission_loss"] + joint.metrics["friction_loss"], abs=1e-9)


def test_limits_order_optimal_linear_none():
    """Option (c): with voltage, speed, spring-force and acceleration limits, optimal < linear < none."""
    net = {}
    for spring in ("optimal", "linear", "none"):
        _, res = _run("limits.enabled=true", f"spring={spring}", intervals=20)
        assert res.success
        m = res.metrics
        net[spring] = m["net_energy"]
        assert m["peak_speed"] <= 1.5 + 1e-6
        assert m["peak_spring_force"] <= 100 + 1e-6
        assert m["rk4"]["net_energy"] == pytest.approx(m["net_energy"], rel=0.01)
    assert net["optimal"] < net["linear"] < net["none"]


def test_linear_spring_balances_the_end_positions():
    from springocp.transcription.position import PositionGrid, linear_spring_force

    problem = load_problem(FILE)
    drive = sc.make_drive(problem)
    grid = PositionGrid(0.0, 1.0, 10)
    np.testing.assert_allclose(linear_spring_force(drive, grid, [0.0, 1.0]), [1.85 * 9.81, 0.85 * 9.81])
