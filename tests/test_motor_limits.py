"""Motor speed and torque limits from the drive (issue 23 item 4, docs/motor_limits.md).

Independent references: the closed form of a velocity-limited rest-to-rest motion (as
tests/test_robot_limits.py), the cubic Hermite formulas written out in tests/test_robot_limits.py for the
re-sampling, ``pinocchio.rnea`` for the joint torques, the motor torque T_m = τ/(C n) of van der Spaa et
al. 2019 eq. (6) written out here by hand (with the drive's smoothing of σ(τ q̇)), Gauss–Legendre nodes
from NumPy and a composite Simpson rule of our own for ∫T_m² dt.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
import yaml
from test_robot_limits import hermite_motion

from springocp import solve_problem
from springocp.model.drives import DCMotor, Drive, Transmission
from springocp.problem import validate_problem
from springocp.workflows import multibody_trajectory as mt

ROOT = Path(__file__).resolve().parents[1]
N_RATIO, ETA, ETA_B, DELTA = 10.0, 0.8, 0.7, 0.01
J_LINK, J_ROTOR = 0.1, 1e-4
J = J_LINK + J_ROTOR * N_RATIO**2  # the link's inertia about z plus the reflected rotor (armature)
D, T = 1.0, 1.0


def motor_torque_by_hand(u, qd, n=N_RATIO, eta=ETA, eta_b=ETA_B, delta=DELTA):
    """T_m = u/(C n), eq. (6): 1/C = 1/η motoring (u q̇ > 0), η' generating, the switch smoothed as the drive
    prices it: 1/C = (1/η + η')/2 + (1/η − η')/2 · s, s = (u q̇)/√((u q̇)² + δ²)."""
    p = u * qd
    s = p / np.sqrt(p**2 + delta**2)
    return u * ((1 / eta + eta_b) / 2 + (1 / eta - eta_b) / 2 * s) / n


def link(motor: dict | None = None, intervals: int = 8) -> dict:
    """A 1-DOF link rotating about the vertical (no gravity torque), rest to rest over D = 1 rad in T = 1 s,
    min ½∫u²dt, a DC drive n = 10, η = 0.8 / η' = 0.7 (8 intervals: the speed-limited optimum's junction
    τ = 0.25 s is a node)."""
    return {
        "kind": "multibody_trajectory", "name": "link",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "a", "type": "revolute", "axis": [0, 0, 1],
             "body": {"mass": 1.0, "inertia": [J_LINK, J_LINK, J_LINK]}}]}},
        "horizon": T, "trajectory": {"intervals": intervals, "quadrature_points": 3},
        "drives": {"a": {"motor": {"torque_constant": 0.05, "resistance": 0.5, "rotor_inertia": J_ROTOR,
                                   **(motor or {})},
                         "transmission": {"ratio": N_RATIO, "eta_forward": ETA, "eta_backward": ETA_B},
                         "power_smoothing": DELTA}},
        "constraints": {"initial_state": {"q": [0.0], "qd": [0.0]}, "final_state": {"q": [D], "qd": [0.0]}},
    }


def _nodes(result):
    return (np.asarray(result.details[k]) for k in ("node_positions", "node_scaled_velocities"))


@pytest.fixture(scope="module")
def unlimited():
    result = solve_problem(validate_problem(link()))
    assert result.success
    return result


# --- the model ----------------------------------------------------------------------------------------------
def test_limit_expressions_are_eq6_for_numpy_and_casadi():
    drive = Drive(DCMotor(0.05, 0.5, 0.1, 0.0, speed_max=300.0, torque_max=0.4, torque_rms_max=0.2),
                  Transmission(N_RATIO, ETA, ETA_B), power_smoothing=DELTA)
    rng = np.random.default_rng(0)
    u, qd = rng.normal(size=50) * 3, rng.normal(size=50) * 2
    rows = {name: (e, lo, hi) for name, e, lo, hi in drive.limit_expressions(u, qd)}
    np.testing.assert_allclose(rows["motor_speed"][0], N_RATIO * qd, rtol=1e-15)
    np.testing.assert_allclose(rows["motor_torque"][0], motor_torque_by_hand(u, qd), rtol=1e-14)
    assert rows["motor_speed"][1:] == (-300.0, 300.0) and rows["motor_torque"][1:] == (-0.4, 0.4)
    su, sq = ca.SX.sym("u"), ca.SX.sym("qd")
    f = ca.Function("f", [su, sq], [e for _, e, _, _ in drive.limit_expressions(su, sq)])
    for k in range(5):
        sym = [float(v) for v in f(u[k], qd[k])]
        assert sym == pytest.approx([N_RATIO * qd[k], motor_torque_by_hand(u[k], qd[k])], rel=1e-14)
    assert drive.joint_speed_limit() == 30.0 and drive.rms_bound(2.0) == pytest.approx(2.0 * 0.04)
    assert [n for n, *_ in drive.limit_expressions(u, qd, ("torque",))] == ["motor_torque"]
    free = Drive(DCMotor(0.05, 0.5), Transmission(N_RATIO))
    assert free.limit_expressions(u, qd) == [] and np.isinf(free.joint_speed_limit()) and not free.has_limits


def test_limits_default_to_none_and_survive_the_system_round_trip():
    """A drive without limits has none (every earlier file unchanged); the multibody preset's limits reach
    ``kind: system`` (hermite_time) and come back (``expand`` / ``trajectory_problem``)."""
    from springocp.workflows.system import trajectory_problem

    plain = validate_problem(link()).drives["a"].motor
    assert (plain.speed_max, plain.torque_max, plain.torque_rms_max) == (None, None, None) and plain.limits() == {}
    problem = validate_problem(link({"speed_max": 12.0, "torque_rms_max": 0.05}))
    back = trajectory_problem(validate_problem(problem.expand()))
    assert back.drives["a"].motor.limits() == {"speed_max": 12.0, "torque_rms_max": 0.05}
    drive = mt.drive_model(back.drives["a"])
    assert (drive.motor.speed_max, drive.motor.torque_max, drive.motor.torque_rms_max) == (12.0, None, 0.05)


# --- Hermite time: speed --------------------------------------------------------------------------------------
def test_speed_limit_binds_and_matches_the_closed_form(unlimited):
    """|n q̇| ≤ ω_max with ω_max/n = L = 1.2 rad/s < 1.5 D/T: the optimum accelerates to L on [0, τ],
    τ = 3(LT − D)/(2L) = 0.25 s, cruises and brakes (tests/test_robot_limits.py's closed form),
    C* = ½J²·8L²/(3τ); unlimited, C = 6J²D²/T³ with the peak 1.5 D/T."""
    L = 1.2
    tau = 3 * (L * T - D) / (2 * L)
    expected = 0.5 * J**2 * 8 * L**2 / (3 * tau)
    assert unlimited.objective == pytest.approx(6 * J**2 * D**2 / T**3, rel=1e-9)
    limited = solve_problem(validate_problem(link({"speed_max": L * N_RATIO})))
    assert limited.success
    _, _, qd, _ = hermite_motion(*_nodes(limited), T, 200)
    peak = np.abs(N_RATIO * qd).max()
    assert peak == pytest.approx(L * N_RATIO, rel=1e-6) and peak <= L * N_RATIO * (1 + 1e-6)
    assert limited.objective == pytest.approx(expected, rel=1e-6)
    assert limited.objective > unlimited.objective * 1.2
    assert limited.details["limits"]["velocity_limit"] == [pytest.approx(L)]
    assert limited.details["limits"]["motor"]["a"]["peak_speed"] == pytest.approx(L * N_RATIO, rel=1e-6)
    loose = solve_problem(validate_problem(link({"speed_max": 100.0})))
    assert loose.success and loose.objective == pytest.approx(unlimited.objective, rel=1e-8)


# --- Hermite time: peak torque ------------------------------------------------------------------------------
def _peak_motor_torque(result):
    _, _, qd, qdd = hermite_motion(*_nodes(result), T, 400)
    u = J * qdd[0]  # about the vertical axis: no gravity torque, no velocity product terms for one joint
    return np.abs(motor_torque_by_hand(u, qd[0])).max()


def test_torque_limit_binds_on_the_whole_motion(unlimited):
    """|T_m| ≤ T_peak below the unlimited optimum's peak (T_m re-computed by hand from u = J q̈ on a
    400-per-interval re-sampling): the limit holds to 1e-6 between the samples (the peak is near the rest
    nodes, where no Gauss point is: the refinement adds check points) and is active; the objective rises.
    With a loose limit the optimum is the unlimited one to 1e-8."""
    free_peak = _peak_motor_torque(unlimited)
    # u peaks at the rest nodes, 6JD/T², where σ(u q̇) = 0 (1/C the mean of 1/η and η'); just off them the
    # drive is motoring (1/C → 1/η): the peak lies between the two
    u_peak = 6 * J * D / T**2
    assert u_peak * (1 / ETA + ETA_B) / 2 / N_RATIO < free_peak < u_peak / ETA / N_RATIO
    limit = 0.85 * free_peak
    limited = solve_problem(validate_problem(link({"torque_max": limit})))
    assert limited.success
    peak = _peak_motor_torque(limited)
    assert peak <= limit * (1 + 1e-6) and peak >= limit * (1 - 1e-4)
    assert limited.details["limits"]["refinement_rounds"] >= 1
    assert limited.details["limits"]["motor"]["check_points"]
    assert limited.objective > unlimited.objective * (1 + 1e-4)
    loose = solve_problem(validate_problem(link({"torque_max": 10 * free_peak})))
    assert loose.success and loose.objective == pytest.approx(unlimited.objective, rel=1e-8)


# --- Hermite time: RMS torque -------------------------------------------------------------------------------
def arm(motor_b: dict | None = None, points: int = 4) -> dict:
    """A planar 2-link arm (vertical axes), rest to rest, effort weights (1, 0.01): the elbow's effort is
    cheap, so an RMS limit on its motor moves work to the shoulder."""
    body = {"mass": 1.0, "com": [0.25, 0, 0], "inertia": [0.01, 0.01, 0.01]}

    def drive(extra):
        return {"motor": {"torque_constant": 0.05, "resistance": 0.5, **(extra or {})},
                "transmission": {"ratio": N_RATIO, "eta_forward": 0.9, "eta_backward": 0.8},
                "power_smoothing": DELTA}
    return {
        "kind": "multibody_trajectory", "name": "arm",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "a", "type": "revolute", "axis": [0, 0, 1], "body": body},
            {"name": "b", "type": "revolute", "axis": [0, 0, 1], "placement": {"xyz": [0.5, 0, 0]}, "body": body}]}},
        "horizon": T, "trajectory": {"intervals": 10, "quadrature_points": points},
        "cost": {"weights": [1.0, 0.01]}, "drives": {"a": drive(None), "b": drive(motor_b)},
        "constraints": {"initial_state": {"q": [0.0, 0.0], "qd": [0.0, 0.0]},
                        "final_state": {"q": [1.0, 1.0], "qd": [0.0, 0.0]}},
    }


def _elbow_motor_torque(problem, result, t):
    """T_m of the elbow at times t: q, q̇, q̈ from the Hermite formulas, u by pinocchio.rnea, eq. (6) by hand."""
    x, v = _nodes(result)
    N = x.shape[1] - 1
    dt = T / N
    k = np.minimum((t / dt).astype(int), N - 1)
    s = t / dt - k
    h = [(2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2),
         (6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s),
         (12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2)]
    q, qd, qdd = (x[:, k] * a + v[:, k] * b + x[:, k + 1] * c + v[:, k + 1] * e for a, b, c, e in h)
    qd, qdd = qd / dt, qdd / dt**2
    model = mt.build_robot(problem).model
    data = model.createData()
    u = np.array([pin.rnea(model, data, q[:, m], qd[:, m], qdd[:, m]) for m in range(t.size)]).T
    return motor_torque_by_hand(u[1], qd[1], eta=0.9, eta_b=0.8)


def test_rms_limit_holds_on_the_gauss_rule_and_by_our_own_quadrature():
    """∫T_m² dt ≤ T·T_cont² on the elbow: the unlimited optimum's RMS (our Gauss–Legendre rule, NumPy's
    nodes) is 0.2255 N m; limited to 0.17 the constraint is active on the cost's 4-point rule to 1e-7 and
    within 1e-3 by a composite Simpson rule on 200 sub-intervals per interval; the objective rises; a loose
    limit reproduces the unlimited optimum to 1e-8."""
    gx, gw = np.polynomial.legendre.leggauss(4)
    dt = T / 10
    tg = (np.arange(10)[:, None] * dt + dt * (gx[None, :] + 1) / 2).ravel()
    wg = np.tile(gw * dt / 2, 10)
    ts = np.linspace(0.0, T, 10 * 200 + 1)
    ws = np.full(ts.size, 2.0)
    ws[1:-1:2], ws[0], ws[-1] = 4.0, 1.0, 1.0
    ws *= (ts[1] - ts[0]) / 3

    def rms(problem, result):
        gauss = np.sqrt(np.sum(wg * _elbow_motor_torque(problem, result, tg) ** 2) / T)
        simpson = np.sqrt(np.sum(ws * _elbow_motor_torque(problem, result, ts) ** 2) / T)
        return gauss, simpson

    free_problem = validate_problem(arm())
    free = solve_problem(free_problem)
    assert free.success
    free_rms = rms(free_problem, free)
    assert free_rms[0] == pytest.approx(0.2255, rel=1e-3) and free_rms[1] == pytest.approx(free_rms[0], rel=1e-3)
    limit = 0.17
    problem = validate_problem(arm({"torque_rms_max": limit}))
    limited = solve_problem(problem)
    assert limited.success
    gauss, simpson = rms(problem, limited)
    assert gauss == pytest.approx(limit, rel=1e-7)
    assert simpson == pytest.approx(limit, rel=1e-3)
    assert limited.details["limits"]["motor"]["b"]["rms_torque"] == pytest.approx(limit, rel=1e-7)
    assert limited.objective > free.objective * 1.05
    loose = solve_problem(validate_problem(arm({"torque_rms_max": 1.0})))
    assert loose.success and loose.objective == pytest.approx(free.objective, rel=1e-8)


# --- the stage-wise path builds the same NLP ------------------------------------------------------------------
LIMITED = ("{motor: {torque_constant: 0.13, resistance: 0.4, no_load_current: 0.25, speed_max: 60.0, "
           "torque_max: 0.3, torque_rms_max: 0.1}, transmission: {ratio: 50.0, eta_forward: 0.8, eta_backward: 0.7}}")
PEAK = "{motor: {torque_constant: 0.13, resistance: 0.4, torque_max: 0.5}, transmission: {ratio: 50.0}}"


@pytest.mark.parametrize("extra", [
    [f"drives={{joint1: {LIMITED}, joint3: {PEAK}}}"],
    ["cost.type=electrical_energy", f"drives={{joint1: {LIMITED}, joint2: {PEAK}, joint3: {PEAK}}}"],
])
def test_structured_path_builds_the_same_nlp(extra):
    from test_structured_derivatives import COARSE, _assert_same_derivatives, _assert_same_nlp, _both

    checks = mt.CheckPoints(velocity=[np.array([0.3, 2.5])], torque=[np.array([0.0, 3.3])],
                            motor_torque=[np.array([0.0, 3.3, 12.1, 20.0])])
    graph, stage = _both(COARSE + extra + ["constraints.continuous_limits=true"], checks)
    names = list(graph.g_blocks)
    for block in ("path_motor_torques", "motor_torque_squared", "motor_torque_rms", "check_motor_torques_0"):
        assert block in names
    assert "motor_rms_share" in graph.x_blocks
    _assert_same_nlp(graph, stage)
    _assert_same_derivatives(graph, stage, points=1)


def test_reduced_with_a_motor_torque_limit_takes_the_graph_path():
    from springocp.workflows.hermite_stages import structured_support

    problem = validate_problem(link({"torque_max": 0.07}))
    assert structured_support(problem, "joint") == ""
    assert "not affine" in structured_support(problem, "reduced")
    assert structured_support(validate_problem(link({"speed_max": 12.0})), "reduced") == ""


# --- collocation and switching times ---------------------------------------------------------------------------
def rigid_system(drive_motor: dict, method: str = "collocation") -> dict:
    return {
        "kind": "system", "name": "rigid",
        "robot": {"gravity": [0, 0, -9.81], "chain": {"joints": [
            {"name": "a", "type": "revolute", "axis": [0, 0, 1],
             "body": {"mass": 1.0, "inertia": [J_LINK, J_LINK, J_LINK]}}]}},
        "actuation": [{"joint": "a", "actuator": {"model": "torque_source", "torque_max": 5.0},
                       "drive": {"motor": {"torque_constant": 0.05, "resistance": 0.5, **drive_motor},
                                 "transmission": {"ratio": N_RATIO}}}],
        "phases": [{"duration": {"final_time": 1.0}}],
        "cost": [{"term": "final_joint_speed", "joint": "a"}],
        "transcription": {"method": method, method: {"intervals": 20} if method == "collocation" else {}},
    }


def test_collocation_folds_a_rigid_joints_speed_limit_into_its_velocity_limit():
    from springocp.workflows.system import build_system

    system = build_system(validate_problem(rigid_system({"speed_max": 12.0})))
    assert system.velocity_limits.tolist() == [pytest.approx(1.2)]
    assert build_system(validate_problem(rigid_system({}))).velocity_limits is None


def test_max_final_speed_of_a_rigid_link_stops_at_the_motor_speed():
    """Collocation, max q̇(T) from rest with |u| ≤ 5 N m (unlimited: 5 T/J = 50 rad/s): with ω_max = 12 rad/s
    at n = 10 the link ends at ω_max/n = 1.2 rad/s, |n q̇| at the limit and never above it."""
    result = solve_problem(validate_problem(rigid_system({"speed_max": 12.0})))
    assert result.success, result.status
    qd = np.asarray(result.arrays["link_velocity"])
    assert np.abs(qd).max() * N_RATIO <= 12.0 * (1 + 1e-6)
    assert abs(result.objective) == pytest.approx(1.2, rel=1e-6)
    assert result.details["robot_limits"]["velocity"] == [pytest.approx(1.2)]


def _check(tmp_path, capsys, data: dict, *sets: str) -> tuple[int, str]:
    """``springocp check FILE [--set ...]``: exit status and its one-line message."""
    from springocp.cli import main

    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    code = main(["check", str(path), *[a for s in sets for a in ("--set", s)]])
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) <= 1 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("data, key", [
    (rigid_system({"torque_rms_max": 0.1}), "actuation[0].drive.motor.torque_rms_max"),
    ({**link({"speed_max": 12.0}), "trajectory": {"intervals": 8, "fixed": True},
      "springs": [{"joint": "a", "type": "linear", "range": [-1.0, 2.0]}]}, "drives.a.motor.speed_max"),
])
def test_limits_that_cannot_apply_are_refused_by_key(tmp_path, capsys, data, key):
    code, err = _check(tmp_path, capsys, data)
    assert code == 2 and err.startswith(f"springocp: {key}: "), err


def test_collocation_holds_a_rigid_joints_motor_torque():
    """Collocation, max q̇(T) from rest, the motor's peak torque 0.2 N m at n = 10 (η = 1): the link torque is
    bounded by n·T_max = 2 N m (tighter than the actuator's 5), so q̇(T) = 2 N m · 1 s / J = 20 rad/s, J = 0.1
    the link's inertia about its axis (closed form: bang at the bound throughout)."""
    result = solve_problem(validate_problem(rigid_system({"torque_max": 0.2})))
    assert result.success, result.status
    assert abs(result.objective) == pytest.approx(2.0 * 1.0 / J_LINK, rel=1e-6)


@pytest.mark.slow
def test_a_series_joints_motor_speed_holds_under_collocation():
    """The two-link SEA throw (40 intervals) with the elbow's motor speed |θ̇| ≤ 3.2 rad/s (a DC drive at ratio 1):
    unlimited, the PT2's θ̇ state overshoots its 3 rad/s command to 4.2 rad/s; limited, it stays within 3.2 at
    every node (the between-node refinement may hold it just inside), the limit is active, and the throw is
    slower than the same grid's unlimited one."""
    from springocp import load_problem
    from springocp.workflows import system as sw

    throw = ROOT / "problems" / "two_link_sea_throw.yaml"
    drive = "{motor: {torque_constant: 0.1, resistance: 1.0, speed_max: 3.2}, transmission: {ratio: 1.0}}"
    peaks, objectives = [], []
    for sets in ([], [f"actuation[1].drive={drive}"]):
        problem = load_problem(throw, ["transcription.collocation.intervals=40", *sets])
        system = sw.build_system(problem)
        result = solve_problem(problem)
        assert result.success, result.status
        peaks.append(np.abs(np.asarray(result.arrays["states"])[system.index("elbow.theta_dot")]).max())
        objectives.append(result.objective)
    assert "motor_speed_limit_elbow" in [c.name for c in system.path_constraints]
    assert peaks[0] > 4.0  # the limit would bind
    assert 3.15 < peaks[1] <= 3.2 * (1 + 1e-7)
    assert abs(objectives[1]) < abs(objectives[0]) - 1e-3  # maximizing the hand speed: the limit costs speed
