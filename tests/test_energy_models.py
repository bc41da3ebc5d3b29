"""Energy that adds up (issue 23): the motor feels its spring, stiffness changes have a price.

Independent references: the solved controls re-integrated here with our own equations (DOP853 on each
interval with its control held): the motor B θ̈ + τ_J = τ_m with the PD law written out (Haddadin et al.
2011, Table 2 case D row 1, eq. 37), the links by ``pinocchio.aba``, the spring ½Kφ², the drive's U·I
from the DC-motor equations written out; the work the model's motor torque output does equals the
change of rotor + link kinetic + potential + elastic energy, and the drive's electrical energy is at
least the work the springs do on the links.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from scipy.integrate import solve_ivp

from springocp import load_problem
from springocp.problem import ProblemError, validate_problem
from springocp.workflows import system as sw

ROOT = Path(__file__).resolve().parents[1]
THROW = ROOT / "problems" / "two_link_sea_throw.yaml"
CASE_F = ROOT / "problems" / "haddadin_2011_case_f.yaml"
B, KP, KD = 0.1, 40.0, 2.8
STIFFNESS = {"shoulder": 100.0, "elbow": 10.0}
N_GEAR, KT, R, I0, ETA, ETA_B = 50.0, 0.1, 0.5, 0.2, 0.9, 0.85
DRIVE = {"motor": {"torque_constant": KT, "resistance": R, "no_load_current": I0},
         "transmission": {"ratio": N_GEAR, "eta_forward": ETA, "eta_backward": ETA_B}}


def _throw(feedback: bool, weight: float = 0.05, intervals: int = 40) -> dict:
    data = yaml.safe_load(THROW.read_text())
    for a in data["actuation"]:
        a["drive"] = DRIVE
        a["actuator"]["torque_feedback"] = feedback
    data["phases"][0]["duration"] = {"final_time": 0.6}
    data["cost"] = [{"term": "final_frame_speed", "frame": "hand"}, {"term": "electrical_energy", "weight": weight}]
    data["transcription"]["collocation"].update(intervals=intervals, refine_limits=False)
    return data


def _solve(data: dict, source=THROW):
    problem = validate_problem(data, source=source)
    system = sw.build_system(problem)
    solved = sw.solve(problem, system)
    assert solved.solution.success, solved.solution.status
    return problem, system, solved


def _electrical_power(tau_m, omega):
    """U·I of one drive with the exact switches (van der Spaa et al. 2019 eqs. 6-7, written out here)."""
    inverse_c = 1 / ETA if tau_m * omega > 0 else ETA_B
    current = tau_m * inverse_c / (N_GEAR * KT) + I0 * np.sign(omega)
    return (R * current + KT * N_GEAR * omega) * current


def _reintegrate_throw(system, traj, feedback: bool):
    """Our own equations of the two-link SEA arm from the solved controls; returns the energy terms."""
    model = system.robot.model
    data = model.createData()
    joints = ["shoulder", "elbow"]
    iq = [system.index(f"{j}.q") for j in joints]
    iv = [system.index(f"{j}.q_dot") for j in joints]
    ia = [[system.index(f"{j}.{s}") for s in ("theta_d", "theta", "theta_dot")] for j in joints]
    iu = [system.control_names.index(f"{j}.u") for j in joints]
    order = [system.joint_index(j) for j in joints]
    nx = system.nx
    rows = {j: k * len(system.output_names) for k, j in enumerate(joints)}
    tau_row = system.output_names.index("motor_torque")

    def rhs(t, z, u):
        x = z[:nx]
        dx = np.zeros(nx)
        tau_link = np.zeros(system.nq)
        tau_ms, thetads = [], []
        for k, j in enumerate(joints):
            thd, th, thdot = x[ia[k]]
            tau_j = STIFFNESS[j] * (th - x[iq[k]])
            pd = KD * (u[iu[k]] - thdot) + KP * (thd - th)
            tau_m = pd if feedback else pd + tau_j  # the controller; the motor feels τ_J either way
            dx[ia[k]] = [u[iu[k]], thdot, (tau_m - tau_j) / B]
            tau_link[order[k]] = tau_j
            tau_ms.append(tau_m)
            thetads.append(thdot)
        q, v = x[iq], x[iv]
        qn, vn = np.zeros(system.nq), np.zeros(system.nq)
        qn[order], vn[order], = q, v
        a = pin.aba(model, data, qn, vn, tau_link)
        dx[iq], dx[iv] = v, a[order]
        y = np.asarray(system.outputs(x, u)).ravel()  # the model's motor torque output, at our state
        model_tau = [y[rows[j] + tau_row] for j in joints]
        work_model = sum(tm * w for tm, w in zip(model_tau, thetads))
        work_link = sum(tau_link[order[k]] * v[k] for k in range(2))
        electrical = sum(_electrical_power(tm, w) for tm, w in zip(tau_ms, thetads))
        return np.concatenate([dx, [work_model, work_link, electrical]])

    z = np.concatenate([traj.x[:, 0], np.zeros(3)])
    for k in range(traj.t.size - 1):
        sol = solve_ivp(rhs, (traj.t[k], traj.t[k + 1]), z, method="DOP853", rtol=1e-11, atol=1e-12,
                        args=(traj.u[:, k],))
        z = sol.y[:, -1]

    def energies(x):
        q, v = np.zeros(system.nq), np.zeros(system.nq)
        q[order], v[order] = x[iq], x[iv]
        kinetic = pin.computeKineticEnergy(model, data, q, v)
        potential = pin.computePotentialEnergy(model, data, q)
        rotor = sum(0.5 * B * x[ia[k][2]] ** 2 for k in range(2))
        elastic = sum(0.5 * STIFFNESS[j] * (x[ia[k][1]] - x[iq[k]]) ** 2 for k, j in enumerate(joints))
        return kinetic, potential, rotor, elastic

    e0, e1 = energies(traj.x[:, 0]), energies(z[:nx])
    delta = dict(zip(("kinetic", "potential", "rotor", "elastic"), np.subtract(e1, e0)))
    return dict(delta, motor_work=z[nx], link_work=z[nx + 1], electrical=z[nx + 2], x_end=z[:nx])


@pytest.mark.parametrize("feedback", [False, True])
def test_throw_motor_work_closes_and_drive_pays_the_springs(feedback):
    """The two-link SEA throw with DC drives and an energy price, ``torque_feedback`` both ways: our own
    re-integration reaches the solved end state; the model's τ_m does work ∫τ_m θ̇ dt = Δ(rotor + link
    kinetic + potential + elastic) to 1e-6 of the largest term; the electrical energy the NLP minimized
    (and ours, exact switches) is at least the work the springs do on the links, ∫τ_J q̇ dt.

    Before issue 23, without torque feedback the motor never carried τ_J: the drive was priced for the PD
    torque alone (measured on the same problem at 40 intervals: the electrical energy far below the
    springs' work on the links)."""
    problem, system, solved = _solve(_throw(feedback))
    e = _reintegrate_throw(system, solved.trajectory, feedback)
    np.testing.assert_allclose(e["x_end"], solved.trajectory.x[:, -1], atol=2e-2 * np.abs(e["x_end"]).max())
    stored = e["kinetic"] + e["potential"] + e["rotor"] + e["elastic"]
    scale = max(abs(v) for v in (e["motor_work"], e["kinetic"], e["potential"], e["rotor"], e["elastic"]))
    assert abs(e["motor_work"] - stored) <= 1e-6 * scale, (e, stored)
    assert e["link_work"] == pytest.approx(e["kinetic"] + e["potential"], rel=1e-6, abs=1e-6 * scale)
    running = solved.metrics["objective_terms"]["running"] / 0.05
    assert e["link_work"] > 1.0  # the springs throw the arm
    assert e["electrical"] >= e["link_work"]
    assert running >= e["link_work"]
    assert running == pytest.approx(e["electrical"], rel=2e-2)  # smoothed switches (1 W, 0.02 rad/s) vs exact


def test_motor_torque_output_carries_the_joint_torque():
    """At a deflected state at rest, τ_m = τ_PD + τ_J without feedback and τ_PD with it (eq. 37); an
    ideal velocity source holds the spring, τ_m = τ_J."""
    for feedback in (False, True):
        data = _throw(feedback)
        system = sw.build_system(validate_problem(data, source=THROW))
        x = system.initial_state.copy()
        x[system.index("shoulder.theta")] = 0.1
        x[system.index("shoulder.theta_d")] = 0.12
        y = np.asarray(system.outputs(x, np.zeros(system.nu))).ravel()
        tau = system.output(y, "motor_torque", "shoulder")
        pd = KP * 0.02
        assert tau == pytest.approx(pd if feedback else pd + 100.0 * 0.1, rel=1e-12)
        assert system.output(y, "elastic_energy", "shoulder") == pytest.approx(0.5 * 100.0 * 0.01, rel=1e-12)


def test_variable_stiffness_ledger_counts_the_stiffness_work():
    """Case F (velocity source, K(t) ∈ [50, 150] a control, max q̇(t_f)): the velocity source's work
    ∫τ_J θ̇ dt plus the stiffness adjuster's work Σ ½ΔK φ² at the control switches (computed here) equals
    Δ(½Mq̇² + ½Kφ²) of our own re-integration, the elastic energy read from the model's output. The
    adjuster's work is not small: the optimizer's K(t) injects energy."""
    problem = load_problem(CASE_F, ["collocation.intervals=60"])
    problem = validate_problem(problem.expand(), source=CASE_F)
    system = sw.build_system(problem)
    solved = sw.solve(problem, system)
    assert solved.solution.success
    traj = solved.trajectory
    M = system.joint_inertia()
    ith, iq, iv = system.index("theta"), system.index("q"), system.index("q_dot")

    def rhs(t, z, u):
        th, q, v = z[:3]
        tau_j = u[1] * (th - q)
        return [u[0], v, tau_j / M, tau_j * u[0]]  # θ̇ = u, M q̈ = K φ, source work τ_J θ̇

    z = np.array([traj.x[ith, 0], traj.x[iq, 0], traj.x[iv, 0], 0.0])
    stiffness_work, energy_out = 0.0, system.output_names.index("elastic_energy")

    def elastic(zz, u):
        x = traj.x[:, 0].copy()
        x[[ith, iq, iv]] = zz[:3]
        return float(np.asarray(system.outputs(x, u)).ravel()[energy_out])

    e_start = elastic(z, traj.u[:, 0])
    for k in range(traj.t.size - 1):
        if k > 0:  # K jumps at the node: the adjuster moves ½Kφ² by ½ΔKφ² (our formula)
            phi = z[0] - z[1]
            stiffness_work += 0.5 * (traj.u[1, k] - traj.u[1, k - 1]) * phi**2
        sol = solve_ivp(rhs, (traj.t[k], traj.t[k + 1]), z, method="DOP853", rtol=1e-11, atol=1e-12,
                        args=(traj.u[:, k],))
        z = sol.y[:, -1]
    e_end = elastic(z, traj.u[:, -2])
    kinetic = 0.5 * M * (z[2] ** 2 - traj.x[iv, 0] ** 2)
    scale = max(abs(z[3]), abs(stiffness_work), abs(kinetic), abs(e_end - e_start))
    assert abs(z[3] + stiffness_work - (kinetic + e_end - e_start)) <= 1e-6 * scale
    assert abs(stiffness_work) > 0.05 * kinetic  # the free K(t) is an unpriced energy source


def test_energy_costs_refuse_ideal_models():
    """An electrical cost on an ideal velocity source, or on a stiffness that is a free control, is a keyed
    one-line refusal; a velocity-maximizing K(t) problem stays (case F solves above)."""
    data = _throw(False)
    data["actuation"][0]["actuator"] = {"model": "velocity_source", "velocity_max": 3.0}
    with pytest.raises(ProblemError) as err:
        validate_problem(data, source=THROW)
    assert err.value.path == "actuation[0].actuator.model"
    data = _throw(True)
    data["actuation"][1]["series"] = {"model": "variable_linear", "stiffness_min": 5.0, "stiffness_max": 20.0}
    with pytest.raises(ProblemError) as err:
        validate_problem(data, source=THROW)
    assert err.value.path == "actuation[1].series.model"
    data = _throw(True)
    data["actuation"][1]["series"] = {"model": "qa"}
    with pytest.raises(ProblemError) as err:
        validate_problem(data, source=THROW)
    assert err.value.path == "actuation[1].series.model"


def test_result_details_label_the_models():
    """result.json's details say which chains are ideal sources or free stiffness controls."""
    system = sw.build_system(validate_problem(load_problem(CASE_F).expand(), source=CASE_F))
    (model,) = sw.actuation_models(system)
    assert model["ideal_source"] and not model["energy_consistent"]
    assert "ideal velocity source" in model["model"] and "free control" in model["stiffness"]
    system = sw.build_system(validate_problem(_throw(False), source=THROW))
    assert all(m["energy_consistent"] and not m["ideal_source"] for m in sw.actuation_models(system))


def _pendulum(series):
    """A 1 kg rod pendulum (centre of mass 0.5 m) in a vertical plane, hung on a series spring whose motor
    is held still (a velocity source commanded 0: it does no work)."""
    from springocp.model.actuators import VelocitySource
    from springocp.model.robot import ChainBody, ChainJoint, Robot
    from springocp.model.system import JointActuation, System

    body = ChainBody(mass=1.0, com=(0.5, 0.0, 0.0), inertia=np.diag([1e-3, 0.02, 0.02]))
    robot = Robot.from_chain([ChainJoint("hinge", "revolute", (0.0, 1.0, 0.0), body=body)], gravity=(0, 0, -9.81))
    return System(robot, [JointActuation("hinge", VelocitySource(), (-1.0, 1.0), series)])


@pytest.mark.parametrize("switch", [False, True])
def test_passive_pendulum_on_a_spring_conserves_energy(switch):
    """Released from rest at q = 0.6 rad, the motor still: the model's ODE integrated by DOP853 keeps
    kinetic + potential (Pinocchio's) + elastic (the model's output) constant to 1e-8 of the largest; with
    K switched 40 → 120 N m/rad at t = 0.4 s the sum moves by exactly ½ΔKφ² (the adjuster's work, our
    formula) — dropping it from the model's energy fails this test."""
    from springocp.model.elements import LinearSpring, VariableLinearSpring

    system = _pendulum(VariableLinearSpring(10.0, 200.0) if switch else LinearSpring(40.0))
    model = system.robot.model
    data = model.createData()
    x0 = np.zeros(system.nx)
    x0[system.index("q")] = 0.6
    ks = [(0.0, 0.4, 40.0), (0.4, 1.0, 120.0 if switch else 40.0)]
    energy_row = system.output_names.index("elastic_energy")

    def total(x, k):
        u = np.array([0.0, k]) if switch else np.array([0.0])
        q, v = x[[system.index("q")]], x[[system.index("q_dot")]]
        elastic = float(np.asarray(system.outputs(x, u)).ravel()[energy_row])
        return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q), elastic

    x, work, start = x0, 0.0, total(x0, ks[0][2])
    for t0, t1, k in ks:
        if t0 > 0 and switch:
            phi = x[system.index("theta")] - x[system.index("q")]
            work += 0.5 * (k - ks[0][2]) * phi**2
        u = np.array([0.0, k]) if switch else np.array([0.0])
        sol = solve_ivp(lambda t, z, u=u: np.asarray(system.ode(z, u)).ravel(), (t0, t1), x, method="DOP853",
                        rtol=1e-12, atol=1e-12)
        x = sol.y[:, -1]
    end = total(x, ks[-1][2])
    scale = max(abs(v) for v in (*start, *end, work))
    assert abs(sum(end) - sum(start) - work) <= 1e-8 * scale
    assert x[system.index("theta")] == 0.0  # the motor never moved: no motor work
    if switch:
        assert abs(work) > 1e-3 * scale
