"""The composed model on a two-link series-elastic arm (problems/two_link_sea_throw.yaml).

Independent references: Haddadin et al. 2011's case-A closed form q̇(t_f) = 2kθ̇_max (eq. 10) with the
link inertia computed here by hand from the URDF's numbers; the one-joint ``elastic_joint`` preset with
that hand-computed inertia; the rigid arm's speed bound written out for a stretched planar arm; and the
switching-time transcription against collocation.
"""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from springocp import load_problem, solve_problem
from springocp.cli import main
from springocp.problem import validate_problem
from springocp.workflows import system as sw

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "two_link_sea_throw.yaml"
CASE_A = ROOT / "problems" / "haddadin_2011_case_a.yaml"
RECORD = ROOT / "tests" / "records" / "two_link_sea_throw__collocation.json"
# the URDF's rods: upper arm l1 = 0.5 m, m1 = 2 kg, com 0.25; forearm l2 = 0.4 m, m2 = 1 kg, com 0.2
L1, L2, M1, M2 = 0.5, 0.4, 2.0, 1.0
# shoulder inertia with the elbow stretched: both rods about their centres plus parallel-axis terms
M11 = M1 * L1**2 / 12 + M1 * (L1 / 2) ** 2 + M2 * L2**2 / 12 + M2 * (L1 + L2 / 2) ** 2


def _data() -> dict:
    return yaml.safe_load(FILE.read_text())


def _solve(data: dict):
    problem = validate_problem(data, source=FILE)
    system = sw.build_system(problem)
    return problem, system, sw.solve(problem, system)


def _locked(actuator: dict, series: dict, duration: dict, intervals: int = 200) -> dict:
    data = _data()
    data["locked"] = {"elbow": 0.0}
    data["actuation"] = [{"joint": "shoulder", "actuator": actuator, "series": series}]
    data["phases"] = [{"duration": duration}]
    data["transcription"]["collocation"]["intervals"] = intervals
    return data


def test_hand_computed_inertia_matches_pinocchio():
    data = _locked({"model": "velocity_source", "velocity_max": 3.0}, {"model": "linear", "stiffness": 100.0},
                   {"half_periods": 2})
    system = sw.build_system(validate_problem(data, source=FILE))
    assert system.nq == 1 and system.joint_names == ["shoulder"]
    assert system.joint_inertia() == pytest.approx(M11, rel=1e-5)  # the URDF rounds I to 6 digits


def test_locked_elbow_velocity_source_is_case_a():
    """Velocity source, linear spring, t_f = 2π/ω: q̇(t_f) = 2kθ̇_max = 12 rad/s, hand speed (l1 + l2)·12."""
    data = _locked({"model": "velocity_source", "velocity_max": 3.0}, {"model": "linear", "stiffness": 100.0},
                   {"half_periods": 2})
    _, _, solved = _solve(data)
    assert solved.solution.success
    assert solved.trajectory.t[-1] == pytest.approx(2 * np.pi / np.sqrt(100.0 / M11), rel=1e-5)
    hand = -solved.solution.objective
    assert hand == pytest.approx((L1 + L2) * 2 * 2 * 3.0, rel=1e-3)


def test_locked_elbow_pt2_equals_elastic_joint_preset():
    """PT2 with a deflection limit over a fixed 0.6 s: the arm with its elbow locked is the one-joint
    preset of inertia M11 (hand-computed), so hand speed = (l1 + l2) · q̇(t_f) of the preset, to 1e-3."""
    motor = {"model": "pt2", "velocity_max": 3.0, "inertia": 0.1, "kp": 40.0, "kd": 2.8}
    series = {"model": "linear", "stiffness": 100.0, "deflection_max": 0.3}
    _, _, solved = _solve(_locked(motor, series, {"final_time": 0.6}))
    preset = load_problem(CASE_A, [f"link.inertia={M11}", "motor.model=pt2", "motor.velocity_max=3.0",
                                   "motor.inertia=0.1", "motor.kp=40.0", "motor.kd=2.8", "joint.deflection_max=0.3",
                                   "horizon.half_periods=null", "horizon.final_time=0.6",
                                   "collocation.intervals=200", "collocation.initial_guess=resonant"])
    one_joint = solve_problem(preset)
    assert solved.solution.success and one_joint.success
    assert -solved.solution.objective == pytest.approx((L1 + L2) * one_joint.metrics["link_velocity_final"],
                                                       rel=1e-3)


def test_every_transcription_reaches_the_same_throw():
    """The same problem under every transcription that supports it (as dymos runs an example under each):
    without deflection limits the optimum is bang-bang in both commands, so Hermite–Simpson and Radau
    collocation and the switching-time NLP on the arcs read off the collocation solution agree."""
    data = _data()
    for a in data["actuation"]:
        a["series"].pop("deflection_max")
    data["phases"][0]["duration"] = {"final_time": 0.5}
    data["transcription"]["collocation"]["intervals"] = 200
    _, system, col = _solve(data)
    block = sw.switching_structure(system, col.trajectory)
    assert len(block["motor"]) >= 3
    data2 = copy.deepcopy(data)
    data2["transcription"].update(method="switching_times", switching=dict(block, steps_per_arc=20))
    _, _, st = _solve(data2)
    radau = copy.deepcopy(data)
    radau["transcription"]["collocation"].update(method="radau", intervals=100, degree=3)
    _, _, rd = _solve(radau)
    assert col.solution.success and st.solution.success and rd.solution.success
    assert st.solution.objective == pytest.approx(col.solution.objective, rel=1e-3)
    assert rd.solution.objective == pytest.approx(col.solution.objective, rel=1e-3)


def test_shipped_throw_beats_rigid_arm_and_verifies(tmp_path):
    """The shipped file from the CLI: the elastic throw beats the rigid-joint bound, and that bound is
    the stretched arm with both joints at 3 rad/s, ((l1 + l2) + l2)·3 = 3.9 m/s. Its refinement
    (collocation.refine_limits) against the independent verification: the adaptive re-simulation of the
    optimized controls (springocp.analysis.verification, DOP853) finds the deflection limits kept to < 1e-3
    of the limit between nodes and the hand speed from Pinocchio's frame velocity at the simulated end
    state; controls perturbed by 3 % fail it; without refinement the limits are exceeded by more than 1e-3
    (measured 2e-3)."""
    from springocp.report import Result
    from springocp.workflows import verify

    assert main(["solve", str(FILE), "--out", str(tmp_path), "--no-figures"]) == 0
    result = json.loads((tmp_path / "result.json").read_text())
    m = result["metrics"]
    assert result["success"] and result["kind"] == "system"
    assert m["rigid_hand_speed_bound"] == pytest.approx((L1 + 2 * L2) * 3.0, rel=1e-9)
    assert m["hand_speed_final"] == pytest.approx(-result["objective"], rel=1e-9)
    assert m["hand_speed_final"] > 2.0 * m["rigid_hand_speed_bound"]
    assert max(m["deflection_max_reached_shoulder"], m["deflection_max_reached_elbow"]) <= 0.3 * (1 + 1e-6)

    v = result["verification"]
    assert m["limit_refinement"]["converged"] and v["passed"], v["failed"]
    for joint in ("shoulder", "elbow"):
        assert v["checks"][f"path_deflection_limit_{joint}"]["value"] < 1e-3
    assert -v["info"]["objective_simulated"] == pytest.approx(m["hand_speed_final"], rel=1e-4)
    saved = Result.read(tmp_path)
    perturbed = dict(saved.arrays, controls=np.asarray(saved.arrays["controls"]) * 0.97)
    saved.arrays = perturbed
    assert not verify(load_problem(FILE), saved)["passed"]
    plain = solve_problem(load_problem(FILE, ["transcription.collocation.refine_limits=false"]))
    checks = plain.verification["checks"]
    assert max(checks[f"path_deflection_limit_{j}"]["value"] for j in ("shoulder", "elbow")) > 1e-3


def test_throw_with_an_energy_price_reintegrated_independently():
    """DC drives behind the PT2 motors and an energy price in the cost: the running cost the collocation
    integrated equals ∫ΣU·I dt recomputed here from the motor torque and speed outputs with the drive
    equations written out (exact switches, trapezoid rule); the price lowers the energy and the speed."""
    drive = {"motor": {"torque_constant": 0.1, "resistance": 0.5, "no_load_current": 0.2},
             "transmission": {"ratio": 50.0, "eta_forward": 0.9, "eta_backward": 0.85}}
    data = _data()
    for a in data["actuation"]:
        a["drive"] = drive
    data["cost"] = [{"term": "final_frame_speed", "frame": "hand"}, {"term": "electrical_energy", "weight": 0.05}]
    problem, system, solved = _solve(data)
    assert solved.solution.success
    traj = solved.trajectory
    n, kt, R, i0 = 50.0, 0.1, 0.5, 0.2

    def power(x, u):
        """U·I of both drives from the motor torque and speed outputs of the model."""
        y = np.asarray(system.outputs.map(x.shape[1])(x, u))
        total = 0.0
        for joint in ("shoulder", "elbow"):
            tau, w = system.output(y, "motor_torque", joint), system.output(y, "motor_velocity", joint)
            inverse_c = np.where(tau * w > 0, 1 / 0.9, 0.85)
            current = tau * inverse_c / (n * kt) + i0 * np.sign(w)
            total = total + (R * current + kt * n * w) * current
        return total

    # each interval holds its control: trapezoid of P(x_k, u_k) and P(x_{k+1}, u_k), refined by interpolating
    # the state linearly inside the interval (the integrand jumps where the controls switch, at the nodes)
    energy = 0.0
    u = traj.u[:, :-1]
    for s0, s1 in zip(np.linspace(0, 1, 9)[:-1], np.linspace(0, 1, 9)[1:]):
        xa = traj.x[:, :-1] + s0 * np.diff(traj.x, axis=1)
        xb = traj.x[:, :-1] + s1 * np.diff(traj.x, axis=1)
        energy += np.sum((power(xa, u) + power(xb, u)) / 2 * np.diff(traj.t) * (s1 - s0))
    running = solved.metrics["objective_terms"]["running"]
    # measured 0.6 %: the NLP's switches are smoothed (1 W, 0.02 rad/s), these are exact
    assert running == pytest.approx(0.05 * energy, rel=1e-2)
    assert energy > 0
    free = json.loads(RECORD.read_text())["objective"]  # the shipped throw (re-solved by tests/test_records.py)
    assert -free > sw.system_metrics(problem, system, solved)["hand_speed_final"]


def test_inverse_actuation_inverts_the_ode_and_matches_pinocchio():
    """τ from the System's inverse actuation equals pinocchio.rnea on the URDF, and a state whose motors
    lead the links by φ = τ/K makes the ODE return the q̈ we started from."""
    import pinocchio as pin

    problem = validate_problem(_data(), source=FILE)
    system = sw.build_system(problem)
    rng = np.random.default_rng(3)
    model = pin.buildModelFromUrdf(str(FILE.parent / "robots" / "two_link_planar.urdf"))
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    for _ in range(5):
        q, v, a = rng.normal(size=(3, 2))
        tau, phi, theta = (np.asarray(o).ravel() for o in system.inverse_actuation(q, v, a))
        np.testing.assert_allclose(tau, pin.rnea(model, data, q, v, a), atol=1e-10)
        np.testing.assert_allclose(phi, tau / np.array([100.0, 10.0]), rtol=1e-12)
        x = np.zeros(system.nx)
        for k, joint in enumerate(("shoulder", "elbow")):
            x[system.index(f"{joint}.theta")] = theta[k]
            x[system.index(f"{joint}.q")], x[system.index(f"{joint}.q_dot")] = q[k], v[k]
        xdot = np.asarray(system.ode(x, np.zeros(system.nu))).ravel()
        np.testing.assert_allclose([xdot[system.index(f"{j}.q_dot")] for j in ("shoulder", "elbow")], a,
                                   atol=1e-9)


def test_payload_at_the_hand_adds_its_inertia():
    """A 0.5 kg point payload at the hand (phases[0].payload) adds m (l1 + l2)² to the stretched arm's
    shoulder inertia (hand-computed; Pinocchio's mass matrix through the System)."""
    data = _locked({"model": "velocity_source", "velocity_max": 3.0}, {"model": "linear", "stiffness": 100.0},
                   {"half_periods": 2})
    data["phases"][0]["payload"] = {"mass": 0.5, "frame": "hand"}
    system = sw.build_system(validate_problem(data, source=FILE))
    assert system.joint_inertia() == pytest.approx(M11 + 0.5 * (L1 + L2) ** 2, rel=1e-5)


