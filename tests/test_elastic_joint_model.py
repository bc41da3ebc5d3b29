"""Actuators and series elements in a one-joint System against the equations of Haddadin et al. 2011."""

import casadi as ca
import numpy as np
import pytest

from springocp.model.actuators import PT1Motor, PT2Motor, VelocitySource
from springocp.model.elements import LinearSpring, QASpring, VariableLinearSpring, qa_stiffness, qa_torque
from springocp.model.system import System


def ElasticJoint(inertia, motor, spring, vmin, vmax, deflection_max=None):  # noqa: N802 - the paper's joint
    return System.single_joint(inertia, motor, spring, (vmin, vmax), deflection_max)

RNG = np.random.default_rng(5)
M, K = 1.7, 120.0


def _f(joint, x, u):
    return np.asarray(joint.ode(x, u)).ravel()


def test_link_inertia_comes_from_pinocchio():
    joint = ElasticJoint(M, VelocitySource(), LinearSpring(K), -1, 1)
    assert joint.joint_inertia() == pytest.approx(M, rel=1e-12)
    assert joint.robot.model.nq == 1
    assert joint.eigenfrequency() == pytest.approx(np.sqrt(K / M))


def test_case_a_rhs_is_table_2():
    joint = ElasticJoint(M, VelocitySource(), LinearSpring(K), -1, 1)
    x, u = RNG.normal(size=3), RNG.normal(size=1)
    w2 = K / M
    np.testing.assert_allclose(_f(joint, x, u), [u[0], x[2], w2 * (x[0] - x[1])], rtol=1e-12)


def test_case_b_rhs_is_table_2():
    joint = ElasticJoint(M, PT1Motor(inertia=0.1, kp=2.0), LinearSpring(K), -1, 1)
    x, u = RNG.normal(size=4), RNG.normal(size=1)
    expected = [x[1], 2.0 / 0.1 * (u[0] - x[1]), x[3], K / M * (x[0] - x[2])]
    np.testing.assert_allclose(_f(joint, x, u), expected, rtol=1e-12)


@pytest.mark.parametrize("feedback", [False, True])
def test_cases_c_d_rhs_are_table_2(feedback):
    B, KP, KD = 0.1, 40.0, 2.8
    joint = ElasticJoint(M, PT2Motor(B, KP, KD, torque_feedback=feedback), LinearSpring(K), -1, 1)
    x, u = RNG.normal(size=5), RNG.normal(size=1)
    tau_j = K * (x[1] - x[3])
    motor = (KD * (u[0] - x[2]) + KP * (x[0] - x[1]) - (tau_j if feedback else 0)) / B
    np.testing.assert_allclose(_f(joint, x, u), [u[0], x[2], motor, x[4], tau_j / M], rtol=1e-12)


def test_motor_torque_bound_eq38():
    motor = PT2Motor(0.1, 1000.0, 10.0, torque_feedback=True, torque_max=5.0)
    joint = ElasticJoint(M, motor, LinearSpring(K), -1, 1)
    x = np.array([1.0, 0.0, 0.0, 0.0, 0.0])  # PD torque 1000 N m -> clipped to 5 N m
    f = _f(joint, x, [0.0])
    assert f[2] == pytest.approx((5.0 - K * 0.0) / 0.1)
    x = np.array([-1.0, 0.0, 0.0, 0.0, 0.0])
    assert _f(joint, x, [0.0])[2] == pytest.approx(-5.0 / 0.1)


def test_variable_stiffness_rhs_eq25():
    joint = ElasticJoint(M, VelocitySource(), VariableLinearSpring(50.0, 150.0), -1, 1)
    x, u = RNG.normal(size=3), np.array([0.3, 77.0])
    np.testing.assert_allclose(_f(joint, x, u), [0.3, x[2], 77.0 / M * (x[0] - x[1])], rtol=1e-12)
    lo, hi = joint.control_bounds
    np.testing.assert_allclose(lo, [-1, 50])
    np.testing.assert_allclose(hi, [1, 150])


def test_qa_torque_eq36_and_limit_eq44():
    sigma = np.radians(9.0)
    phi = np.radians(4.0)
    assert qa_torque(phi, sigma) == pytest.approx(40 * (np.exp(15 * (phi - sigma)) - np.exp(15 * (-phi - sigma))))
    # stiffness is the derivative of the torque (finite difference)
    d = 1e-6
    assert qa_stiffness(phi, sigma) == pytest.approx((qa_torque(phi + d, sigma) - qa_torque(phi - d, sigma)) / (2 * d),
                                                     rel=1e-6)
    joint = ElasticJoint(0.5, PT2Motor(0.05, 5000.0, 22.0, True, 30.0), QASpring(), -1, 1)
    assert joint.control_names == ["u", "sigma"]
    (lim,) = joint.path_constraints
    g = np.asarray(lim.function(np.array([0, 0.1, 0, 0.0, 0]), np.array([0, 0.08]))).ravel()
    np.testing.assert_allclose(g, [0.08 - 0.1, 0.08 + 0.1])  # sigma - phi < 0: violates eq. 44
    x, u = RNG.normal(size=5) * 0.05, np.array([0.2, sigma])
    tau = qa_torque(x[1] - x[3], sigma)
    assert _f(joint, x, u)[4] == pytest.approx(tau / 0.5, rel=1e-12)


def test_deflection_limit_eq14():
    joint = ElasticJoint(M, VelocitySource(), LinearSpring(K), -1, 1, deflection_max=0.2)
    (lim,) = joint.path_constraints
    assert lim.name == "deflection_limit"
    assert float(lim.function(ca.DM([0.5, 0.2, 0]), ca.DM([0]))) == pytest.approx(0.3)
    np.testing.assert_allclose([lim.lb[0], lim.ub[0]], [-0.2, 0.2])
