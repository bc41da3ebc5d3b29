"""Robot model features: continuous joints, armature, payloads, frame-name errors.

Each check compares against a reference that does not go through the feature under test:
Pinocchio's own continuous-joint (RUB) model at q = (cos θ, sin θ); Pinocchio's armature-aware
rnea/crba/aba and the hand expression (M + diag(armature)) a + h; Newton–Euler of the payload as a
separate body, τ = τ₀ + J_cᵀ m (a_c − g) + J_ωᵀ (I ω̇ + ω × I ω).
"""

import numpy as np
import pinocchio as pin
import pytest

from springocp.model import ChainBody, ChainFrame, ChainJoint, Robot

TOL = 1e-9


def _np(x) -> np.ndarray:
    return np.asarray(x, float).squeeze()


def _full(M: np.ndarray) -> np.ndarray:
    """crba fills the upper triangle only."""
    return np.triu(M) + np.triu(M, 1).T


def _rub_configuration(model: pin.Model, theta: np.ndarray) -> np.ndarray:
    """The configuration of Pinocchio's original model for joint angles θ: (cos θ, sin θ) for RUB joints."""
    q = np.zeros(model.nq)
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nq == 2:
            q[j.idx_q:j.idx_q + 2] = np.cos(theta[j.idx_v]), np.sin(theta[j.idx_v])
        else:
            q[j.idx_q] = theta[j.idx_v]
    return q


def _ur5_with_continuous(urdf_dir, tmp_path, joints=("shoulder_pan_joint", "elbow_joint", "wrist_3_joint")):
    text = (urdf_dir / "ur5_robot.urdf").read_text()
    for name in joints:
        old = f'name="{name}" type="revolute"'
        assert old in text
        text = text.replace(old, f'name="{name}" type="continuous"')
    path = tmp_path / "ur5_continuous.urdf"
    path.write_text(text)
    return path


# --- 1. continuous joints ----------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["continuous_arm", "ur5_continuous"])
def test_continuous_joints_match_pinocchio_rub_model(which, urdf_dir, tmp_path):
    path = (urdf_dir / "continuous_arm.urdf" if which == "continuous_arm"
            else _ur5_with_continuous(urdf_dir, tmp_path))
    original = pin.buildModelFromUrdf(str(path))  # the independent reference: JointModelRUB*, nq > nv
    assert original.nq > original.nv
    robot = Robot.from_urdf(path)
    model = robot.model
    expected = {"continuous_arm": ("spin", "elbow", "side_wheel"),
                "ur5_continuous": ("shoulder_pan_joint", "elbow_joint", "wrist_3_joint")}[which]
    assert robot.continuous_joints == expected
    assert model.nq == model.nv == original.nv == robot.nq
    assert not any("RUB" in j.shortname() or "Unbounded" in j.shortname() for j in model.joints)

    # tree, names, frames and limits preserved; converted joints unbounded
    assert list(model.names) == list(original.names) and list(model.parents) == list(original.parents)
    assert [(f.name, f.type, f.parentJoint, f.parentFrame) for f in model.frames] == \
        [(f.name, f.type, f.parentJoint, f.parentFrame) for f in original.frames]
    for attr in ("velocityLimit", "effortLimit", "armature", "damping"):
        np.testing.assert_array_equal(getattr(model, attr), getattr(original, attr))
    lo, hi = robot.position_limits
    for i in range(1, model.njoints):
        iv, joint = model.joints[i].idx_v, original.joints[i]
        if model.names[i] in expected:
            assert lo[iv] == -np.inf and hi[iv] == np.inf
        else:
            assert lo[iv] == original.lowerPositionLimit[joint.idx_q]
            assert hi[iv] == original.upperPositionLimit[joint.idx_q]
    for i in range(original.njoints):
        np.testing.assert_allclose(model.inertias[i].matrix(), original.inertias[i].matrix(), atol=0)

    rng = np.random.default_rng(5)
    d0, d1 = original.createData(), model.createData()
    worst = 0.0
    for _ in range(20):
        theta = rng.uniform(-4.0, 4.0, model.nv)  # beyond ±π on purpose
        v, a = rng.normal(size=model.nv), rng.normal(size=model.nv)
        q_rub = _rub_configuration(original, theta)
        tau_ref = pin.rnea(original, d0, q_rub, v, a)
        tau_pin = pin.rnea(model, d1, theta, v, a)
        tau_ca = _np(robot.inverse_dynamics(theta, v, a))
        np.testing.assert_allclose(tau_pin, tau_ref, atol=TOL)
        np.testing.assert_allclose(tau_ca, tau_ref, atol=TOL)
        worst = max(worst, np.abs(tau_ca - tau_ref).max())
        np.testing.assert_allclose(_np(robot.mass_matrix(theta)), _full(pin.crba(original, d0, q_rub)), atol=TOL)
        np.testing.assert_allclose(_np(robot.forward_dynamics(theta, v, tau_ref)),
                                   pin.aba(original, d0, q_rub, v, tau_ref), atol=TOL)
        pin.framesForwardKinematics(original, d0, q_rub)
        for fid, frame in enumerate(original.frames):
            R, p = robot.frame_placement(frame.name)(theta)
            np.testing.assert_allclose(_np(p), d0.oMf[fid].translation, atol=TOL)
            np.testing.assert_allclose(_np(R), d0.oMf[fid].rotation, atol=TOL)
    assert worst < TOL


def test_no_continuous_joint_keeps_the_model(urdf_dir):
    model = pin.buildModelFromUrdf(str(urdf_dir / "ur5_robot.urdf"))
    robot = Robot(model)
    assert robot.model is model and robot.continuous_joints == ()


def test_reference_configurations_are_converted(urdf_dir):
    original = pin.buildModelFromUrdf(str(urdf_dir / "continuous_arm.urdf"))
    theta = np.array([2.5, 0.3, -2.9, 0.05, 1.0])
    original.referenceConfigurations["home"] = _rub_configuration(original, theta)
    robot = Robot(original)
    np.testing.assert_allclose(robot.model.referenceConfigurations["home"], theta, atol=1e-12)


_JOINT_SWAP = 'name="elbow" type="continuous"'


@pytest.mark.parametrize("urdf_type, shown", [("floating", "floating"), ("planar", "planar")])
def test_unsupported_urdf_joint_raises_naming_it(urdf_type, shown, urdf_dir, tmp_path):
    text = (urdf_dir / "continuous_arm.urdf").read_text()
    assert _JOINT_SWAP in text
    path = tmp_path / f"{urdf_type}.urdf"
    path.write_text(text.replace(_JOINT_SWAP, f'name="elbow" type="{urdf_type}"'))
    with pytest.raises(ValueError, match=rf"joint 'elbow' has type {shown}"):
        Robot.from_urdf(path)


def test_unsupported_model_joint_raises_naming_it():
    model = pin.Model()
    model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "hinge")
    model.addJoint(1, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(ValueError, match=r"joint 'ball' has type spherical \(JointModelSpherical\)"):
        Robot(model)


# --- 2. armature -------------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["ur5_robot", "continuous_arm"])
def test_armature_matches_pinocchio_and_hand_expression(which, urdf_dir):
    base = Robot.from_urdf(urdf_dir / f"{which}.urdf")
    rng = np.random.default_rng(17)
    armature = rng.uniform(0.05, 2.0, base.nq)
    robot = base.with_armature(armature)
    assert robot is not base and robot.continuous_joints == base.continuous_joints
    np.testing.assert_array_equal(robot.armature, armature)
    np.testing.assert_array_equal(base.armature, np.zeros(base.nq))  # the original is untouched
    by_name = base.with_armature({name: armature[k] for k, name in enumerate(base.joint_names)})
    np.testing.assert_array_equal(by_name.armature, armature)
    partial = robot.with_armature({base.joint_names[0]: 0.0})
    np.testing.assert_array_equal(partial.armature, np.r_[0.0, armature[1:]])

    model, data = robot.model, robot.model.createData()
    for _ in range(15):
        q = rng.uniform(-2.0, 2.0, base.nq)
        v, a = rng.normal(size=base.nq), rng.normal(size=base.nq)
        # Pinocchio 4.1 applies model.armature in rnea, crba and aba (τ += armature ⊙ a, M += diag).
        tau = pin.rnea(model, data, q, v, a)
        np.testing.assert_allclose(_np(robot.inverse_dynamics(q, v, a)), tau, atol=TOL)
        M = _full(pin.crba(model, data, q))
        np.testing.assert_allclose(_np(robot.mass_matrix(q)), M, atol=TOL)
        np.testing.assert_allclose(_np(robot.forward_dynamics(q, v, tau)), pin.aba(model, data, q, v, tau), atol=TOL)
        # independent of Pinocchio's armature handling: the hand expression on the armature-free robot
        M0, h0 = _np(base.mass_matrix(q)), _np(base.bias_torque(q, v))
        np.testing.assert_allclose(tau, M0 @ a + h0 + armature * a, atol=TOL)
        np.testing.assert_allclose(M, M0 + np.diag(armature), atol=TOL)
        np.testing.assert_allclose(_np(robot.bias_torque(q, v)), h0, atol=TOL)
        np.testing.assert_allclose(_np(robot.forward_dynamics(q, v, tau)), a, atol=1e-8)


def test_armature_rejects_bad_input(urdf_dir):
    robot = Robot.from_urdf(urdf_dir / "ur5_robot.urdf")
    with pytest.raises(KeyError, match="unknown joint 'elbow'.*elbow_joint"):
        robot.with_armature({"elbow": 1.0})
    with pytest.raises(ValueError, match="expected 6 values"):
        robot.with_armature([1.0, 2.0])
    with pytest.raises(ValueError, match="non-negative"):
        robot.with_armature({"elbow_joint": -1.0})


# --- 3. payload --------------------------------------------------------------------------------------
def _payload_reference(model: pin.Model, frame: str, mass, com, inertia, q, v, a):
    """Newton–Euler of the payload alone, mapped to the joints: J_cᵀ m (a_c − g) + J_ωᵀ (I ω̇ + ω × I ω).

    Kinematics only (Pinocchio's frame Jacobian and classical acceleration of an added frame at the
    payload's centre of mass); no inertia is composed.
    """
    model = model.copy()
    f = model.frames[model.getFrameId(frame)]
    model.addFrame(pin.Frame("payload_com", f.parentJoint, f.placement * pin.SE3(np.eye(3), np.asarray(com, float)),
                             pin.FrameType.OP_FRAME), False)
    data = model.createData()
    fid = model.getFrameId("payload_com")
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    acc = pin.getFrameClassicalAcceleration(model, data, fid, world)
    omega = pin.getFrameVelocity(model, data, fid, world).angular
    J = pin.computeFrameJacobian(model, data, q, fid, world)
    R = data.oMf[fid].rotation
    I_world = R @ np.asarray(inertia, float) @ R.T
    force = mass * (acc.linear - model.gravity.linear)
    torque = I_world @ acc.angular + np.cross(omega, I_world @ omega)
    return J[:3].T @ force + J[3:].T @ torque, J[:3].T @ J[:3] * mass + J[3:].T @ I_world @ J[3:]


@pytest.mark.parametrize("frame", ["tool0", "upper_arm_link", "wrist_2_joint"])
def test_payload_matches_newton_euler_of_the_payload(frame, urdf_dir):
    base = Robot.from_urdf(urdf_dir / "ur5_robot.urdf")
    rng = np.random.default_rng(23)
    A = rng.normal(size=(3, 3)) * 0.1
    mass, com, inertia = 2.5, rng.normal(size=3) * 0.1, A @ A.T + 0.01 * np.eye(3)
    robot = base.with_payload(frame, mass, com, inertia)
    assert robot.model.nframes == base.model.nframes
    total = sum(i.mass for i in robot.model.inertias) - sum(i.mass for i in base.model.inertias)
    assert total == pytest.approx(mass)
    data0, data = base.model.createData(), robot.model.createData()
    worst = 0.0
    for _ in range(15):
        q = rng.uniform(-np.pi, np.pi, base.nq)
        v, a = rng.normal(size=base.nq), rng.normal(size=base.nq)
        extra, dM = _payload_reference(base.model, frame, mass, com, inertia, q, v, a)
        tau_ref = pin.rnea(base.model, data0, q, v, a) + extra
        tau_ca = _np(robot.inverse_dynamics(q, v, a))
        np.testing.assert_allclose(tau_ca, tau_ref, atol=TOL)
        np.testing.assert_allclose(pin.rnea(robot.model, data, q, v, a), tau_ref, atol=TOL)
        np.testing.assert_allclose(_np(robot.mass_matrix(q)), _full(pin.crba(base.model, data0, q)) + dM, atol=TOL)
        worst = max(worst, np.abs(tau_ca - tau_ref).max())
    assert worst < TOL


def test_point_payload_and_armature_compose(urdf_dir):
    base = Robot.from_urdf(urdf_dir / "continuous_arm.urdf")
    robot = base.with_armature(np.full(base.nq, 0.3)).with_payload("tool", 0.7)
    assert robot.continuous_joints == base.continuous_joints
    np.testing.assert_array_equal(robot.armature, np.full(base.nq, 0.3))
    rng = np.random.default_rng(29)
    q, v, a = rng.normal(size=base.nq), rng.normal(size=base.nq), rng.normal(size=base.nq)
    extra, _ = _payload_reference(base.model, "tool", 0.7, np.zeros(3), np.zeros((3, 3)), q, v, a)
    tau_ref = _np(base.inverse_dynamics(q, v, a)) + 0.3 * a + extra
    np.testing.assert_allclose(_np(robot.inverse_dynamics(q, v, a)), tau_ref, atol=TOL)


def test_payload_rejects_bad_input(urdf_dir):
    robot = Robot.from_urdf(urdf_dir / "ur5_robot.urdf")
    with pytest.raises(KeyError, match="unknown frame"):
        robot.with_payload("gripper", 1.0)
    with pytest.raises(ValueError, match="mass"):
        robot.with_payload("tool0", -1.0)
    with pytest.raises(ValueError, match="symmetric"):
        robot.with_payload("tool0", 1.0, inertia=np.arange(9.0).reshape(3, 3))
    with pytest.raises(ValueError, match="semi-definite"):
        robot.with_payload("tool0", 1.0, inertia=-np.eye(3))


# --- 4. frame-name errors ----------------------------------------------------------------------------
def test_unknown_frame_lists_valid_names(urdf_dir):
    robot = Robot.from_urdf(urdf_dir / "ur5_robot.urdf")
    with pytest.raises(KeyError) as info:
        robot.frame_id("tool")
    message = str(info.value)
    assert "unknown frame 'tool'" in message and "did you mean 'tool0'" in message
    listed = message.split("frames: ", 1)[1].rstrip("'\"").split(", ")
    assert set(listed) == set(robot.frame_names) and "…" not in message
    bodies = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]
    assert listed[:len(bodies)] == bodies  # body (and operational) frames first, joints after


def test_unknown_frame_list_is_capped():
    joints = [ChainJoint(f"j{k}", "revolute", (0, 0, 1), xyz=(0.1, 0, 0), body=ChainBody(1.0)) for k in range(20)]
    robot = Robot.from_chain(joints, [ChainFrame("tip", "j19", (0.1, 0, 0))])
    with pytest.raises(KeyError) as info:
        robot.frame_id("nowhere")
    message = str(info.value)
    listed = message.split("frames: ", 1)[1].rstrip("'\"").split(", ")
    assert len(listed) == 31 and listed[-1] == "…" and listed[0] == "tip"
    assert f"{len(robot.frame_names)} frames" in message
