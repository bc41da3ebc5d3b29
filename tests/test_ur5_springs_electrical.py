"""problems/ur5_springs_electrical.yaml: Hermite parallel springs on a UR5 with DC drives (one schema,
transcription hermite_time), on a coarse grid (15 intervals of 0.2 s, the stops on nodes).

Independent references: the electrical energy re-integrated here from the sampled torques and
velocities with the drive equations written out (exact switches, no smoothing, trapezoid rule); the
joint and reduced formulations of the effort problem; the fact that no periodic motion can draw
negative net energy from passive elements.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from springocp import load_problem, solve_problem

FILE = Path(__file__).resolve().parents[1] / "problems" / "ur5_springs_electrical.yaml"
COARSE = ["transcription.hermite_time.intervals=15"]
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint"]


@pytest.fixture(scope="module")
def electrical():
    return solve_problem(load_problem(FILE, COARSE + ["transcription.hermite_time.samples_per_interval=60"]))


def _drives() -> list[dict]:
    data = yaml.safe_load(FILE.read_text())
    by_joint = {a["joint"]: a["drive"] for a in data["actuation"]}
    return [by_joint[j] for j in JOINTS]


def _power(tau, qd, drive) -> np.ndarray:
    """U·I of a DC motor behind a gearbox, written out: T_m = τ/(η n) motoring, τη'/n generating, and
    at rest (τ q̇ = 0, holding) the mean (1/η + η')/2 the model states; I = T_m/k_t + I₀ sign(q̇) (0 at rest);
    U = R I + k_t n q̇."""
    m, g = drive["motor"], drive["transmission"]
    n, kt = g["ratio"], m["torque_constant"]
    p = tau * qd
    inverse_c = np.where(p > 1e-9, 1 / g["eta_forward"], np.where(p < -1e-9, g["eta_backward"],
                                                                 (1 / g["eta_forward"] + g["eta_backward"]) / 2))
    tm = tau * inverse_c / n
    moving = np.where(np.abs(qd) > 1e-9, np.sign(qd), 0.0)  # at rest the rotor's friction current is 0
    current = tm / kt + m.get("no_load_current", 0.0) * moving
    return (m["resistance"] * current + kt * n * qd) * current


def test_electrical_energy_reintegrated_independently(electrical):
    assert electrical.success, electrical.status
    a = electrical.arrays
    t, u, qd = a["t"], a["u"], a["qd"]
    assert u.shape[1] == 6
    energy = sum(np.trapezoid(_power(u[:, i], qd[:, i], d), t) for i, d in enumerate(_drives()))
    m = electrical.metrics
    # the exact-switch re-evaluation: trapezoid on 60 samples per interval vs a 16-point Gauss rule
    assert m["electrical_energy_exact"] == pytest.approx(energy, rel=2e-3)
    # what the NLP minimized: smoothed switches (1 W, 0.02 rad/s) change it by a few per cent
    assert m["electrical_energy"] == pytest.approx(energy, rel=5e-2)
    assert electrical.objective == pytest.approx(m["electrical_energy"], rel=1e-3)  # + curvature, ridge
    assert energy > 0  # a periodic motion cannot draw energy out of gravity and passive springs


def test_springs_lower_the_electrical_energy(electrical):
    """The same cycle without the two springs needs more energy; the reported split says how much."""
    bare = solve_problem(load_problem(FILE, COARSE + ["actuation[1].parallel=null", "actuation[2].parallel=null"]))
    assert bare.success
    assert bare.metrics["electrical_energy"] > 1.05 * electrical.metrics["electrical_energy"]


def test_effort_problem_joint_and_reduced_agree():
    effort = ["cost=[{term: effort}]"]
    joint = solve_problem(load_problem(FILE, COARSE + effort))
    reduced = solve_problem(load_problem(FILE, COARSE + effort + ["formulation=reduced"]))
    assert joint.success and reduced.success
    assert reduced.objective == pytest.approx(joint.objective, rel=1e-6)
    for name in ("shoulder_lift_joint", "elbow_joint"):
        np.testing.assert_allclose(reduced.details["springs"][name]["parameters"],
                                   joint.details["springs"][name]["parameters"], rtol=1e-4, atol=1e-4)


def test_electrical_cost_refuses_the_reduced_formulation():
    from springocp.problem import ProblemError

    with pytest.raises(ProblemError, match="^formulation: reduced needs a cost quadratic"):
        load_problem(FILE, ["formulation=reduced"])
