"""``Robot``: a ``pinocchio.Model`` (from a URDF or a chain description) with CasADi dynamics.

Pinocchio is the single source of model truth; :class:`springocp.model.rnea.CasadiMultibody` walks
the same model to produce CasADi expressions, because the PyPI ``pin`` wheels lack ``pinocchio.casadi``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from springocp.model.rnea import CasadiMultibody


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


def _casadi_name(name: str) -> str:
    """CasADi function names: letters, digits, single underscores."""
    import re

    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_") or "frame"


class Robot:
    """A multibody model with CasADi functions for its dynamics and kinematics.

    * ``inverse_dynamics(q, v, a) -> τ``  (RNEA),  ``mass_matrix(q) -> M``,
    * ``forward_dynamics(q, v, τ) -> a = M⁻¹(τ − h)``, ``frame_position(name)(q) -> p``.
    """

    def __init__(self, model: pin.Model, name: str = "robot"):
        self.model = model
        self.name = name
        self.body = CasadiMultibody(model)
        self.nq = model.nq

    @classmethod
    def from_urdf(cls, path: str | Path, gravity=None) -> Robot:
        model = pin.buildModelFromUrdf(str(path))
        if gravity is not None:
            model.gravity.linear = np.asarray(gravity, float)
        return cls(model, name=Path(path).stem)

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

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise KeyError(f"unknown frame {name!r}")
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
