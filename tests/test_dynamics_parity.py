"""The CasADi RNEA walks the pinocchio.Model: parity with pinocchio.rnea / crba / aba / frames to 1e-9."""

import numpy as np
import pinocchio as pin
import pytest

from springocp.model import ChainBody, ChainFrame, ChainJoint, Robot


def _chain_robot() -> Robot:
    rng = np.random.default_rng(3)

    def body():
        A = rng.normal(size=(3, 3))
        return ChainBody(float(rng.uniform(0.5, 2.0)), tuple(rng.normal(size=3) * 0.2), A @ A.T + 0.05 * np.eye(3))

    joints = [
        ChainJoint("j1", "revolute", (0, 0, 1), body=body()),
        ChainJoint("j2", "revolute", (0, 1, 0), xyz=(0.1, 0.0, 0.5), rpy=(0.2, -0.1, 0.3), body=body()),
        ChainJoint("j3", "prismatic", (1, 0, 0), xyz=(0.6, 0.0, 0.0), body=body()),
        ChainJoint("j4", "revolute", (0.3, -0.5, 0.8), xyz=(0.2, 0.1, 0.0), rpy=(0.5, 0.1, -0.2), body=body()),
        ChainJoint("j5", "prismatic", (0.0, 0.6, -0.8), xyz=(0.0, 0.3, 0.1), body=body()),
        ChainJoint("branch", "revolute", (1, 0, 0), xyz=(0.0, -0.2, 0.1), parent="j2", body=body()),
    ]
    frames = [ChainFrame("tool", "j5", (0.1, 0.2, 0.3), (0.1, 0.2, 0.3)), ChainFrame("side", "branch", (0.3, 0, 0))]
    return Robot.from_chain(joints, frames, gravity=(0.0, 0.0, -9.81))


def _robots(urdf_dir):
    return {
        "chain": _chain_robot(),
        "ur5": Robot.from_urdf(urdf_dir / "ur5_robot.urdf"),
        "panda": Robot.from_urdf(urdf_dir / "panda.urdf"),
        # continuous joints rebuilt as revolute, plus rotor inertia and a payload (tests/test_robot_model.py
        # checks these against independent references; here: CasADi vs Pinocchio on the same model)
        "continuous_arm": Robot.from_urdf(urdf_dir / "continuous_arm.urdf")
        .with_armature([0.1, 0.2, 0.3, 0.4, 0.5])
        .with_payload("tool", 0.8, (0.01, 0.02, 0.03), np.diag([1e-3, 2e-3, 3e-3])),
    }


@pytest.mark.parametrize("name", ["chain", "ur5", "panda", "continuous_arm"])
def test_parity_with_pinocchio(name, urdf_dir):
    robot = _robots(urdf_dir)[name]
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(11)
    frames = [f.name for f in model.frames][-3:]
    for _ in range(25):
        q = rng.uniform(-1.5, 1.5, model.nq)
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        tau = pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(np.asarray(robot.inverse_dynamics(q, v, a)).ravel(), tau, atol=1e-9)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(np.asarray(robot.mass_matrix(q)), M, atol=1e-9)
        np.testing.assert_allclose(np.asarray(robot.forward_dynamics(q, v, tau)).ravel(),
                                   pin.aba(model, data, q, v, tau), atol=1e-9)
        pin.framesForwardKinematics(model, data, q)
        for f in frames:
            oMf = data.oMf[model.getFrameId(f)]
            R, p = robot.frame_placement(f)(q)
            np.testing.assert_allclose(np.asarray(p).ravel(), oMf.translation, atol=1e-9)
            np.testing.assert_allclose(np.asarray(R), oMf.rotation, atol=1e-9)


def test_chain_uses_unaligned_joint_models():
    kinds = [j.shortname() for j in _chain_robot().model.joints]
    assert "JointModelRevoluteUnaligned" in kinds and "JointModelPrismaticUnaligned" in kinds
