"""Tests written against the surviving mutants of the core modules (issue 11 item 3, docs/testing.md
"Mutation testing"). Each compares with something computed here, independently of the code under test:

- ``spring_elimination``: the spring QP min ½yᵀAy − Zᵀy s.t. Θᵀy + D ≤ 0 (eqs. 70, 80–88 of Schmit &
  Okada 2013) against SciPy's SLSQP solved here from another start, with the multipliers η from a
  least-squares fit of the stationarity condition A y − Z + Θ η = 0 on the reference's active
  constraints; every route (enumeration, qrqp, the SLSQP fallback) returns (y, η, active mask) of that
  solution. Hand-worked one-constraint QPs pin the tolerance semantics and the KKT predicate.
- ``drives``: eqs. (6)–(7) of van der Spaa et al. 2019 written out here with the smoothed switches
  σ_δ(x) = x/√(x² + δ²), the exact ones with their ``zero_tol``, NumPy and CasADi alike.

Budget: well under 20 s (fixed seeds, no Hypothesis).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import linprog, minimize

from springocp.transcription import spring_elimination as se
from springocp.transcription.spring_elimination import (
    InfeasibleStiffnessConstraints,
    _satisfies_kkt,
    _slsqp_spring_qp,
    closed_form_spring,
    spring_qp_active_set,
)


# --- the spring QP: an independent reference ----------------------------------------------------------
def _random_qp(seed: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(n, n))
    A = B @ B.T + 0.5 * np.eye(n)
    Z = rng.normal(size=n) * 3
    Theta = rng.normal(size=(n, m))
    D = rng.normal(size=m) - 0.5
    return A, Z, Theta, D


def _feasible(Theta, D) -> bool:
    n = Theta.shape[0]
    return linprog(np.zeros(n), A_ub=Theta.T, b_ub=-D - 1e-3, bounds=[(None, None)] * n).status == 0


def _reference(A, Z, Theta, D):
    """y by SLSQP (from y = 0, tight tolerance), η by least squares of A y − Z + Θ_act η_act = 0 on the
    constraints SLSQP leaves active; returns (y, η, active, ambiguous) where ``ambiguous`` marks
    constraints active with a vanishing multiplier (no mask to compare there)."""
    n, m = Theta.shape
    res = minimize(lambda y: 0.5 * y @ A @ y - Z @ y, np.zeros(n), jac=lambda y: A @ y - Z, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda y: -(Theta.T @ y + D), "jac": lambda y: -Theta.T}],
                   options={"ftol": 1e-15, "maxiter": 2000})
    y = res.x
    slack = Theta.T @ y + D
    on = slack > -1e-6
    eta = np.zeros(m)
    if on.any():
        eta[on] = np.linalg.lstsq(Theta[:, on], Z - A @ y, rcond=None)[0]
    ambiguous = on & (np.abs(eta) < 1e-4)
    return y, eta, on & ~ambiguous, ambiguous


def _assert_matches_reference(result, ref, scale: float):
    y, eta, active = result
    y_ref, eta_ref, active_ref, ambiguous = ref
    m = eta_ref.size
    assert y.shape == y_ref.shape and eta.shape == (m,) and active.shape == (m,) and active.dtype == bool
    np.testing.assert_allclose(y, y_ref, atol=1e-5 * scale)
    np.testing.assert_allclose(eta, eta_ref, atol=1e-4 * scale)
    np.testing.assert_array_equal(active[~ambiguous], active_ref[~ambiguous])


CASES = [(seed, n, m) for seed, (n, m) in enumerate([(2, 1), (2, 3), (3, 2), (3, 4), (4, 5), (5, 3), (2, 5),
                                                      (4, 2), (3, 6), (5, 5), (6, 4), (2, 2)] * 2)]


@pytest.mark.parametrize("route", ["enumerated", "qrqp", "slsqp"])
def test_spring_qp_every_route_is_the_scipy_optimum(route):
    """y, η and the active mask of every route equal the reference optimum (24 random feasible QPs)."""
    checked = 0
    for seed, n, m in CASES:
        A, Z, Theta, D = _random_qp(1000 + seed, n, m)
        if not _feasible(Theta, D):
            continue
        ref = _reference(A, Z, Theta, D)
        scale = 1 + np.abs(ref[0]).max() + np.abs(ref[1]).max()
        if route == "enumerated":
            result = spring_qp_active_set(A, Z, Theta, D)
        elif route == "qrqp":
            result = spring_qp_active_set(A, Z, Theta, D, max_enumerated=0)
        else:
            result = _slsqp_spring_qp(A, Z, Theta, D, np.zeros(n), 1e-9)
        _assert_matches_reference(result, ref, scale)
        checked += 1
    assert checked >= 15


def test_unconstrained_spring_returns_empty_multipliers():
    A, Z = np.array([[2.0, 0.5], [0.5, 1.0]]), np.array([1.0, -1.0])
    y, eta, active = spring_qp_active_set(A, Z, np.zeros((2, 0)), np.zeros(0))
    np.testing.assert_allclose(y, [0.857142857142857, -1.428571428571428], rtol=1e-12)  # by hand: A⁻¹Z
    assert eta.shape == (0,) and active.shape == (0,) and active.dtype == bool


def _no_qp_solver(monkeypatch):
    """Make CasADi's QP solver unusable: up to 12 constraints the enumeration alone must answer."""
    def refuse(*args, **kwargs):
        raise AssertionError("the QP route was taken")
    monkeypatch.setattr(se.ca, "conic", refuse)
    monkeypatch.setattr(se, "_slsqp_spring_qp", refuse)


def test_enumeration_answers_up_to_twelve_constraints(monkeypatch):
    """12 box-like constraints y_k ≤ b_k on a diagonal QP: the optimum is y_k = min(Z_k/a_k, b_k), η_k =
    Z_k − a_k b_k where the bound binds (by hand), found by the enumeration (4096 sets) without a QP solver;
    all 12 bind at once, so the last set size (r = m) is needed."""
    _no_qp_solver(monkeypatch)
    a = np.linspace(1.0, 2.0, 12)
    A = np.diag(a)
    b = np.linspace(-1.0, 1.0, 12)
    Z = a * b + np.linspace(0.5, 1.5, 12)  # every free minimum Z_k/a_k exceeds its bound
    y, eta, active = spring_qp_active_set(A, Z, np.eye(12), -b)
    np.testing.assert_allclose(y, b, atol=1e-12)
    np.testing.assert_allclose(eta, Z - a * b, atol=1e-12)
    assert active.all()


def test_enumeration_skips_singular_active_sets(monkeypatch):
    """A duplicated constraint (y₀ ≤ 0.5 twice) and y₁ ≤ 0.5 with A = I, Z = (1, 1): the sets holding both
    copies are singular and skipped, the others still tried; by hand y = (0.5, 0.5) and the first
    nonsingular set, {0, 2}, carries η = (0.5, 0, 0.5)."""
    _no_qp_solver(monkeypatch)
    Theta = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    y, eta, active = spring_qp_active_set(np.eye(2), np.ones(2), Theta, np.full(3, -0.5))
    np.testing.assert_allclose(y, [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(eta, [0.5, 0.0, 0.5], atol=1e-12)
    assert active.tolist() == [True, False, True]


def test_beyond_twelve_constraints_no_enumeration(monkeypatch):
    """13 constraints: the QP solver answers (the enumeration of 2¹³ sets is not attempted); by hand the
    diagonal QP with bounds y_k ≤ b_k gives y = min(Z/a, b)."""
    calls = []
    original = se.closed_form_spring
    monkeypatch.setattr(se, "closed_form_spring", lambda *a, **k: calls.append(1) or original(*a, **k))
    a = np.linspace(1.0, 2.0, 13)
    b = np.linspace(-1.0, 1.0, 13)
    Z = a * b + np.where(np.arange(13) % 2 == 0, 0.5, -0.5)  # even ones bind, odd ones are free
    y, eta, active = spring_qp_active_set(np.diag(a), Z, np.eye(13), -b)
    np.testing.assert_allclose(y, np.minimum(Z / a, b), atol=1e-8)
    np.testing.assert_allclose(eta, np.maximum(Z - a * b, 0.0), atol=1e-8)
    assert active.tolist() == (np.arange(13) % 2 == 0).tolist()
    assert len(calls) <= 1  # at most the closed form after an SLSQP fallback


def test_qrqp_answer_is_used_when_it_passes_kkt(monkeypatch, capfd):
    """On well-posed random QPs qrqp's own answer passes the KKT check: the SLSQP fallback is not needed,
    and the solver prints nothing."""
    def refuse(*args, **kwargs):
        raise AssertionError("fallback taken")
    monkeypatch.setattr(se, "_slsqp_spring_qp", refuse)
    for seed, n, m in CASES[:8]:
        A, Z, Theta, D = _random_qp(1000 + seed, n, m)
        if not _feasible(Theta, D):
            continue
        ref = _reference(A, Z, Theta, D)
        _assert_matches_reference(spring_qp_active_set(A, Z, Theta, D, max_enumerated=0), ref,
                                  1 + np.abs(ref[0]).max() + np.abs(ref[1]).max())
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# hand-worked: A = I, Z = (10, 0), one constraint y₀ ≤ 8.5 (Θ = e₀, D = −8.5, so max(1, |D|) = 8.5).
# Free minimum y = (10, 0) violates it by 1.5; the constrained one is y = (8.5, 0), η = 1.5, cost −48.875
# against −50 for the free one.
A1, Z1, TH1, D1 = np.eye(2), np.array([10.0, 0.0]), np.array([[1.0], [0.0]]), np.array([-8.5])


def test_enumeration_tolerance_is_relative_to_the_constraint_offsets(monkeypatch):
    """``tol`` is relative to max(1, |D|): with tol = 0.1 the free minimum (violation 1.5 > 0.85) is refused;
    with tol = 0.2 (1.5 < 1.7) it passes the filter and, being the cheaper one, is returned."""
    _no_qp_solver(monkeypatch)
    y, eta, active = spring_qp_active_set(A1, Z1, TH1, D1)
    np.testing.assert_allclose(y, [8.5, 0.0]) and np.testing.assert_allclose(eta, [1.5])
    assert active.tolist() == [True]
    y, eta, active = spring_qp_active_set(A1, Z1, TH1, D1, tol=0.1)
    np.testing.assert_allclose(y, [8.5, 0.0])
    y, eta, active = spring_qp_active_set(A1, Z1, TH1, D1, tol=0.2)
    np.testing.assert_allclose(y, [10.0, 0.0])
    np.testing.assert_allclose(eta, [0.0])
    assert active.tolist() == [False]
    # |D| < 1: the scale is 1. y₀ ≤ 0.85 with Z = (1, 0): violation 0.15 > tol = 0.1 → refused
    y, _, _ = spring_qp_active_set(A1, np.array([1.0, 0.0]), TH1, np.array([-0.85]), tol=0.1)
    np.testing.assert_allclose(y, [0.85, 0.0])
    # a multiplier below −tol·scale is refused: y₀ ≥ 2 (−y₀ + 2 ≤ 0) with Z = (10, 0) is inactive; the set
    # {active} gives η = −8 and must not win, whatever tol below 8/2 = 4
    y, eta, _ = spring_qp_active_set(A1, Z1, -TH1, np.array([2.0]), tol=0.5)
    np.testing.assert_allclose(y, [10.0, 0.0]) and np.testing.assert_allclose(eta, [0.0])
    # a small positive multiplier is accepted: 2y₀ ≤ 17 (scale 17, threshold 1.7 at tol = 0.1): the free
    # minimum violates it by 3 (refused), the constrained y = (8.5, 0) has η = 3/4 = 0.75 < 1.7
    y, eta, active = spring_qp_active_set(A1, Z1, 2 * TH1, np.array([-17.0]), tol=0.1)
    np.testing.assert_allclose(y, [8.5, 0.0]) and np.testing.assert_allclose(eta, [0.75])
    assert active.tolist() == [True]


def test_enumeration_keeps_the_cheapest_candidate(monkeypatch):
    """Two single-constraint candidates pass a loose filter and the later one is cheaper. A = I, Z = (1, 1),
    c_A: y₀ + y₁ ≤ 1.5, c_B: y₀ + 1.1 y₁ ≤ 1.6, tol = 0.1 (scale 1.6, threshold 0.16). By hand: the free
    minimum violates both by 0.5, refused; {c_A}: η = 0.5/2 = 0.25, y = (0.75, 0.75), c_B slack −0.025,
    cost −0.9375; {c_B}: η = 0.5/2.21 = 0.2262443, y = (0.7737557, 0.7511312), c_A slack 0.0248869 (within
    0.16), cost −0.9434389; {c_A, c_B}: η_B = −5, refused. Cheapest: {c_B}, found after {c_A}."""
    _no_qp_solver(monkeypatch)
    Theta = np.array([[1.0, 1.0], [1.0, 1.1]])
    y, eta, active = spring_qp_active_set(np.eye(2), np.ones(2), Theta, np.array([-1.5, -1.6]), tol=0.1)
    np.testing.assert_allclose(y, [0.7737557, 0.7511312], atol=1e-7)
    np.testing.assert_allclose(eta, [0.0, 0.2262443], atol=1e-7)
    assert active.tolist() == [False, True]


def test_kkt_predicate_by_hand():
    """_satisfies_kkt on the hand-worked QP: true at (y*, η*) = ((8.5, 0), 1.5); false when any one of
    stationarity, primal feasibility, dual feasibility or complementarity is broken by 1e-3 ≫ tol."""
    tol = 1e-6
    assert _satisfies_kkt(A1, Z1, TH1, D1, np.array([8.5, 0.0]), np.array([1.5]), tol)
    assert _satisfies_kkt(A1, Z1, TH1, D1, np.array([8.5, 0.0]) + 0.4 * tol, np.array([1.5]), tol)
    assert not _satisfies_kkt(A1, Z1, TH1, D1, np.array([8.5, 1e-3]), np.array([1.5]), tol)  # stationarity
    assert not _satisfies_kkt(A1, Z1, TH1, D1, np.array([8.501, 0.0]), np.array([1.499]), tol)  # primal
    # dual: Z = (5, 0), y = (8.5, 0) on the constraint with η = −3.5 keeps A y − Z + Θη = 0
    assert not _satisfies_kkt(A1, np.array([5.0, 0.0]), TH1, D1, np.array([8.5, 0.0]), np.array([-3.5]), tol)
    # complementarity: y = (8.4, 0), η = 1.6 is stationary and feasible, but η·slack = −0.16
    assert not _satisfies_kkt(A1, Z1, TH1, D1, np.array([8.4, 0.0]), np.array([1.6]), tol)
    # complementarity is measured relative to max(1, |η|): η = 150 with slack −1e-7 passes tol = 1e-6
    # (η·slack = 1.5e-5 > tol, but ≤ tol·150); slack −2e-6 makes it 3e-4 > tol·150
    A2, Z2, D2 = np.eye(2), np.array([158.5, 0.0]), np.array([-8.5])
    for s, ok in ((-1e-7, True), (-2e-6, False)):
        y2 = np.array([8.5 + s, 0.0])
        assert _satisfies_kkt(A2, Z2, TH1, D2, y2, Z2[:1] - y2[:1], tol) is ok


def test_infeasible_constraints_raise_on_every_route():
    """y₀ ≤ −1 and y₀ ≥ 1 admit no y: both routes raise the keyed ValueError."""
    Theta, D = np.array([[1.0, -1.0], [0.0, 0.0]]), np.array([1.0, 1.0])
    for k in (12, 0):
        with pytest.raises(InfeasibleStiffnessConstraints, match=r"^the stiffness constraints admit no spring"):
            spring_qp_active_set(np.eye(2), np.zeros(2), Theta, D, max_enumerated=k)


def test_enumeration_tries_every_set_of_a_size(monkeypatch):
    """A = I, Z = (1, 1), y₀ ≤ 2 (inactive) and y₁ ≤ 0.5: the first one-constraint set, {y₀ ≤ 2}, has η = −1
    and is refused; the second, {y₁ ≤ 0.5}, is the answer (by hand y = (1, 0.5), η = (0, 0.5))."""
    _no_qp_solver(monkeypatch)
    y, eta, active = spring_qp_active_set(np.eye(2), np.ones(2), np.eye(2), np.array([-2.0, -0.5]))
    np.testing.assert_allclose(y, [1.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(eta, [0.0, 0.5], atol=1e-12)
    assert active.tolist() == [False, True]


def test_symbolic_closed_form_with_numeric_rhs_and_banded_size():
    """CasADi A with a NumPy Z solves A y = Z (checked against numpy.linalg.solve); and the banded LDLᵀ is
    what keeps the reduced NLP small: for n = 24, bandwidth 3, y* has at most 3 n (b + 1)² = 1152
    instructions without and 3 n (b + 1)² (1 + k) with k = 2 active constraints (a generic or full-band
    solve of the same A: 8,600–30,000)."""
    rng = np.random.default_rng(3)
    n, b = 24, 3
    B = np.triu(np.tril(rng.normal(size=(n, n)), b), -b)
    A = B @ B.T  # bandwidth 2b
    A = np.triu(np.tril(A, b), -b) + n * np.eye(n)  # keep bandwidth b, diagonally dominant
    Z = rng.normal(size=n)
    As = ca.SX.sym("A", n, n)
    y, _ = closed_form_spring(As, Z, bandwidth=b)
    f = ca.Function("f", [As], [y])
    np.testing.assert_allclose(np.asarray(f(A)).ravel(), np.linalg.solve(A, Z), rtol=1e-10, atol=1e-12)
    Zs = ca.SX.sym("Z", n)
    y, _ = closed_form_spring(As, Zs, bandwidth=b)
    assert ca.Function("f", [As, Zs], [y]).n_instructions() <= 3 * n * (b + 1) ** 2
    Theta, D = rng.normal(size=(n, 2)), rng.normal(size=2)
    y, eta = closed_form_spring(As, Zs, Theta, D, np.array([True, True]), bandwidth=b)
    g = ca.Function("g", [As, Zs], [y, eta])
    assert g.n_instructions() <= 3 * n * (b + 1) ** 2 * 3
    # and the value: the equality-constrained minimum by a dense KKT solve
    kkt = np.block([[A, Theta], [Theta.T, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate([Z, -D]))
    yv, ev = g(A, Z)
    np.testing.assert_allclose(np.asarray(yv).ravel(), sol[:n], atol=1e-10)
    np.testing.assert_allclose(np.asarray(ev).ravel(), sol[n:], atol=1e-10)


# --- rnea.joint_kind: the joints it accepts and the one-line refusal of the others ------------------------
def test_joint_kind_classifies_and_refuses_with_one_line():
    """Axis-aligned and unaligned 1-DoF joints give their kind and unit axis (Pinocchio stores unaligned
    axes normalized: (3, 0, 4) → (0.6, 0, 0.8)); any other joint is refused with the exact message, naming the
    joint when a name is given and adding the hint for continuous (RUB*, unbounded) joints."""
    import pinocchio as pin

    from springocp.model.rnea import joint_kind

    def generic(j):
        return pin.JointModel(j)

    assert joint_kind(generic(pin.JointModelRY())) == se_kind("revolute", (0.0, 1.0, 0.0))
    assert joint_kind(generic(pin.JointModelPZ())) == se_kind("prismatic", (0.0, 0.0, 1.0))
    k = joint_kind(generic(pin.JointModelRevoluteUnaligned(0.0, 0.0, 2.0)))
    assert k.motion == "revolute" and k.axis == pytest.approx((0.0, 0.0, 1.0), abs=1e-15)
    k = joint_kind(generic(pin.JointModelPrismaticUnaligned(3.0, 0.0, 4.0)))
    assert k.motion == "prismatic" and k.axis == pytest.approx((0.6, 0.0, 0.8), abs=1e-15)
    tail = " is not supported (1-DoF revolute or prismatic joints only)"
    hint = " (a continuous joint: build the Robot with springocp.model.Robot, which converts it to revolute)"
    cases = [(pin.JointModelRUBZ(), "wheel", "joint 'wheel': joint type JointModelRUBZ" + tail + hint),
             (pin.JointModelRevoluteUnboundedUnaligned(), None,
              "joint type JointModelRevoluteUnboundedUnaligned" + tail + hint),
             (pin.JointModelSpherical(), "ball", "joint 'ball': joint type JointModelSpherical" + tail),
             (pin.JointModelSpherical(), None, "joint type JointModelSpherical" + tail)]
    for joint, name, message in cases:
        with pytest.raises(ValueError) as err:
            joint_kind(generic(joint), name)
        assert str(err.value) == message


def se_kind(motion, axis):
    from springocp.model.rnea import JointKind

    return JointKind(motion, axis)


def test_rnea_without_gravity_is_pinocchio_with_zero_gravity():
    """CasadiMultibody.rnea(..., gravity=False) on a 3-joint chain equals pinocchio.rnea of the same model
    with its gravity set to zero (and differs from the gravity case by pinocchio's g(q))."""
    import pinocchio as pin

    from springocp.model.robot import ChainBody, ChainJoint, Robot

    body = ChainBody(1.2, (0.2, 0.05, 0.0), np.diag([0.02, 0.03, 0.01]))
    robot = Robot.from_chain([ChainJoint("j0", "revolute", (0, 0, 1), body=body),
                              ChainJoint("j1", "revolute", (0, 1, 0), xyz=(0.3, 0, 0), body=body),
                              ChainJoint("j2", "prismatic", (1, 0, 0), xyz=(0.3, 0, 0.1), body=ChainBody(0.7))])
    q, v, a = np.array([0.3, -0.7, 0.1]), np.array([0.5, 1.1, -0.2]), np.array([1.5, -2.0, 0.4])
    tau = ca.Function("t", [], [robot.body.rnea(ca.DM(q), ca.DM(v), ca.DM(a), gravity=False)])()["o0"]
    model = robot.model.copy()
    model.gravity = pin.Motion.Zero()
    np.testing.assert_allclose(np.asarray(tau).ravel(), pin.rnea(model, model.createData(), q, v, a), atol=1e-10)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    assert np.abs(g).max() > 1.0


def test_multibody_names_the_unsupported_joint():
    """A Pinocchio model with a spherical joint: CasadiMultibody refuses it naming the joint."""
    import pinocchio as pin

    from springocp.model.rnea import CasadiMultibody

    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "hinge")
    model.addJoint(j, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(ValueError, match=r"^joint 'ball': joint type JointModelSpherical is not supported"):
        CasadiMultibody(model)
