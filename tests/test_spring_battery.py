"""A spring is no battery (issue 23, item 3): designed parallel springs on a non-periodic motion.

The 3-DOF arm of ``problems/arm_3dof_waypoints.yaml`` moved from a low stop (t ∈ [0, 0.5]) to a high one
(t ∈ [5.5, 6]), not periodic, DC drives on every joint, minimum electrical energy, Hermite springs on the
two pitch joints. Without a charge for the elastic energy the springs give, the optimizer designs springs
that start loaded and lift the arm for free (its motors regenerate what they release); with the charge
the optimum pays at least what gravity takes.

Independent references: the gravity potential by ``pinocchio.computePotentialEnergy`` at q(0) and q(T);
``scipy.integrate.quad`` of the spring torque w(q) between q(0) and q(T) (the work the spring does, = the
drop of its energy E = −∫w dq); a 2001-point grid of the spring's range against the joint's effort limit;
the joint formulation against the reduced one (closed form Y* = K⁻¹Z with the charge in Z); the frozen
record of the periodic arm.
"""

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad

from springocp import load_problem, solve_problem
from springocp.model.springs import make_spring_basis
from springocp.problem.multibody_trajectory import describe_spring_energy, spring_energy_mode
from springocp.workflows import multibody_trajectory as mt

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "problems" / "arm_3dof_waypoints.yaml"
DRIVE = ("{motor: {torque_constant: 0.1, resistance: 0.5, no_load_current: 0.05, rotor_inertia: 1.0e-5}, "
         "transmission: {ratio: 50.0, eta_forward: 0.9, eta_backward: 0.85}}")
#: low stop, then a high one: the motion raises the arm by ΔE_gravity ≈ 3.9 J
LIFT = ["trajectory.intervals=24", "constraints.periodic=false",
        "constraints.frame_stops=[{frame: end_effector, position: [0.30, 0.10, 0.20], window: [0.0, 0.5]},"
        " {frame: end_effector, position: [-0.50, -0.40, 0.70], window: [5.5, 6.0]}]"]
ELECTRICAL = ["cost={type: electrical_energy}",
              f"drives={{base_yaw: {DRIVE}, shoulder_pitch: {DRIVE}, elbow_pitch: {DRIVE}}}"]
#: 6 N m: below what the uncharged optimum designs on the shoulder (it presses on any bound)
SPRINGS = ["springs=[{joint: shoulder_pitch, type: hermite, intervals: 4, torque_limit: 6.0},"
           " {joint: elbow_pitch, type: hermite, intervals: 4, torque_limit: 6.0}]"]


def _solve(*extra):
    problem = load_problem(ARM, LIFT + ELECTRICAL + SPRINGS + list(extra))
    return problem, solve_problem(problem)


@pytest.fixture(scope="module")
def charged():
    return _solve()


@pytest.fixture(scope="module")
def free():
    return _solve("constraints.spring_energy=free")


def _gravity_change(problem, result) -> float:
    robot = mt.build_robot(problem)
    model = robot.model
    data = model.createData()
    q = result.arrays["q"]
    return float(pin.computePotentialEnergy(model, data, q[-1]) - pin.computePotentialEnergy(model, data, q[0]))


def _spring(result, name):
    s = result.details["springs"][name]
    basis = make_spring_basis(s["type"], *s["range"], intervals=len(s["nodes"]) - 1)
    return basis, np.asarray(s["parameters"], float)


def test_check_says_which_applies():
    p = load_problem(ARM, LIFT + ELECTRICAL + SPRINGS)
    assert spring_energy_mode(p) == ("charge", 1.0)
    assert "charged" in describe_spring_energy(p)
    assert spring_energy_mode(load_problem(ARM, ELECTRICAL + SPRINGS))[0] == "periodic"  # the file is periodic
    assert spring_energy_mode(load_problem(ARM, LIFT + SPRINGS))[0] == "free"  # ½∫u² prices no energy
    assert describe_spring_energy(load_problem(ARM, LIFT)) == ""  # no designed spring
    weighted = load_problem(ARM, LIFT + SPRINGS + ["constraints.spring_energy=charge",
                                                   "constraints.spring_energy_weight=2.5"])
    assert spring_energy_mode(weighted) == ("charge", 2.5)


def test_uncharged_spring_is_a_battery_charged_one_is_not(charged, free):
    """Charged: J = E_el + ∫w dq ≥ ΔE_gravity (the arm is raised; no energy for free). Free: the springs
    start loaded and the drives pay less than the lift itself (the battery of the issue)."""
    problem, result = charged
    assert result.success, result.status
    lift = _gravity_change(problem, result)
    assert lift > 3.0  # the stops raise the arm
    assert result.objective >= lift
    terms = result.metrics["objective_terms"]
    assert terms["spring_energy"] == pytest.approx(result.metrics["spring_energy"]["charged"], rel=1e-12)
    problem_f, result_f = free
    assert result_f.success, result_f.status
    assert "spring_energy" not in result_f.metrics["objective_terms"]
    assert result_f.metrics["electrical_energy"] < _gravity_change(problem_f, result_f)  # a battery
    assert result_f.metrics["spring_energy"]["change"] < 0  # released over the motion
    assert result.objective > result_f.objective


def test_charged_energy_equals_quadrature_of_the_spring_torque(charged):
    problem, result = charged
    q0, qT = result.arrays["q"][0], result.arrays["q"][-1]
    names = result.metrics["joint_names"]
    report = result.metrics["spring_energy"]
    total = 0.0
    for name in ("shoulder_pitch", "elbow_pitch"):
        basis, y = _spring(result, name)
        j = names.index(name)
        a, b = sorted((q0[j], qT[j]))
        kinks = [n for n in basis.nodes if a < n < b] or None
        work = np.sign(qT[j] - q0[j]) * quad(lambda q, basis=basis, y=y: float(basis.values(y, q)), a, b,
                                             points=kinks, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
        assert report["change_per_spring"][name] == pytest.approx(-work, rel=1e-9, abs=1e-12)
        total += work
    assert abs(total) > 0.5  # the springs do work on this motion
    # what the objective charges: ∫w q̇ dt on the cost's Gauss rule, the same integral
    assert report["charged"] == pytest.approx(total, rel=1e-3)  # measured 2e-5 at 24 intervals


def test_designed_spring_stays_inside_the_effort_limit():
    """The chain's limits.effort of the shoulder (4 N m) is the default torque limit of its spring: on a
    fine grid of the range |w| ≤ 4 N m; with torque_limit: null the same design goes beyond it."""
    effort = ["robot.chain.joints[1].limits.effort=4.0", "robot.chain.joints[2].limits.effort=4.0",
              "springs=[{joint: shoulder_pitch, type: hermite, intervals: 4},"
              " {joint: elbow_pitch, type: hermite, intervals: 4, torque_limit: 6.0}]"]
    problem, limited = _solve(*effort)
    assert limited.success, limited.status
    basis, y = _spring(limited, "shoulder_pitch")
    w = basis.values(y, np.linspace(basis.lo, basis.hi, 2001))
    assert np.abs(w).max() <= 4.0 * (1 + 1e-9)
    entry = limited.details["springs"]["shoulder_pitch"]["torque_limit"]
    assert entry["limit"] == 4.0 and entry["satisfied"]
    _, unlimited = _solve(*effort[:2], "springs=[{joint: shoulder_pitch, type: hermite, intervals: 4, "
                                        "torque_limit: null}, {joint: elbow_pitch, type: hermite, intervals: 4, "
                                        "torque_limit: 6.0}]")
    basis_u, y_u = _spring(unlimited, "shoulder_pitch")
    assert np.abs(basis_u.values(y_u, np.linspace(basis_u.lo, basis_u.hi, 2001))).max() > 4.0 * 1.05
    assert limited.objective >= unlimited.objective * (1 - 1e-9)


EFFORT_CHARGED = ["constraints.spring_energy=charge", "constraints.spring_energy_weight=2.0",
                  "springs=[{joint: shoulder_pitch, type: hermite, intervals: 4, curvature_weight: 0.01, "
                  "torque_limit: 5.0}, {joint: elbow_pitch, type: hermite, intervals: 4, curvature_weight: 0.01}]"]


@pytest.mark.parametrize("derivatives", ["structured", "graph"])
def test_joint_and_reduced_agree_with_the_charge(derivatives):
    """½∫Σu²dt + 2·∫w dq: the charge enters Z of the closed form (eq. 44), the torque limit its rows."""
    extra = LIFT + EFFORT_CHARGED + [f"solver.derivatives={derivatives}"]
    joint_problem = load_problem(ARM, extra + ["formulation=joint"])
    joint = solve_problem(joint_problem)
    assert joint.success, joint.status
    assert joint.metrics["objective_terms"]["spring_energy"] != 0.0
    reduced_problem = load_problem(ARM, extra + ["formulation=reduced"])
    reduced = mt.run(reduced_problem, warm_start=joint)
    assert reduced.success, reduced.status
    assert reduced.objective == pytest.approx(joint.objective, rel=1e-6)
    for name in ("shoulder_pitch", "elbow_pitch"):
        a, b = (np.asarray(r.details["springs"][name]["parameters"]) for r in (joint, reduced))
        assert np.abs(a - b).max() <= 1e-4 * max(1.0, np.abs(a).max())


def test_charge_moves_the_effort_optimum():
    """The same effort problem without the charge (auto: the torque-squared cost prices no energy) is
    cheaper in ½∫u²dt: the charge is what makes the springs stop lifting for free."""
    free = solve_problem(load_problem(ARM, LIFT + EFFORT_CHARGED[2:]))
    charged = solve_problem(load_problem(ARM, LIFT + EFFORT_CHARGED))
    assert free.success and charged.success
    assert free.metrics["spring_energy"]["mode"] == "free"
    assert free.metrics["cost_actuator"] < charged.metrics["cost_actuator"]


@pytest.mark.parametrize("record", ["arm_3dof_waypoints__joint", "schmit_okada_2013_3dof__reduced_coarse"])
def test_periodic_problems_unchanged(record):
    """Periodic files (auto: periodic, nothing charged; the Schmit & Okada arm with its three springs, whose
    chain has no effort limits) reach their frozen records to 1e-9."""
    rec = json.loads((ROOT / "tests" / "records" / f"{record}.json").read_text())
    problem = load_problem(ROOT / rec["file"], rec["overrides"])
    result = solve_problem(problem)
    assert result.objective == pytest.approx(rec["objective"], rel=1e-9)
    assert result.metrics["spring_energy"]["mode"] in ("none", "periodic")
    assert "spring_energy" not in result.metrics["objective_terms"]


@pytest.mark.parametrize("derivatives", ["structured", "graph"])
def test_equal_spring_energy_at_both_ends(derivatives):
    """constraints.spring_energy: equal, E_s(q(T)) = E_s(q(0)) per spring (a row linear in its parameters),
    checked by quadrature of w between the ends."""
    problem, result = _solve("constraints.spring_energy=equal", f"solver.derivatives={derivatives}")
    assert result.success, result.status
    q0, qT = result.arrays["q"][0], result.arrays["q"][-1]
    names = result.metrics["joint_names"]
    for name in ("shoulder_pitch", "elbow_pitch"):
        basis, y = _spring(result, name)
        j = names.index(name)
        a, b = sorted((q0[j], qT[j]))
        work = quad(lambda q, basis=basis, y=y: float(basis.values(y, q)), a, b, epsabs=1e-13, limit=200)[0]
        assert abs(work) <= 1e-7 * max(1.0, np.abs(y).max())
    assert result.objective >= _gravity_change(problem, result)


def test_refusals_are_keyed():
    from springocp.problem.errors import ProblemError

    with pytest.raises(ProblemError) as exc:
        load_problem(ARM, LIFT + SPRINGS + ["constraints.spring_energy=charge"])
    assert exc.value.path == "constraints.spring_energy_weight"
    with pytest.raises(ProblemError) as exc:
        load_problem(ARM, LIFT + SPRINGS + ["constraints.spring_energy=equal", "formulation=reduced"])
    assert exc.value.path == "constraints.spring_energy"


def test_a_written_charged_result_verifies_from_its_folder(charged, tmp_path):
    """``springocp verify DIR`` re-computes the objective by the NLP's arithmetic, the charge of the springs'
    energy included (price·Σ_k ω_k w(q_k) q̇_k on the cost's rule): it used to leave the charge out and
    refuse every charged result (recomputed_objective 0.8 off here; found on the Panda, 0.219)."""
    from springocp.cli import main
    from springocp.workflows import recompute

    problem, result = charged
    assert result.metrics["objective_terms"]["spring_energy"] > 1.0  # the charge matters here
    checks = recompute(problem, result)
    assert checks["recomputed_objective"]["passed"], checks["recomputed_objective"]
    result.write(tmp_path / "charged", figures=False)
    assert main(["verify", str(tmp_path / "charged")]) == 0
