"""Recursive Newton–Euler on a ``pinocchio.Model``, in CasADi.

The PyPI ``pin`` wheels do not ship ``pinocchio.casadi``, so this walks the same ``pinocchio.Model``
(parents, joint placements, joint kinds and axes, inertias, gravity) with CasADi expressions, using
Pinocchio's conventions: spatial motions are ``(linear, angular)`` in the local joint frame,
``liMi = jointPlacements[i] * exp(S_i q_i)``, the root acceleration is ``-gravity``
(Featherstone, *Rigid Body Dynamics Algorithms*, 2008, Table 5.1). Checked against ``pinocchio.rnea``,
``crba``, ``aba`` and ``updateFramePlacements`` in the tests.

Rotor inertia: ``model.armature`` (reflected rotor inertia J·n² per joint, kg m² or kg) enters as
``τ += armature ⊙ a``, i.e. ``M(q) + diag(armature)``, which is what ``pinocchio.rnea``, ``crba`` and
``aba`` do with it (checked on Pinocchio 4.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


@dataclass(frozen=True)
class JointKind:
    """A 1-DoF joint: ``revolute`` or ``prismatic`` about/along a unit ``axis`` (local frame)."""

    motion: str
    axis: tuple[float, float, float]


def joint_kind(joint: pin.JointModel, joint_name: str | None = None) -> JointKind:
    """Classify a Pinocchio joint model; only 1-DoF revolute and prismatic joints (nq = nv = 1).

    Continuous (``JointModelRUB*``, nq = 2) joints are rejected here: :class:`springocp.model.Robot`
    replaces them by revolute joints first (:func:`springocp.model.robot.revolute_model`).
    """
    name = joint.shortname()
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return JointKind("revolute", _AXES[name[-1]])
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return JointKind("prismatic", _AXES[name[-1]])
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(joint.extract().axis, float).ravel()
        axis = axis / np.linalg.norm(axis)
        kind = "revolute" if "Revolute" in name else "prismatic"
        return JointKind(kind, (float(axis[0]), float(axis[1]), float(axis[2])))
    where = f"joint {joint_name!r}: " if joint_name is not None else ""
    hint = (" (a continuous joint: build the Robot with springocp.model.Robot, which converts it to revolute)"
            if "RUB" in name or "Unbounded" in name else "")
    raise ValueError(f"{where}joint type {name} is not supported (1-DoF revolute or prismatic joints only){hint}")


def _rodrigues(axis: np.ndarray, angle) -> ca.SX:
    """Rotation matrix of ``angle`` about the unit ``axis``."""
    k = ca.DM(axis.reshape(3, 1))
    kx = ca.skew(k)
    return ca.DM.eye(3) + ca.sin(angle) * kx + (1 - ca.cos(angle)) * (kx @ kx)


def _joint_transform(kind: JointKind, q):
    """(R, p) of the joint's own motion exp(S q)."""
    axis = np.asarray(kind.axis, float)
    if kind.motion == "revolute":
        return _rodrigues(axis, q), ca.DM.zeros(3, 1)
    return ca.DM.eye(3), ca.DM(axis.reshape(3, 1)) * q


def _compose(R1, p1, R2, p2):
    return R1 @ R2, p1 + R1 @ p2


def _act_inv_motion(R, p, v, w):
    """Motion expressed in the child frame: M^{-1} . (v, w) with M = (R, p) the child's placement."""
    return R.T @ (v - ca.cross(p, w)), R.T @ w


def _act_force(R, p, f, n):
    """Force expressed in the parent frame: M . (f, n)."""
    Rf = R @ f
    return Rf, R @ n + ca.cross(p, Rf)


def _cross_motion(v1, w1, v2, w2):
    return ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2)


def _cross_force(v, w, f, n):
    return ca.cross(w, f), ca.cross(w, n) + ca.cross(v, f)


def _inertia_times(mass, com, inertia_c, v, w):
    """Spatial inertia (mass, centre of mass, rotational inertia about the com) times a motion."""
    f = mass * (v - ca.cross(com, w))
    n = inertia_c @ w + ca.cross(com, f)
    return f, n


class CasadiMultibody:
    """Kinematics and dynamics of a ``pinocchio.Model`` (1-DoF joints) as CasADi expressions."""

    def __init__(self, model: pin.Model):
        self.model = model
        self.kinds = [None] + [joint_kind(model.joints[i], model.names[i]) for i in range(1, model.njoints)]
        if model.nq != model.nv:  # unreachable after joint_kind; kept as the invariant the walk relies on
            raise ValueError("joints with nq != nv (continuous, spherical, free-flyer) are not supported")
        self.nq = model.nq
        self.armature = np.asarray(model.armature, float).ravel().copy()
        self._placements = [
            (ca.DM(model.jointPlacements[i].rotation), ca.DM(model.jointPlacements[i].translation))
            for i in range(model.njoints)
        ]
        self._inertias = [
            (float(model.inertias[i].mass), ca.DM(model.inertias[i].lever), ca.DM(model.inertias[i].inertia))
            for i in range(model.njoints)
        ]
        self._idx = [model.joints[i].idx_q for i in range(model.njoints)]

    def _motion_subspace(self, i: int):
        kind = self.kinds[i]
        axis = ca.DM(np.asarray(kind.axis).reshape(3, 1))
        zero = ca.DM.zeros(3, 1)
        return (zero, axis) if kind.motion == "revolute" else (axis, zero)

    def placements(self, q):
        """World placements ``oMi`` (R, p) of every joint frame (index 0 is the universe)."""
        out = [(ca.DM.eye(3), ca.DM.zeros(3, 1))]
        for i in range(1, self.model.njoints):
            Rj, pj = _joint_transform(self.kinds[i], q[self._idx[i]])
            R, p = _compose(*self._placements[i], Rj, pj)
            out.append(_compose(*out[self.model.parents[i]], R, p))
        return out

    def rnea(self, q, v, a, gravity: bool = True):
        """Joint torques τ = (M(q) + diag(armature)) a + C(q, v) v + g(q) (Featherstone Table 5.1).

        ``armature`` is ``model.armature`` read when this object was built (zero by default).
        """
        model = self.model
        n = model.njoints
        g = np.asarray(model.gravity.linear, float).reshape(3, 1) if gravity else np.zeros((3, 1))
        vel = [(ca.DM.zeros(3, 1), ca.DM.zeros(3, 1))]
        acc = [(ca.DM(-g), ca.DM.zeros(3, 1))]
        local = [None]
        forces = [None] * n
        for i in range(1, n):
            Rj, pj = _joint_transform(self.kinds[i], q[self._idx[i]])
            R, p = _compose(*self._placements[i], Rj, pj)
            local.append((R, p))
            Sv, Sw = self._motion_subspace(i)
            qd, qdd = v[self._idx[i]], a[self._idx[i]]
            pv, pw = _act_inv_motion(R, p, *vel[model.parents[i]])
            vi = (pv + Sv * qd, pw + Sw * qd)
            pa, paw = _act_inv_motion(R, p, *acc[model.parents[i]])
            cv, cw = _cross_motion(*vi, Sv * qd, Sw * qd)
            ai = (pa + Sv * qdd + cv, paw + Sw * qdd + cw)
            vel.append(vi)
            acc.append(ai)
            m, c, Ic = self._inertias[i]
            f1, n1 = _inertia_times(m, c, Ic, *ai)
            hv = _inertia_times(m, c, Ic, *vi)
            f2, n2 = _cross_force(*vi, *hv)
            forces[i] = (f1 + f2, n1 + n2)
        tau = [None] * self.nq
        for i in range(n - 1, 0, -1):
            Sv, Sw = self._motion_subspace(i)
            f, nn = forces[i]
            tau[self._idx[i]] = ca.dot(Sv, f) + ca.dot(Sw, nn)
            if self.armature[self._idx[i]] != 0.0:
                tau[self._idx[i]] = tau[self._idx[i]] + self.armature[self._idx[i]] * a[self._idx[i]]
            parent = model.parents[i]
            if parent > 0:
                pf, pn = _act_force(*local[i], f, nn)
                forces[parent] = (forces[parent][0] + pf, forces[parent][1] + pn)
        return ca.vertcat(*tau)
