"""The energy ledger of every verification (springocp.analysis.energy, issue 23 item 5).

Each test compares the ledger with something computed independently of it and of the CasADi model: a
pendulum's energies written out by hand (½ I_O q̇², m g l (1 − cos q), ½ K q², ½ K(t) φ²), the stiffness
work Σ ½ ΔK φ² summed in the test from the simulated deflections, Pinocchio's own energies of a result's
end states, case A's closed form; and planted physics errors (a drive that loses its copper or no-load
term, a stiffness work left out, a motor that does not feel its spring while a drive prices it) must make
the verification fail and name the unexplained term.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from springocp import load_problem, solve_problem
from springocp.analysis import energy
from springocp.analysis import verification as vf
from springocp.model.actuators import PT2Motor, TorqueSource, VelocitySource
from springocp.model.drives import DCMotor, Drive, Transmission
from springocp.model.elements import LinearParallelSpring, VariableLinearSpring
from springocp.model.robot import ChainBody, ChainJoint, Robot
from springocp.model.system import JointActuation, System
from springocp.report.result import ledger_line, verification_line

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

MASS, LENGTH, G = 1.3, 0.4, 9.81
I_COM = 0.01  # about the centre of mass, every axis


def _pendulum() -> Robot:
    """A pendulum about y with its mass at distance LENGTH along −z (hanging down at q = 0)."""
    body = ChainBody(mass=MASS, com=(0.0, 0.0, -LENGTH), inertia=np.diag([I_COM, I_COM, I_COM]))
    return Robot.from_chain([ChainJoint(name="pivot", type="revolute", axis=(0.0, 1.0, 0.0), body=body)],
                            gravity=(0.0, 0.0, -G), name="pendulum")


def _hand_energies(q, v):
    """(kinetic, gravitational) written out: ½ (I + m l²) q̇², m g l (1 − cos q) (+ const)."""
    return 0.5 * (I_COM + MASS * LENGTH**2) * v**2, -MASS * G * LENGTH * np.cos(q)


def _simulate(system, x0, t, controls):
    nodes, *_ = vf.simulate_piecewise_constant(system.ode, x0, t, controls)
    return nodes


def _verify(system, t, states, controls, terms=(), objective=0.0):
    return vf.verify_state_space(system, list(terms), t, states, controls, objective, "test")


# --- a passive pendulum on a spring -----------------------------------------------------------------------


def test_passive_pendulum_on_a_parallel_spring_conserves_energy():
    """Released from rest at 0.8 rad with u = 0: the ledger's Δkinetic + Δgravity + Δelastic = 0 (nothing
    is put in), each term equal to the hand-written energies of the simulated end state."""
    k, rest = 3.0, 0.1
    system = System(_pendulum(), [JointActuation("pivot", TorqueSource(), (-10.0, 10.0),
                                                 parallel=LinearParallelSpring(k, rest))])
    t = np.linspace(0.0, 1.5, 31)
    controls = np.zeros((system.nu, t.size))
    states = _simulate(system, np.array([0.8, 0.0]), t, controls)
    v = _verify(system, t, states, controls)
    assert v["passed"], v["failed"]
    book = v["info"]["energy_ledger"]
    q0, q1, v1 = states[0, 0], states[0, -1], states[1, -1]
    ke, pe = _hand_energies(q1, v1)
    ke0, pe0 = _hand_energies(q0, 0.0)
    t_ = book["total"]
    assert t_["drive_input"] == pytest.approx(0.0, abs=1e-12)
    assert t_["kinetic"] == pytest.approx(ke - ke0, rel=1e-9, abs=1e-12)
    assert t_["gravity"] == pytest.approx(pe - pe0, rel=1e-9, abs=1e-12)
    assert t_["elastic"] == pytest.approx(0.5 * k * ((q1 - rest) ** 2 - (q0 - rest) ** 2), rel=1e-9)
    # energy moved (≈ 0.5 J of kinetic energy at the end), and it adds up to the integrator's tolerance
    assert abs(t_["kinetic"]) > 0.05
    assert abs(t_["kinetic"] + t_["gravity"] + t_["elastic"]) < 1e-8
    assert v["checks"]["energy_ledger"]["value"] < 1e-8


def _pendulum_on_a_variable_spring():
    """The pendulum hanging from a K(t) series spring whose motor is held still (a velocity source at
    θ̇ = 0: it does no work); K switches between 20 and 60 N m/rad every interval."""
    system = System(_pendulum(), [JointActuation("pivot", VelocitySource(), (-1.0, 1.0),
                                                 series=VariableLinearSpring(20.0, 60.0))])
    t = np.linspace(0.0, 1.2, 25)
    controls = np.zeros((system.nu, t.size))
    controls[1] = np.where(np.arange(t.size) % 2 == 0, 20.0, 60.0)
    x0 = np.array([0.0, 0.6, 0.0])  # θ = 0, q = 0.6 (deflected), at rest
    return system, t, controls, _simulate(system, x0, t, controls)


def test_stiffness_work_is_the_sum_of_half_delta_k_phi_squared():
    system, t, controls, states = _pendulum_on_a_variable_spring()
    v = _verify(system, t, states, controls)
    assert v["passed"], v["failed"]
    row = v["info"]["energy_ledger"]["joints"]["pivot"]
    phi = states[0] - states[1]  # θ − q at the nodes
    K = controls[1]
    work = sum(0.5 * (K[j] - K[j - 1]) * phi[j] ** 2 for j in range(1, t.size - 1))
    assert abs(work) > 0.1
    assert row["stiffness_work"] == pytest.approx(work, rel=1e-9)
    assert row["drive_input"] == pytest.approx(0.0, abs=1e-12)  # the motor is held: θ̇ = 0
    assert row["series_elastic"] == pytest.approx(0.5 * K[-2] * phi[-1] ** 2 - 0.5 * K[0] * phi[0] ** 2, rel=1e-9)
    ke, pe = _hand_energies(states[1, -1], states[2, -1])
    ke0, pe0 = _hand_energies(states[1, 0], 0.0)
    total = v["info"]["energy_ledger"]["total"]
    # the stiffness actuator's work is what moved the pendulum's energy
    assert total["stiffness_work"] == pytest.approx(ke - ke0 + pe - pe0 + row["series_elastic"], rel=1e-7)


def test_a_planted_stiffness_work_omission_fails(monkeypatch):
    """½ ΔK φ² left out of the ledger: the spring's balance does not close, verification fails there."""
    system, t, controls, states = _pendulum_on_a_variable_spring()
    original = energy._series_energy_and_work

    def without_work(*args):
        elastic, _ = original(*args)
        return elastic, 0.0

    monkeypatch.setattr(energy, "_series_energy_and_work", without_work)
    v = _verify(system, t, states, controls)
    assert not v["passed"] and "energy_ledger" in v["failed"]
    c = v["checks"]["energy_ledger"]
    assert c["value"] > 1e-3 and c["at"] in ("pivot.spring", "total")
    assert "J" in c["unexplained"]


# --- drives: losses booked, a planted physics error fails --------------------------------------------------


def _driven_pendulum():
    drive = Drive(DCMotor(0.05, 0.8, 0.2, 0.0), Transmission(20.0, 0.85, 0.8), power_smoothing=0.5,
                  velocity_smoothing=0.05)
    system = System(_pendulum(), [JointActuation("pivot", TorqueSource(), (-10.0, 10.0), drive=drive)])
    t = np.linspace(0.0, 1.0, 21)
    controls = np.zeros((system.nu, t.size))
    controls[0] = 3.0 * np.sin(2 * np.pi * t)
    states = _simulate(system, np.array([0.2, 0.0]), t, controls)
    return system, t, controls, states, drive


class _Electrical:
    term, weight = "electrical_energy", 1.0


def test_drive_losses_add_up_to_the_electrical_energy():
    system, t, controls, states, drive = _driven_pendulum()
    v = _verify(system, t, states, controls, [_Electrical()], 0.0)
    assert v["checks"]["energy_ledger"]["passed"], v["checks"]["energy_ledger"]
    row = v["info"]["energy_ledger"]["joints"]["pivot"]
    # the electrical energy the ledger books is the one the objective check integrated
    assert row["drive_input"] == pytest.approx(v["info"]["terms_simulated"]["electrical_energy"], rel=1e-9)
    assert row["copper_loss"] > 0 and row["no_load_loss"] > 0 and row["gearbox_loss"] > 0
    ke, pe = _hand_energies(states[0, -1], states[1, -1])
    ke0, pe0 = _hand_energies(states[0, 0], 0.0)
    armature = 0.0  # the rotor inertia is 0 here
    losses = row["copper_loss"] + row["gearbox_loss"] + row["no_load_loss"]
    assert row["drive_input"] - losses == pytest.approx(ke - ke0 + pe - pe0 + armature, rel=1e-7)


@pytest.mark.parametrize("dropped", ["copper", "no_load"])
def test_a_drive_that_drops_a_loss_from_its_power_fails(monkeypatch, dropped):
    """The model's P_el without its copper (or no-load) term: the drive's balance does not close."""
    system, t, controls, states, drive = _driven_pendulum()
    honest = Drive.electrical_power

    def planted(self, joint_torque, joint_velocity):
        current = self.current(joint_torque, joint_velocity)
        p = honest(self, joint_torque, joint_velocity)
        if dropped == "copper":
            return p - self.motor.resistance * current**2
        from springocp.model.drives import smooth_sign

        m, n = self.motor, self.transmission.ratio
        return p - m.torque_constant * n * m.no_load_current * smooth_sign(joint_velocity, self.velocity_smoothing) \
            * joint_velocity

    monkeypatch.setattr(Drive, "electrical_power", planted)
    fresh = System(system.robot, system.actuation)  # its CasADi functions built with the planted power
    v = _verify(fresh, t, states, controls, [_Electrical()], 0.0)
    assert not v["passed"] and "energy_ledger" in v["failed"]
    c = v["checks"]["energy_ledger"]
    assert c["at"] in ("pivot.drive", "total") and c["value"] > 1e-3
    assert "drive" in c["unexplained"] or "total" in c["unexplained"]


class _DeafPT2(PT2Motor):
    """The PT2 motor before issue 23 item 1: B θ̈ = τ̃_m and τ_m = τ̃_m (the spring never acts on the rotor)."""

    def motor_torque(self, x, u, tau_j=0):
        return self.desired_torque(x, u)

    def rhs(self, x, u, tau_j):
        return [u, x[2], self.desired_torque(x, u) / self.inertia]


def _sea(actuator, drive):
    from springocp.model.elements import LinearSpring

    system = System(_pendulum(), [JointActuation("pivot", actuator, (-3.0, 3.0), series=LinearSpring(30.0),
                                                 drive=drive)])
    t = np.linspace(0.0, 1.0, 41)
    controls = np.zeros((system.nu, t.size))
    controls[0] = 2.0 * np.cos(3 * t)
    return system, t, controls, _simulate(system, system.initial_state, t, controls)


def test_a_motor_that_does_not_feel_its_spring_fails_where_a_drive_prices_it():
    drive = Drive(DCMotor(0.05, 0.8), Transmission(10.0))
    system, t, controls, states = _sea(_DeafPT2(0.1, 40.0, 2.8), drive)
    v = _verify(system, t, states, controls)
    assert not v["passed"] and v["failed"] == ["energy_ledger"]
    c = v["checks"]["energy_ledger"]
    assert c["at"] in ("pivot.motor", "total")
    assert "motor side" in c["unexplained"] or "total" in c["unexplained"]
    # the unexplained energy is the spring's work on the rotor, −∫τ_J θ̇ dt
    book = v["info"]["energy_ledger"]
    assert book["residuals"]["pivot.motor"] == pytest.approx(-book["joints"]["pivot"]["delivered_to_spring"],
                                                              rel=1e-6)
    assert "DOES NOT CLOSE" in ledger_line(v)


def test_a_deaf_motor_without_a_drive_is_read_as_an_ideal_source():
    system, t, controls, states = _sea(_DeafPT2(0.1, 40.0, 2.8), None)
    v = _verify(system, t, states, controls)
    assert v["passed"], v["failed"]
    book = v["info"]["energy_ledger"]
    assert book["ideal_sources"] == ["pivot"]
    assert "ideal sources" in ledger_line(v)
    # an energy-consistent PT2 (B θ̈ + τ_J = τ_m) is priced as it is and closes too
    assert energy.feels_spring(PT2Motor(0.1, 40.0, 2.8, torque_feedback=True))
    assert not energy.feels_spring(_DeafPT2(0.1, 40.0, 2.8))


# --- shipped problems -------------------------------------------------------------------------------------


def _ledger(result):
    v = result.verification
    assert v["passed"], (v["failed"], v["checks"].get("energy_ledger"))
    return v["checks"]["energy_ledger"], v["info"]["energy_ledger"]


def test_case_a_ledger_against_the_closed_form():
    """Case A (velocity source, linear spring) at coarse collocation: the link's kinetic energy is
    ½ M q̇(t_f)² with q̇(t_f) = −J, and the source's work went into it and the spring."""
    problem = load_problem(PROBLEMS / "haddadin_2011_case_a.yaml", ["formulation=collocation",
                                                                    "collocation.intervals=40"])
    result = solve_problem(problem)
    c, book = _ledger(result)
    assert c["value"] < 1e-8
    inertia = float(np.asarray(result.details["mass_matrix_at_start"])[0, 0])
    assert book["links"]["kinetic"] == pytest.approx(0.5 * inertia * result.objective**2, rel=1e-3)


@pytest.mark.parametrize("name, overrides", [
    ("haddadin_2011_case_b.yaml", []),
    ("arm_3dof_waypoints.yaml", []),
    ("schmit_okada_2013_3dof.yaml", ["trajectory.intervals=20"]),
])
def test_shipped_problems_close_their_ledger(name, overrides):
    result = solve_problem(load_problem(PROBLEMS / name, overrides))
    c, book = _ledger(result)
    assert c["value"] <= c["threshold"]
    assert book["largest_term"] > 1e-3
    if result.kind == "multibody_trajectory":  # Pinocchio's energies of the result's own end nodes
        from springocp.workflows.multibody_trajectory import build_robot

        model = build_robot(load_problem(PROBLEMS / name, overrides)).model
        x = np.asarray(result.details["node_positions"], float)
        v = np.asarray(result.details["node_scaled_velocities"], float) / (result.arrays["t"][-1] / (x.shape[1] - 1))
        data = model.createData()
        ke = [pin.computeKineticEnergy(model, data, x[:, i], v[:, i]) for i in (0, -1)]
        pe = [pin.computePotentialEnergy(model, data, x[:, i]) for i in (0, -1)]
        assert book["links"]["kinetic"] + book["links"]["rotor_kinetic"] == pytest.approx(ke[1] - ke[0], abs=1e-9)
        assert book["links"]["gravity"] == pytest.approx(pe[1] - pe[0], abs=1e-9)


def test_near_zero_objective_has_an_absolute_floor():
    """An objective of 1e-4 whose re-evaluation differs by 2e-6 (2 % of itself) passes against the cost of
    the same motion without springs (10): the floor; and a failing one names the term that moved."""
    c = vf.objective_check(1.02e-4, 1.0e-4, 5e-3, {"effort": 1.02e-4}, {"effort": 1e-4}, scale=10.0)
    assert c["passed"] and c["value"] == pytest.approx(2e-6 / 1e-2)
    bad = vf.objective_check(1.02, 0.003, 5e-3, {"effort": 0.002, "curvature": 1.018},
                             {"effort": 0.002, "curvature": 0.001}, scale=0.0)
    assert not bad["passed"] and bad["moved"]["term"] == "curvature"
    assert "curvature" in bad["advice"]
    line = verification_line(vf.block("test", {"objective": bad}))
    assert "curvature moved" in line and "range" in line


def test_hermite_ledger_prices_drives_and_a_planted_drive_error_fails(monkeypatch):
    """The arm's motion priced through DC drives on every joint (the ledger's input is then electrical):
    copper + gearbox + no-load + Σ∫u q̇ = the electrical energy; a P_el without its copper loss fails."""
    from springocp.workflows import hermite_spec
    from springocp.workflows.multibody_trajectory import build_robot

    problem = load_problem(PROBLEMS / "arm_3dof_waypoints.yaml")
    result = solve_problem(problem)
    robot = build_robot(problem)
    spec = hermite_spec(problem, robot, result)
    spec.ledger_drives = [Drive(DCMotor(0.05, 0.6, 0.1), Transmission(50.0, 0.9, 0.85), 0.5, 0.02)] * robot.nq
    v = vf.verify_hermite_time(robot, spec, result.arrays, result.objective)
    assert v["passed"], v["failed"]
    book = v["info"]["energy_ledger"]
    t_ = book["total"]
    assert t_["losses"] > 0.1 and t_["drive_input"] > t_["losses"] * 0.999
    mech = sum(r["mechanical_output"] for r in book["joints"].values())
    assert t_["drive_input"] == pytest.approx(t_["losses"] + mech, rel=1e-12)
    honest = Drive.electrical_power
    monkeypatch.setattr(Drive, "electrical_power", lambda self, tau, qd: honest(self, tau, qd)
                        - self.motor.resistance * self.current(tau, qd) ** 2)
    bad = vf.verify_hermite_time(robot, spec, result.arrays, result.objective)
    assert not bad["passed"] and bad["failed"] == ["energy_ledger"]
    assert bad["checks"]["energy_ledger"]["at"].endswith(".drive")


@pytest.mark.slow
def test_spindle_ledger_closes_and_a_dropped_friction_loss_fails(monkeypatch):
    """The plugless cycle at 20 intervals: Δgravity is −m_package g h of the file (1 kg, 1 m), the drive's
    input the RK4 replay's eq. (7) net energy, and the ledger closes within its quadrature estimate; the
    replay's friction loss left out of the books fails it."""
    from springocp.analysis import ledgers
    from springocp.workflows import verify

    problem = load_problem(PROBLEMS / "vanderspaa_2019_plugless.yaml",
                           ["grid.intervals=20", "grid.continuation=[1.0, 0.01, 1.0e-4]"])
    result = solve_problem(problem)
    c, book = _ledger(result)
    assert book["links"]["gravity"] == pytest.approx(-1.0 * 9.81 * 1.0, rel=1e-12)
    assert book["total"]["drive_input"] == pytest.approx(result.metrics["net_energy"], rel=1e-2)
    assert book["joints"]["slider"]["friction_loss"] > 0.5
    honest = ledgers.rk4_reevaluation

    def without_friction(*args, **kwargs):
        out = honest(*args, **kwargs)
        return out | {"friction_loss": 0.0}

    monkeypatch.setattr(ledgers, "rk4_reevaluation", without_friction)
    bad = verify(problem, result)
    assert not bad["passed"] and bad["failed"] == ["energy_ledger"]
    assert bad["checks"]["energy_ledger"]["at"] == "links"


def test_the_springs_end_energy_charge_is_re_evaluated():
    """A non-periodic Schmit & Okada motion whose objective charges the springs' energy between the ends
    (issue 23 item 3, price 1 per J): the verification re-evaluates the charge by Gauss–Legendre on the
    springs' bases and finds the NLP's term, and it is −Δelastic of the ledger."""
    from springocp.problem import ProblemError

    try:
        problem = load_problem(PROBLEMS / "schmit_okada_2013_3dof.yaml", [
            "trajectory.intervals=20", "constraints.periodic=false", "constraints.spring_energy=charge",
            "constraints.spring_energy_weight=1.0"])
    except ProblemError:
        pytest.skip("no spring_energy charge in this version (issue 23 item 3)")
    result = solve_problem(problem)
    c, book = _ledger(result)
    v = result.verification
    charged = result.metrics["objective_terms"]["spring_energy"]
    mine = v["info"]["terms_simpson"]["spring_energy"]
    assert abs(charged) > 1.0
    # the exact potentials at the end nodes: −price·ΔE, the ledger's Δelastic, the workflow's own ΔE
    assert mine == pytest.approx(-book["total"]["elastic"], rel=1e-12)
    if "change" in result.metrics.get("spring_energy", {}):
        assert mine == pytest.approx(-result.metrics["spring_energy"]["change"], rel=1e-9)
    # the NLP's term (its quadrature of the springs' work, measured 5e-5 apart) within the objective check
    assert mine == pytest.approx(charged, rel=1e-3)
    assert v["checks"]["objective"]["value"] < 5e-3
