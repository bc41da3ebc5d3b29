"""The stiffness actuator of a variable-stiffness series element (issue 23 item 2, "stiffness has a price").

With ``series.stiffness_actuator`` K is a state (K = K_min + gain·s of the adjuster's shaft angle s), its rate K̇
the control, and the adjuster's shaft carries τ_s = gain·½φ² at ω_s = K̇/gain, which a DC drive prices
(springocp.model.elements.StiffnessActuator). Each test compares with something computed independently of
the code under test: the closed form ½φ²(K_max − K_min) of a ramp at fixed deflection and the drive's
current I = τ_s/(C n k_t) + I₀ written out by hand; the link work integrated in the test from the result's
arrays; finite differences of the result's K states; and planted omissions that must fail the verification.
"""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from springocp import load_problem, solve_problem
from springocp.analysis import energy
from springocp.analysis import verification as vf
from springocp.cli import main
from springocp.model.actuators import VelocitySource
from springocp.model.drives import DCMotor, Drive, Transmission
from springocp.model.elements import StiffnessActuator, VariableLinearSpring
from springocp.model.system import System
from springocp.workflows import verify

ROOT = Path(__file__).resolve().parents[1]
VSA = ROOT / "problems" / "two_link_vsa_throw_electrical.yaml"
JOINTS = ("shoulder", "elbow")

# --- closed form: one joint, the link held, φ constant, K ramped -------------------------------------------

K_MIN, K_MAX, PHI, T, GAIN, RATE_MAX = 20.0, 200.0, 0.1, 0.5, 10.0, 400.0


def _ramp(drive):
    """One joint whose link (inertia 1e12 kg m²) does not move in 0.5 s, driven through a K(t) spring by a
    velocity source held at θ̇ = 0 with θ = φ = 0.1 rad: φ stays 0.1 (to 1e-11) while the adjuster ramps K
    from K_min to K_max at the constant rate (K_max − K_min)/T."""
    system = System.single_joint(1e12, VelocitySource(), VariableLinearSpring(
        K_MIN, K_MAX, StiffnessActuator(RATE_MAX, GAIN, drive)), (-1.0, 1.0))
    t = np.linspace(0.0, T, 11)
    controls = np.zeros((system.nu, t.size))
    controls[system.control_names.index("stiffness_rate")] = (K_MAX - K_MIN) / T
    x0 = system.initial_state.copy()
    x0[system.index("theta")] = PHI
    nodes, *_ = vf.simulate_piecewise_constant(system.ode, x0, t, controls)
    terms = [SimpleNamespace(term="electrical_energy", weight=1.0)] if drive is not None else []
    v = vf.verify_state_space(system, terms, t, nodes, controls, 0.0, "test")
    return system, nodes, v


def test_ramp_at_fixed_deflection_does_half_phi_squared_delta_k():
    system, nodes, v = _ramp(None)
    assert nodes[system.index("stiffness"), 0] == K_MIN  # stiffness_initial's default
    assert nodes[system.index("stiffness"), -1] == pytest.approx(K_MAX, rel=1e-12)
    phi = nodes[system.index("theta")] - nodes[system.index("q")]
    assert np.ptp(phi) < 1e-10  # held by construction
    book = v["info"]["energy_ledger"]
    row = book["joints"]["link_joint"]
    work = 0.5 * PHI**2 * (K_MAX - K_MIN)  # 0.9 J
    assert row["stiffness_work"] == pytest.approx(work, rel=1e-9)
    assert row["stiffness_actuator"]["drive"] == "mechanical"
    assert row["stiffness_actuator"]["input"] == pytest.approx(work, rel=1e-9)
    # the adjuster's work is the spring's energy change: nothing else moved
    assert row["series_elastic"] == pytest.approx(work, rel=1e-9)
    assert book["total"]["stiffness_work"] == 0.0  # priced (inside drive_input), not an outside injection
    assert v["checks"]["energy_ledger"]["passed"] and book["relative_residual"] < 1e-9


@pytest.mark.parametrize("eta,no_load", [(1.0, 0.0), (0.8, 0.05)])
def test_ramp_with_a_dc_drive_costs_the_work_plus_its_losses(eta, no_load):
    """E_el = T·(I R + k_t n ω_s)·I with I = τ_s/(η n k_t) + I₀ (motoring): the work, the copper loss R I² T,
    the gearbox loss (1/η − 1)·work and the no-load EMF k_t n I₀ ω_s T, all written out here."""
    kt, resistance, ratio = 0.05, 1.0, 10.0
    drive = Drive(DCMotor(kt, resistance, no_load), Transmission(ratio, eta, 0.7))
    system, nodes, v = _ramp(drive)
    tau_s, omega_s = GAIN * 0.5 * PHI**2, (K_MAX - K_MIN) / T / GAIN  # 0.05 N m, 36 rad/s
    current = tau_s / (eta * ratio * kt) + no_load
    work = tau_s * omega_s * T
    copper = resistance * current**2 * T
    gearbox = (1 / eta - 1) * work
    no_load_emf = kt * ratio * no_load * omega_s * T
    electrical = (current * resistance + kt * ratio * omega_s) * current * T
    assert electrical == pytest.approx(work + copper + gearbox + no_load_emf, rel=1e-12)
    if eta == 1.0 and not no_load:
        assert electrical == pytest.approx(0.5 * PHI**2 * (K_MAX - K_MIN) + resistance * (tau_s / (kt * ratio))**2 * T,
                                           rel=1e-12)
    sub = v["info"]["energy_ledger"]["joints"]["link_joint"]["stiffness_actuator"]
    assert sub["input"] == pytest.approx(electrical, rel=1e-9)
    assert sub["copper_loss"] == pytest.approx(copper, rel=1e-9)
    assert sub["gearbox_loss"] == pytest.approx(gearbox, rel=1e-9, abs=1e-12)
    assert sub["no_load_loss"] == pytest.approx(no_load_emf, rel=1e-9, abs=1e-12)
    # the System's electrical power (what a cost integrates) is the same number
    assert v["info"]["terms_simulated"]["electrical_energy"] == pytest.approx(electrical, rel=1e-9)
    assert v["checks"]["energy_ledger"]["passed"]
    assert "link_joint.stiffness_drive" in v["info"]["energy_ledger"]["residuals"]


# --- the shipped VSA throw -------------------------------------------------------------------------------


def _solve(feedback: bool):
    overrides = [f"actuation[{k}].actuator.torque_feedback={str(feedback).lower()}" for k in range(2)]
    problem = load_problem(VSA, overrides=overrides)
    return problem, solve_problem(problem)


@pytest.fixture(scope="module")
def throw():
    return _solve(False)


def _link_work(result) -> float:
    """Σ_j ∫τ_J,j q̇_j dt of the result's node arrays by the trapezoid rule (independent of the ledger)."""
    a = result.arrays
    return float(sum(np.trapezoid(a[f"joint_torque_{j}"] * a[f"link_velocity_{j}"], a["t"]) for j in JOINTS))


@pytest.mark.slow
def test_shipped_vsa_throw_solves_verifies_and_closes_its_ledger(throw):
    problem, result = throw
    assert result.success and result.verification["passed"], result.verification["failed"]
    book = result.verification["info"]["energy_ledger"]
    assert book["relative_residual"] <= 1e-6
    # both cost terms matter: against the speed alone (weight 0) the energy term buys ≥ 10 % less energy
    # for a few per cent of hand speed (measured: 45.1 J at 11.73 m/s against 55.5 J at 12.02 m/s)
    terms = result.metrics["objective_terms"]
    alone = solve_problem(load_problem(VSA, overrides=["cost[1].weight=0.0"]))
    assert alone.success
    energy_alone = alone.verification["info"]["energy_ledger"]["total"]["drive_input"]
    speed, speed_alone = result.metrics["hand_speed_final"], alone.metrics["hand_speed_final"]
    assert book["total"]["drive_input"] < 0.9 * energy_alone
    assert 0.9 * speed_alone < speed < speed_alone
    for j in JOINTS:
        row = book["joints"][j]
        assert row["stiffness_actuator"]["drive"] == "electrical"
        assert row["stiffness_work"] > 0.05  # the adjusters worked, and were paid (stiffness_drive closes)
        assert abs(row["balances"]["stiffness_drive"]) < 1e-9
    # the cost's electrical energy is the drives' input of the re-simulation (motors + adjusters)
    assert terms["running"] == pytest.approx(0.05 * book["total"]["drive_input"], rel=2e-3)


@pytest.mark.slow
def test_planted_stiffness_work_omission_fails(throw, monkeypatch):
    problem, result = throw
    original = energy.ledger_powers

    def without_stiffness_power(system):
        fn = original(system)
        mask = np.ones(fn.size1_out(0))
        start = 0
        for a in system.actuation:
            keys = energy.power_keys(a)
            if "stiffness_power" in keys:
                mask[start + keys.index("stiffness_power")] = 0.0
            start += len(keys)
        return lambda x, u: np.asarray(fn(x, u)).ravel() * mask

    monkeypatch.setattr(energy, "ledger_powers", without_stiffness_power)
    v = verify(problem, result)
    assert not v["passed"] and "energy_ledger" in v["failed"]
    assert v["checks"]["energy_ledger"]["at"] in {f"{j}.{b}" for j in JOINTS for b in ("spring", "stiffness_actuator")}


@pytest.mark.slow
def test_planted_adjuster_power_omission_fails(throw, monkeypatch):
    """The model's adjuster P_el,s dropped: the adjuster's drive no longer pays its shaft's work."""
    problem, result = throw
    original = System._adjuster

    def unpaid(a, phi, w, w_rate):
        out = original(a, phi, w, w_rate)
        out["adjuster_power"] = 0 * out["adjuster_power"]
        return out

    monkeypatch.setattr(System, "_adjuster", staticmethod(unpaid))
    v = verify(problem, result)
    assert not v["passed"] and "energy_ledger" in v["failed"]
    assert v["checks"]["energy_ledger"]["at"] in {f"{j}.stiffness_drive" for j in JOINTS}


@pytest.mark.slow
def test_rate_limit_and_stiffness_range_hold_on_the_arrays(throw):
    problem, result = throw
    a = result.arrays
    names, controls, states, t = result.details["controls"], a["controls"], a["states"], a["t"]
    for k, j in enumerate(JOINTS):
        spec = problem.actuation[k].series
        rate = controls[names.index(f"{j}.stiffness_rate"), :-1]
        assert np.max(np.abs(rate)) <= spec.stiffness_actuator.rate_max * (1 + 1e-9)
        stiffness = states[result.details["states"].index(f"{j}.stiffness")]
        assert stiffness[0] == spec.stiffness_min
        tol = 1e-7 * spec.stiffness_max  # IPOPT's constraint tolerance (measured: 1.8e-6 over 200 N m/rad)
        assert np.all(stiffness >= spec.stiffness_min - tol) and np.all(stiffness <= spec.stiffness_max + tol)
        # K is the integral of its rate: K linear on each interval under the held control
        assert np.allclose(np.diff(stiffness) / np.diff(t), rate, rtol=1e-6, atol=1e-6 * spec.stiffness_max)
        # the stiffness output is the state
        assert np.allclose(a[f"stiffness_{j}"], stiffness)


@pytest.mark.slow
@pytest.mark.parametrize("feedback", [False, True])
def test_throw_costs_at_least_the_springs_work_on_the_links(throw, feedback):
    """Issue 23's acceptance: with DC drives (motors and adjusters) and torque_feedback either way, the drives'
    electrical input ≥ Σ ∫τ_J q̇ dt, the work the springs do on the links."""
    problem, result = throw if not feedback else _solve(True)
    assert result.success and result.verification["passed"], result.verification["failed"]
    book = result.verification["info"]["energy_ledger"]
    link_work = sum(book["joints"][j]["link_work"] for j in JOINTS)
    assert link_work == pytest.approx(_link_work(result), rel=0.05)
    assert link_work > 5.0
    assert book["total"]["drive_input"] >= link_work
    assert book["total"]["drive_input"] - book["total"]["losses"] >= link_work - 1e-6 * book["largest_term"]


# --- schema refusals ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("overrides,key,words", [
    (["actuation[0].series={model: qa, stiffness_actuator: {rate_max: 1.0, gain: 1.0}}"],
     "actuation[0].series.stiffness_actuator", ["variable_linear"]),
    (["actuation[1].series.stiffness_actuator.drive=null"], "actuation[1].series.stiffness_actuator.drive",
     ["electrical_energy"]),
    (["actuation[0].series.stiffness_initial=500.0"], "actuation[0].series.stiffness_initial", ["[20, 200]"]),
    (["actuation[0].series.stiffness_actuator=null", "actuation[0].series.stiffness_initial=50.0"],
     "actuation[0].series.stiffness_initial", ["stiffness_actuator"]),
    (["actuation[0].series.stiffness_actuator=null"], "actuation[0].series.model", ["free", "stiffness_actuator"]),
    (["actuation[0].series.stiffness_actuator.drive.friction={coulomb: 0.1}"],
     "actuation[0].series.stiffness_actuator.drive.friction", ["not modelled"]),
    (["transcription.method=switching_times", "transcription.switching={motor: [max, min]}"],
     "actuation[0].series.stiffness_actuator", ["collocation"]),
])
def test_refusals_are_keyed_one_liners(capsys, overrides, key, words):
    sets = [s for o in overrides for s in ("--set", o)]
    assert main(["check", str(VSA), *sets]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"springocp: {key}: "), err
    for w in words:
        assert w in err, err


def test_shipped_file_checks(capsys):
    assert main(["check", str(VSA)]) == 0


def test_without_a_drive_the_mechanical_adjuster_is_accepted_without_an_energy_cost(capsys):
    sets = ["--set", "actuation[0].series.stiffness_actuator.drive=null", "--set",
            "actuation[1].series.stiffness_actuator.drive=null",
            "--set", "cost=[{term: final_frame_speed, frame: hand}]"]
    assert main(["check", str(VSA), *sets]) == 0


@pytest.mark.slow
def test_a_written_vsa_result_verifies_from_its_folder(throw, tmp_path, capsys):
    """``springocp verify DIR`` re-reads the stored problem (a full dump, its constraints block included),
    re-simulates with the adjusters and re-checks the hashes: exit 0."""
    _, result = throw
    result.write(tmp_path / "vsa")
    assert main(["verify", str(tmp_path / "vsa")]) == 0, capsys.readouterr()
