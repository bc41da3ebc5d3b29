"""Issue 23's acceptance check on the Panda: problems/panda_pick_and_place_springs.yaml.

The Franka Emika Panda (problems/robots/panda_arm.urdf) picks low, lifts and places higher up, not
periodic, Hermite parallel springs on panda_joint2 and panda_joint4, DC drives on all seven joints,
minimum electrical energy. The issue measured the uncharged optimum at −29.4 J for a motion raising the
arm by 15 J, its joint-2 spring designed to −114 N m against an 87 N m effort limit. Acceptance: with the
charge (``constraints.spring_energy: auto``, the file's default) the drives' input plus the energy the
springs gave covers the potential-energy rise, and every spring stays inside its joint's effort limit.

Independent references: the gravity potential by ``pinocchio.computePotentialEnergy`` on a model built
here from the URDF (not springocp's); the effort limits read from the URDF's ``<limit effort>`` with
ElementTree; the springs' torque rebuilt here as a cubic Hermite spline (``scipy``) from the reported
nodes and parameters p = [f_j, s_j Δq], on 4001 points of each spring's range and along the motion.

Every solve takes about a minute on one core (measured 50–70 s): all solving tests are ``slow``.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicHermiteSpline

from springocp import load_problem, solve_problem
from springocp.cli import main
from springocp.formats.urdf import read_urdf
from springocp.problem.multibody_trajectory import spring_energy_mode

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "panda_pick_and_place_springs.yaml"
URDF = ROOT / "problems" / "robots" / "panda_arm.urdf"
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
SPRUNG = ("panda_joint2", "panda_joint4")
#: the uncharged solve with the file's auto ranges refits joint 2's range three times down to its lower
#: joint limit (2852 iterations, 8 min; measured −39.91 J); given that range at once it takes 512
#: iterations, 70 s, and reaches the same battery (−40.29 J)
FREE = ["constraints.spring_energy=free", "springs[0].range=limits"]


def _efforts() -> dict[str, float]:
    root = ET.parse(URDF).getroot()
    return {j.get("name"): float(j.find("limit").get("effort")) for j in root.findall("joint")
            if j.get("type") == "revolute"}


def _gravity_change(result) -> float:
    """ΔE_gravity = PE(q(T)) − PE(q(0)) on Pinocchio's model of the URDF itself (gravity −9.81 z)."""
    model = pin.buildModelFromUrdf(str(URDF))
    assert list(model.names)[1:] == JOINTS == result.metrics["joint_names"]
    data = model.createData()
    q = result.arrays["q"]
    return float(pin.computePotentialEnergy(model, data, q[-1]) - pin.computePotentialEnergy(model, data, q[0]))


def _spring(result, name) -> CubicHermiteSpline:
    s = result.details["springs"][name]
    nodes, p = np.asarray(s["nodes"], float), np.asarray(s["parameters"], float)
    h = np.diff(nodes)
    assert np.allclose(h, h[0]) and p.size == 2 * nodes.size
    return CubicHermiteSpline(nodes, p[0::2], p[1::2] / h[0])


def _solve(overrides):
    problem = load_problem(FILE, overrides)
    result = solve_problem(problem)
    assert result.success, result.status
    assert result.verified, result.verification
    return problem, result


@pytest.fixture(scope="module")
def charged():
    return _solve([])


@pytest.fixture(scope="module")
def free():
    return _solve(FREE)


@pytest.fixture(scope="module")
def bare():
    return _solve(["springs=[]"])


def test_file_is_the_charged_battery_case():
    problem = load_problem(FILE)
    assert problem.constraints.periodic is False
    assert problem.cost.type == "electrical_energy" and sorted(problem.drives) == JOINTS
    assert [s.joint for s in problem.springs] == list(SPRUNG)
    assert spring_energy_mode(problem) == ("charge", 1.0)  # auto: an energy cost on a non-periodic motion
    assert spring_energy_mode(load_problem(FILE, FREE))[0] == "free"
    urdf = read_urdf(URDF)  # the shipped copy: no mimic joint left, the seven arm joints
    assert urdf.mimic == [] and list(urdf.limits) == JOINTS
    assert _efforts() == {**dict.fromkeys(JOINTS[:4], 87.0), **dict.fromkeys(JOINTS[4:], 12.0)}


@pytest.mark.slow
def test_charged_optimum_pays_for_the_lift(charged):
    """Electrical input + the spring energy charged ≥ ΔE_gravity: the motion starts and ends at rest, so
    their difference is the losses (≥ the copper loss alone)."""
    _, result = charged
    m = result.metrics
    lift = _gravity_change(result)
    assert lift > 20.0  # measured 28.09 J: the stops raise the arm
    report = m["spring_energy"]
    assert report["mode"] == "charge" and report["price"] == 1.0
    charged_j = report["charged"]
    assert m["objective_terms"]["spring_energy"] == pytest.approx(charged_j, rel=1e-12)
    assert charged_j == pytest.approx(-report["change"], rel=1e-4)  # the rule's ∫w q̇ dt vs the exact ΔE
    tolerance = 1e-3 * lift
    for electrical in (m["electrical_energy"], m["electrical_energy_exact"]):  # smoothed (the NLP's), exact
        assert electrical + charged_j >= lift - tolerance
        assert electrical + charged_j - lift >= 0.9 * m["joule_heat"]  # measured 17.2 J ≥ 2.56 J copper loss
    assert result.objective >= lift - tolerance


@pytest.mark.slow
def test_charged_springs_stay_inside_the_effort_limit(charged):
    _, result = charged
    efforts = _efforts()
    q = result.arrays["q"]
    names = result.metrics["joint_names"]
    for name in SPRUNG:
        j = names.index(name)
        w = _spring(result, name)
        # the rebuilt spline is the reported spring: its samples in arrays.npz and along the motion
        qs, ws = result.arrays[f"spring_{name}_q"], result.arrays[f"spring_{name}_w"]
        assert np.abs(w(qs) - ws).max() <= 1e-9 * max(1.0, np.abs(ws).max())
        assert np.abs(w(q[:, j]) - result.arrays["w"][:, j]).max() <= 1e-9 * max(1.0, np.abs(ws).max())
        lo, hi = result.details["springs"][name]["range"]
        assert lo <= q[:, j].min() and q[:, j].max() <= hi  # the motion stays inside the spring's range
        peak_motion = np.abs(w(np.linspace(q[:, j].min(), q[:, j].max(), 4001))).max()
        peak_range = np.abs(w(np.linspace(lo, hi, 4001))).max()
        assert peak_motion <= peak_range <= efforts[name] * (1 + 1e-6)  # measured 36.0 (joint 2), 22.8 N m
        entry = result.details["springs"][name]["torque_limit"]
        assert entry["limit"] == efforts[name] and entry["satisfied"]
        assert entry["peak_abs_torque"] == pytest.approx(peak_range, rel=1e-6)


@pytest.mark.slow
def test_uncharged_spring_is_the_battery(charged, free):
    """spring_energy: free is the issue's battery: the drives pay less than the lift (less than nothing
    here) and the springs release what they were designed to hold; the charged optimum's test above
    would fail on it. The torque limit holds even so (the spring presses on 87 N m)."""
    _, result = free
    m = result.metrics
    lift = _gravity_change(result)
    assert "spring_energy" not in m["objective_terms"] and m["spring_energy"]["charged"] == 0.0
    assert result.objective < lift  # measured −40.29 J for a 43.9 J lift
    assert m["electrical_energy"] < 0 and m["electrical_energy_exact"] < 0  # the motors regenerate
    assert m["spring_energy"]["change"] < -lift  # measured −167 J released
    assert result.objective < charged[1].objective
    efforts = _efforts()
    for name in SPRUNG:
        w = _spring(result, name)
        lo, hi = result.details["springs"][name]["range"]
        assert np.abs(w(np.linspace(lo, hi, 4001))).max() <= efforts[name] * (1 + 1e-6)


@pytest.mark.slow
def test_springs_lower_the_charged_cost(charged, bare):
    """Without springs the same stops cost more than the charged springed optimum (measured 53.64 J
    against 45.31 J); the rigid arm too pays at least its own lift."""
    _, rigid = bare
    assert rigid.metrics["spring_energy"]["mode"] == "none"
    assert rigid.objective >= _gravity_change(rigid) - 1e-3 * abs(rigid.objective)
    assert rigid.objective >= charged[1].objective - 1e-3 * abs(rigid.objective)


@pytest.mark.slow
def test_saved_charged_result_verifies(charged, tmp_path):
    """``springocp verify DIR`` on the written charged result (the solve itself verifies, exit 0); the
    re-computation used to leave out the spring_energy charge (0.219 relative here, 9.94 of 45.31)."""
    _, result = charged
    result.write(tmp_path / "charged", figures=False)
    assert main(["verify", str(tmp_path / "charged")]) == 0
