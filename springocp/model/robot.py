"""``Robot``: a ``pinocchio.Model`` (from a URDF or a chain description) with CasADi dynamics.

Pinocchio is the single source of model truth; :class:`springocp.model.rnea.CasadiMultibody` walks
the same model to produce CasADi expressions, because the PyPI ``pin`` wheels lack ``pinocchio.casadi``.

Every joint springocp handles has nq = nv = 1: URDF ``continuous`` joints, which Pinocchio loads as
``JointModelRUB*`` with q = (cos θ, sin θ), are rebuilt as revolute joints in θ
(:func:`revolute_model`). Rotor inertia (:meth:`Robot.with_armature`) and payloads
(:meth:`Robot.with_payload`) give new Robots whose ``pinocchio.Model`` carries them, so Pinocchio's
own algorithms and the CasADi ones agree.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from springocp.model.rnea import CasadiMultibody
from springocp.model.urdf_checks import UrdfFile, build_model, read_urdf


@dataclass
class ChainBody:
    """Rigid body carried by a joint: mass, centre of mass and rotational inertia about it (joint frame)."""

    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass
class ChainJoint:
    """A 1-DoF joint of a chain. ``parent`` is a joint name (``None``: the previous joint, or the world)."""

    name: str
    type: str  # "revolute" | "prismatic"
    axis: tuple[float, float, float]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    body: ChainBody | None = None
    parent: str | None = None
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    effort: float = np.inf


@dataclass
class ChainFrame:
    """A named operational frame fixed to a joint's body."""

    name: str
    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _joint_model(kind: str, axis) -> pin.JointModel:
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    for k, name in enumerate("XYZ"):
        unit = np.zeros(3)
        unit[k] = 1.0
        if np.allclose(axis, unit):
            return getattr(pin, f"JointModel{'R' if kind == 'revolute' else 'P'}{name}")()
    if kind == "revolute":
        return pin.JointModelRevoluteUnaligned(axis)
    return pin.JointModelPrismaticUnaligned(axis)


def _se3(xyz, rpy) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(np.asarray(rpy, float)), np.asarray(xyz, float))


def build_chain_model(joints: list[ChainJoint], frames: list[ChainFrame] = (),
                      gravity=(0.0, 0.0, -9.81)) -> pin.Model:
    """A ``pinocchio.Model`` from joints (each with its body) and named frames."""
    model = pin.Model()
    model.gravity.linear = np.asarray(gravity, float)
    ids: dict[str, int] = {}
    previous = 0
    for joint in joints:
        parent = previous if joint.parent is None else ids[joint.parent]
        big = 1e10
        jid = model.addJoint(
            parent,
            _joint_model(joint.type, joint.axis),
            _se3(joint.xyz, joint.rpy),
            joint.name,
            np.array([min(joint.effort, big)]),
            np.array([min(joint.velocity, big)]),
            np.array([max(joint.lower, -big)]),
            np.array([min(joint.upper, big)]),
        )
        body = joint.body or ChainBody(mass=0.0)
        inertia = pin.Inertia(float(body.mass), np.asarray(body.com, float), np.asarray(body.inertia, float))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame(joint.name, jid, pin.SE3.Identity(), pin.FrameType.JOINT))
        model.addFrame(pin.Frame(f"{joint.name}_body", jid, pin.SE3.Identity(), pin.FrameType.BODY))
        ids[joint.name] = jid
        previous = jid
    for frame in frames:
        jid = ids[frame.parent]
        model.addFrame(pin.Frame(frame.name, jid, _se3(frame.xyz, frame.rpy), pin.FrameType.OP_FRAME))
    return model


# --- continuous joints ------------------------------------------------------------------------------
_SUPPORTED = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelPX", "JointModelPY", "JointModelPZ",
              "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"}
_UNBOUNDED = {"JointModelRUBX": "JointModelRX", "JointModelRUBY": "JointModelRY", "JointModelRUBZ": "JointModelRZ",
              "JointModelRevoluteUnboundedUnaligned": "JointModelRevoluteUnaligned"}
_DESCRIBE = {"JointModelFreeFlyer": "floating (free-flyer)", "JointModelPlanar": "planar",
             "JointModelSpherical": "spherical", "JointModelSphericalZYX": "spherical (ZYX)",
             "JointModelTranslation": "translation", "JointModelComposite": "composite",
             "JointModelMimic": "mimic", "JointModelUniversal": "universal"}


def _unsupported(name: str, shortname: str) -> ValueError:
    kind = _DESCRIBE.get(shortname, shortname)
    return ValueError(f"joint {name!r} has type {kind} ({shortname}); springocp supports 1-DoF revolute, "
                      "continuous and prismatic joints only")


def _revolute_like(joint: pin.JointModel) -> pin.JointModel:
    """The revolute joint about the axis of a continuous (``RUB*``) joint.

    The axis is read from the joint's motion subspace S = (0, axis), which is constant.
    """
    target = _UNBOUNDED[joint.shortname()]
    if target != "JointModelRevoluteUnaligned":
        return getattr(pin, target)()
    data = joint.createData()
    joint.calc(data, np.array([1.0, 0.0]))
    axis = np.asarray(data.S, float).ravel()[3:]
    return pin.JointModelRevoluteUnaligned(axis / np.linalg.norm(axis))


def revolute_model(model: pin.Model) -> tuple[pin.Model, tuple[str, ...]]:
    """``model`` with every continuous joint replaced by the equivalent revolute joint.

    Pinocchio's continuous joint (``JointModelRUB*``) has configuration q = (cos θ, sin θ) ∈ S¹
    (nq = 2) and velocity θ̇ (nv = 1); its placement exp(S θ) is the revolute joint's. The rebuilt
    model has the same tree, joint placements, axes, body inertias, frames (same indices), velocity,
    effort, friction, damping, armature and rotor data; the converted joints get position limits ±∞
    (and no limit margin). Reference configurations map (cos θ, sin θ) ↦ θ = atan2(sin θ, cos θ).
    Then nq = nv and q = θ. Returns ``(model, names of the converted joints)``; ``model`` itself
    (not a copy) when there is no continuous joint.

    Raises ``ValueError`` naming the joint and its type for any other joint with more than one
    coordinate (floating, planar, spherical, ...) or a mimic joint.
    """
    for i in range(1, model.njoints):
        short = model.joints[i].shortname()
        if short not in _SUPPORTED and short not in _UNBOUNDED:
            raise _unsupported(model.names[i], short)
    converted = tuple(model.names[i] for i in range(1, model.njoints) if model.joints[i].shortname() in _UNBOUNDED)
    if not converted:
        return model, ()
    new = pin.Model()
    new.name = model.name
    new.gravity = pin.Motion(model.gravity)
    q_index: list[tuple[int, int, bool]] = []  # (old idx_q, new idx_q, converted) per joint
    for i in range(1, model.njoints):
        joint = model.joints[i]
        iq, nq, iv = joint.idx_q, joint.nq, joint.idx_v
        unbounded = joint.shortname() in _UNBOUNDED
        jmodel = _revolute_like(joint) if unbounded else joint
        if unbounded:
            lo, hi, margin = np.array([-np.inf]), np.array([np.inf]), np.zeros(1)
        else:
            lo = np.asarray(model.lowerPositionLimit[iq:iq + nq], float)
            hi = np.asarray(model.upperPositionLimit[iq:iq + nq], float)
            margin = np.asarray(model.positionLimitMargin[iq:iq + nq], float)
        sv = slice(iv, iv + 1)
        jid = new.addJoint(
            model.parents[i], jmodel, pin.SE3(model.jointPlacements[i]), model.names[i],
            np.asarray(model.lowerEffortLimit[sv], float), np.asarray(model.upperEffortLimit[sv], float),
            np.asarray(model.lowerVelocityLimit[sv], float), np.asarray(model.upperVelocityLimit[sv], float),
            lo, hi, margin,
            np.asarray(model.lowerDryFrictionLimit[sv], float), np.asarray(model.upperDryFrictionLimit[sv], float),
            np.asarray(model.damping[sv], float),
        )
        assert jid == i
        q_index.append((iq, new.joints[jid].idx_q, unbounded))
    for i in range(model.njoints):
        new.inertias[i] = pin.Inertia(model.inertias[i])
    for k in range(1, model.nframes):
        fid = new.addFrame(pin.Frame(model.frames[k]), False)  # inertias already copied: do not append
        if fid != k:
            raise ValueError(f"frame {model.frames[k].name!r} could not be preserved (duplicate name and type)")
    new.armature = np.asarray(model.armature, float).copy()
    new.rotorInertia = np.asarray(model.rotorInertia, float).copy()
    new.rotorGearRatio = np.asarray(model.rotorGearRatio, float).copy()
    for item in model.referenceConfigurations:  # a std::map binding: items have key() and data()
        key, q_old = item.key(), np.asarray(item.data(), float)
        q_new = np.zeros(new.nq)
        for (iq_old, iq_new, unbounded), i in zip(q_index, range(1, model.njoints), strict=True):
            if unbounded:
                q_new[iq_new] = np.arctan2(q_old[iq_old + 1], q_old[iq_old])
            else:
                n = model.joints[i].nq
                q_new[iq_new:iq_new + n] = q_old[iq_old:iq_old + n]
        new.referenceConfigurations[key] = q_new
    return new, converted


_FRAME_ORDER = {pin.FrameType.OP_FRAME: 0, pin.FrameType.BODY: 1, pin.FrameType.JOINT: 2,
                pin.FrameType.FIXED_JOINT: 3, pin.FrameType.SENSOR: 4}


def _casadi_name(name: str) -> str:
    """CasADi function names: letters, digits, single underscores."""
    import re

    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_") or "frame"


class Robot:
    """A multibody model with CasADi functions for its dynamics and kinematics.

    * ``inverse_dynamics(q, v, a) -> τ``  (RNEA),  ``mass_matrix(q) -> M``,
    * ``forward_dynamics(q, v, τ) -> a = M⁻¹(τ − h)``, ``frame_position(name)(q) -> p``.
    """

    def __init__(self, model: pin.Model, name: str = "robot", continuous_joints: Sequence[str] = (),
                 mimic_locked: Mapping[str, float] | None = None, notes: Sequence[str] = ()):
        """Wrap ``model``; continuous joints are rebuilt as revolute ones (:func:`revolute_model`).

        ``continuous_joints``: names already converted earlier (kept by :meth:`with_armature` and
        :meth:`with_payload`); :attr:`continuous_joints` is these plus the ones converted here.
        ``mimic_locked``: URDF mimic joints removed at a position (:meth:`from_urdf`); ``notes``: what
        the user should be told about the model (one line each, e.g. a locked mimic joint).
        """
        model, converted = revolute_model(model)
        self.model = model
        self.name = name
        self.continuous_joints: tuple[str, ...] = tuple(continuous_joints) + converted
        self.mimic_locked: dict[str, float] = dict(mimic_locked or {})
        self.notes: tuple[str, ...] = tuple(notes)
        self.body = CasadiMultibody(model)
        self.nq = model.nq

    @classmethod
    def from_urdf(cls, path: str | Path, gravity=None) -> Robot:
        """Load a URDF, checked first (:func:`springocp.model.urdf_checks.read_urdf`: a defect raises
        :class:`~springocp.model.urdf_checks.UrdfError`, a ``ValueError``, naming the link or joint; floating
        and planar joints are refused). Continuous joints become revolute joints in θ (position limits ±∞),
        recorded in :attr:`continuous_joints`.

        A ``<mimic>`` joint (q = m q_master + c, e.g. a gripper's second finger) is locked, not optimized as
        a free joint: springocp does not couple joints. It is removed at c + m q̄, q̄ the master's neutral
        position 0 clipped to its limits, the value clipped to the mimic joint's own limits; recorded in
        :attr:`mimic_locked` and in :attr:`notes` (shown by ``springocp check``)."""
        urdf = read_urdf(path)
        model = build_model(urdf)
        if gravity is not None:
            model.gravity.linear = np.asarray(gravity, float)
        robot = cls(model, name=Path(path).stem)
        return robot._with_mimic_locked(urdf) if urdf.mimic else robot

    def _with_mimic_locked(self, urdf: UrdfFile) -> Robot:
        """This robot with the URDF's mimic joints removed at their reference (:meth:`from_urdf`)."""
        model = self.model
        q_ref = pin.neutral(model)
        locked, notes = {}, []
        for m in urdf.mimic:
            lo, hi = urdf.limits.get(m.master, (-np.inf, np.inf))
            master = float(np.clip(0.0, lo, hi))
            lo, hi = urdf.limits.get(m.name, (-np.inf, np.inf))
            value = float(np.clip(m.offset + m.multiplier * master, lo, hi))
            locked[m.name] = value
            q_ref[model.joints[model.getJointId(m.name)].idx_q] = value
            notes.append(f"robot.urdf: joint {m.name!r} mimics {m.master!r} (<mimic multiplier={m.multiplier:g} "
                         f"offset={m.offset:g}>): springocp does not couple joints, so it is locked at {value:g} "
                         f"(its value with {m.master!r} at {master:g}), not optimized")
        ids = [model.getJointId(name) for name in locked]
        reduced = pin.buildReducedModel(model, ids, q_ref)
        return type(self)(reduced, name=self.name, continuous_joints=self.continuous_joints, mimic_locked=locked,
                          notes=self.notes + tuple(notes))

    @classmethod
    def from_chain(cls, joints: list[ChainJoint], frames: list[ChainFrame] = (), gravity=(0, 0, -9.81),
                   name: str = "chain") -> Robot:
        return cls(build_chain_model(joints, frames, gravity), name=name)

    # --- names and limits -------------------------------------------------------------------------
    @property
    def joint_names(self) -> list[str]:
        return list(self.model.names)[1:]

    @property
    def frame_names(self) -> list[str]:
        return [f.name for f in self.model.frames]

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.model.lowerPositionLimit), np.asarray(self.model.upperPositionLimit)

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia per joint (``model.armature``), kg m² (revolute) or kg (prismatic)."""
        return np.asarray(self.model.armature, float).copy()

    # --- derived robots ---------------------------------------------------------------------------
    def _derived(self, model: pin.Model) -> Robot:
        return type(self)(model, name=self.name, continuous_joints=self.continuous_joints,
                          mimic_locked=self.mimic_locked, notes=self.notes)

    def with_armature(self, values: Mapping[str, float] | Sequence[float] | np.ndarray) -> Robot:
        """A new Robot with rotor inertia: ``model.armature`` set, the rest of the model unchanged.

        A motor of rotor inertia J behind a gearbox of ratio n adds ``J n²`` (kg m², or kg for a
        prismatic joint) to the joint: the equations of motion become

            τ = (M(q) + diag(armature)) q̈ + C(q, q̇) q̇ + g(q),

        which is what ``pinocchio.rnea``/``crba``/``aba`` compute with ``model.armature`` and what
        :attr:`inverse_dynamics`, :attr:`mass_matrix` and :attr:`forward_dynamics` of the new Robot
        compute (:attr:`bias_torque` h is unchanged). ``values``: a mapping joint name → armature
        (joints not named keep their current armature), or a sequence of length nv.
        """
        armature = self.armature
        if isinstance(values, Mapping):
            names = self.joint_names
            for joint, value in values.items():
                if joint not in names:
                    raise KeyError(f"unknown joint {joint!r}; joints: {', '.join(names)}")
                armature[self.model.joints[self.model.getJointId(joint)].idx_v] = float(value)
        else:
            given = np.asarray(values, float).ravel()
            if given.shape != (self.model.nv,):
                raise ValueError(f"armature: expected {self.model.nv} values (one per joint), got {given.size}")
            armature = given.copy()
        if not np.all(np.isfinite(armature)) or np.any(armature < 0):
            raise ValueError(f"armature must be finite and non-negative, got {armature}")
        model = self.model.copy()
        model.armature = armature
        return self._derived(model)

    def with_payload(self, frame: str, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> Robot:
        """A new Robot carrying a rigid payload fixed to ``frame``.

        The payload has ``mass``, centre of mass ``com`` (in ``frame``, relative to its origin) and
        rotational ``inertia`` about that centre of mass, in ``frame``'s axes (default zero: a point
        mass). With ``ᶠI`` its spatial inertia in the frame and ``ʲMᶠ`` the frame's placement in its
        parent joint j, the body inertia of j becomes (inertias add in one frame)

            ʲI_j ← ʲI_j + ʲMᶠ · ᶠI    (``model.inertias[j] += placement.act(pin.Inertia(mass, com, inertia))``).
        """
        fid = self.frame_id(frame)
        if not np.isfinite(mass) or mass < 0:
            raise ValueError(f"payload mass must be finite and non-negative, got {mass}")
        com = np.asarray(com, float).ravel()
        if com.shape != (3,):
            raise ValueError(f"payload com: expected 3 values, got {com.size}")
        inertia = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, float)
        if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ValueError("payload inertia: expected a symmetric 3x3 matrix (about the centre of mass)")
        if np.linalg.eigvalsh(inertia).min() < -1e-12:
            raise ValueError("payload inertia must be positive semi-definite")
        model = self.model.copy()
        f = model.frames[fid]
        jid = f.parentJoint
        model.inertias[jid] = model.inertias[jid] + f.placement.act(pin.Inertia(float(mass), com, inertia))
        return self._derived(model)

    # --- CasADi functions -------------------------------------------------------------------------
    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        q, v, a = (ca.SX.sym(s, self.nq) for s in ("q", "v", "a"))
        return ca.Function("inverse_dynamics", [q, v, a], [self.body.rnea(q, v, a)], ["q", "v", "a"], ["tau"])

    @cached_property
    def mass_matrix(self) -> ca.Function:
        q, a = ca.SX.sym("q", self.nq), ca.SX.sym("a", self.nq)
        tau = self.body.rnea(q, ca.SX.zeros(self.nq), a, gravity=False)
        return ca.Function("mass_matrix", [q], [ca.jacobian(tau, a)], ["q"], ["M"])

    @cached_property
    def bias_torque(self) -> ca.Function:
        """h(q, v) = C(q, v) v + g(q)."""
        q, v = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nq)
        return ca.Function("bias_torque", [q, v], [self.body.rnea(q, v, ca.SX.zeros(self.nq))],
                           ["q", "v"], ["h"])

    @cached_property
    def forward_dynamics(self) -> ca.Function:
        q, v, tau = (ca.SX.sym(s, self.nq) for s in ("q", "v", "tau"))
        a = ca.solve(self.mass_matrix(q), tau - self.bias_torque(q, v))
        return ca.Function("forward_dynamics", [q, v, tau], [a], ["q", "v", "tau"], ["a"])

    def joint_body_frame(self, joint: str) -> str:
        """The frame of the body a joint carries, at the joint's origin: ``<joint>_body`` on a chain robot,
        the child link's body frame on a URDF robot (the default frame of a payload on ``joint``)."""
        jid = self.model.getJointId(joint) if self.model.existJointName(joint) else None
        if jid is None:
            raise KeyError(f"unknown joint {joint!r}; joints: {', '.join(self.joint_names)}")
        if self.model.existFrame(f"{joint}_body"):
            return f"{joint}_body"
        for frame in self.model.frames:
            if frame.type == pin.FrameType.BODY and frame.parentJoint == jid and frame.placement.isIdentity():
                return frame.name
        return joint

    def frame_id(self, name: str) -> int:
        """Index of a named frame; ``KeyError`` listing the valid names (operational and body frames first)."""
        if not self.model.existFrame(name):
            frames = sorted(self.model.frames, key=lambda f: _FRAME_ORDER.get(f.type, 5))
            names = list(dict.fromkeys(f.name for f in frames))
            close = difflib.get_close_matches(name, names, n=3)
            shown = ", ".join(names[:30]) + (", …" if len(names) > 30 else "")
            hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
            raise KeyError(f"unknown frame {name!r}{hint}; {len(names)} frames: {shown}")
        return self.model.getFrameId(name)

    def frame_placement(self, name: str) -> ca.Function:
        """q -> (R, p): world rotation and position of a named frame."""
        frame = self.model.frames[self.frame_id(name)]
        q = ca.SX.sym("q", self.nq)
        R0, p0 = self.body.placements(q)[frame.parentJoint]
        Rf, pf = ca.DM(frame.placement.rotation), ca.DM(frame.placement.translation)
        return ca.Function(f"placement_{_casadi_name(name)}", [q], [R0 @ Rf, p0 + R0 @ pf], ["q"], ["R", "p"])

    def frame_position(self, name: str) -> ca.Function:
        """q -> p: world position of a named frame."""
        q = ca.SX.sym("q", self.nq)
        return ca.Function(f"position_{_casadi_name(name)}", [q], [self.frame_placement(name)(q)[1]], ["q"], ["p"])
