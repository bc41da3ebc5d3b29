"""The plugless arm (van der Spaa et al. 2019, section IV, Table II): position-domain NLP checks.

The energy measures are checked against a separate integration written here: the solution's node
speeds and interval spring forces define the motion (constant acceleration per interval, so
|ẏ| is linear in time there); the forces, motor torque, current and power are computed from Table I
by hand and integrated in time by Simpson's rule — no ledger, drive or transcription code is used.
"""

import numpy as np
import pytest

from springocp.problem import load_problem
from springocp.reproduce.vanderspaa_2019 import PAPER_TABLE2
from springocp.workflows import spindle_cycle as sc

FILE = "problems/vanderspaa_2019_plugless.yaml"
PAPER = PAPER_TABLE2

# Table I (SI, slider-side friction): masses, reflected inertia (306 + 519) kg mm² · 157² = 20.335425 kg
N, ETA, ETA_B, KT, R, I0, MU_C, MU_V, P_OH, G = 157.0, 0.89, 0.87, 71.1e-3, 0.343, 0.538, 0.2, 0.05, 4.0, 9.81
J_REFL = 20.335425
#: (speed array, mass, direction): down carries the 1 kg package, up returns empty
PHASES = (("speed_down", 1.85, -1.0), ("speed_up", 0.85, 1.0))


def independent_energy(arrays, motor_off=0.1, panels=4) -> dict:
    """Table II measures of a position-grid solution, integrated in time on its own motion.

    Friction is taken at the true ẏ(t) (the transcription takes it at the interval's mean speed), so
    where the solution coasts (F_m = 0 on average) F_m(t) wobbles by μ_v Δẏ: ``motor_off`` [N] is the
    tolerance below which the motor counts as off (as the RK4 re-evaluation's 0.1 N)."""
    y = np.asarray(arrays["positions"])
    spring = np.asarray(arrays["spring_force"])
    out = dict.fromkeys(("motor", "joule", "time", "friction", "transmission"), 0.0)
    tau = np.linspace(0.0, 1.0, panels + 1)
    simpson = np.ones(panels + 1)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson /= 3 * panels
    for key, m, d in PHASES:
        s = np.asarray(arrays[key])
        for k in range(y.size - 1):
            dy = y[k + 1] - y[k]
            s_in, s_out = (s[k + 1], s[k]) if d < 0 else (s[k], s[k + 1])  # entry / exit speed of the interval
            acc = (s[k + 1] ** 2 - s[k] ** 2) / (2 * dy)  # ÿ: d(ẏ²/2)/dy
            dt = 2 * dy / (s_in + s_out)
            v = d * (s_in + (s_out - s_in) * tau)  # ẏ(t), linear in time
            friction = MU_C * d + MU_V * v
            f_motor = (m + J_REFL) * acc + m * G + friction - spring[k]
            motoring = f_motor * d > 0  # eq. (6): motor force along the motion
            c = np.where(motoring, ETA, 1 / ETA_B)
            torque = f_motor / (c * N)
            current = np.where(np.abs(f_motor) <= motor_off, 0.0, I0 * np.sign(f_motor)) + torque / KT
            w = simpson * dt
            out["motor"] += w @ (N * torque * v)
            out["joule"] += w @ (R * current**2)
            out["time"] += dt
            out["friction"] += w @ (friction * v)
            out["transmission"] += w @ ((N * torque - f_motor) * v)
    return {"net_energy": out["motor"] + out["joule"] + P_OH * out["time"], "cycle_time": out["time"],
            "mechanical_loss": out["motor"] + 1.0 * G, "i2r_loss": out["joule"],
            "recovered_energy": -(out["motor"] + out["joule"]),
            "friction_plus_transmission": out["friction"] + out["transmission"]}


def assert_matches_independent(res, rel: float, joules: float = 1e-9) -> None:
    """The solution's measures against :func:`independent_energy` (``rel``, or ``joules`` absolute)."""
    mine = independent_energy(res.arrays)
    m = res.metrics
    for key in ("net_energy", "cycle_time", "mechanical_loss", "i2r_loss", "recovered_energy"):
        assert m[key] == pytest.approx(mine[key], rel=rel, abs=joules), key
    # work-energy balance: the mechanical loss is what friction and the efficiency dissipate
    assert m["mechanical_loss"] == pytest.approx(mine["friction_plus_transmission"], rel=rel, abs=joules)


def _run(*sets, intervals=30, starts=2):
    problem = load_problem(FILE, [f"grid.intervals={intervals}", f"multistart.starts={starts}",
                                  "multistart.workers=1", *sets])
    return problem, sc.run(problem)


@pytest.fixture(scope="module")
def fixed_rows():
    return {spring: _run(f"spring={spring}")[1] for spring in ("linear", "none")}


#: two-sided bands around the paper's Table II (our 30-interval values: docs/vanderspaa_2019.md)
BANDS = {"net_energy": ("rel", 0.15), "cycle_time": ("rel", 0.06), "mechanical_loss": ("rel", 0.10),
         "i2r_loss": ("rel", 0.20), "recovered_energy": ("abs", 1.5)}


@pytest.mark.parametrize("spring", ["linear", "none"])
def test_fixed_spring_rows_match_an_independent_integration_and_the_paper(fixed_rows, spring):
    res = fixed_rows[spring]
    assert res.success
    assert_matches_independent(res, rel=1e-4)
    for key, (kind, tol) in BANDS.items():
        paper = PAPER[spring][key]
        approx = pytest.approx(paper, rel=tol) if kind == "rel" else pytest.approx(paper, abs=tol)
        assert res.metrics[key] == approx, key


@pytest.mark.parametrize("spring", ["linear", "none"])
def test_rk4_reevaluation_agrees_within_one_percent(fixed_rows, spring):
    m = fixed_rows[spring].metrics
    for key in ("net_energy", "cycle_time", "mechanical_loss", "i2r_loss"):
        assert m["rk4"][key] == pytest.approx(m[key], rel=0.01), key


def test_joint_and_reduced_reach_the_same_net_energy():
    """Model as printed (a): both formulations to 1e-3 J, below the paper's −0.06 J."""
    _, joint = _run(intervals=20)
    _, reduced = _run("formulation=reduced", intervals=20, starts=3)
    assert joint.metrics["net_energy"] == pytest.approx(reduced.metrics["net_energy"], abs=1e-3)
    assert joint.metrics["net_energy"] <= PAPER["optimal"]["net_energy"]
    assert joint.metrics["rk4"]["net_energy"] == pytest.approx(joint.metrics["net_energy"], rel=0.01)
    # impulsive end intervals (ẏ 0 → 15 m/s in one interval): the viscous force varies most there
    assert_matches_independent(joint, rel=1e-3, joules=2.5e-3)
    assert_matches_independent(reduced, rel=1e-3, joules=2.5e-3)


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
        assert_matches_independent(res, rel=1e-3, joules=2.5e-3)
    assert net["optimal"] < net["linear"] < net["none"]


def test_linear_spring_balances_the_end_positions():
    from springocp.transcription.position import PositionGrid, linear_spring_force

    problem = load_problem(FILE)
    drive = sc.make_drive(problem)
    grid = PositionGrid(0.0, 1.0, 10)
    np.testing.assert_allclose(linear_spring_force(drive, grid, [0.0, 1.0]), [1.85 * 9.81, 0.85 * 9.81])
