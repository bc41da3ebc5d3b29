"""Verification of the motion a state-space result was asked to make: each frame stop's pose and every
rest, measured on the result's own nodes with NumPy Pinocchio (``framesForwardKinematics``), independently
of the CasADi stop equations the NLP held (:func:`springocp.workflows.multibody_trajectory.stop_equations`).

Between nodes the positions are read off the cubic Hermite through the node positions and velocities
(SciPy's ``CubicHermiteSpline``), which is the position part of the Hermite–Simpson interpolant, so a stop
or rest off the nodes is measured where the transcription put it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicHermiteSpline

#: a pose off by more than this (m, rad) or a joint faster than this in a rest (rad/s, m/s) fails
STOP_TOLERANCE = 1e-6
REST_TOLERANCE = 1e-6


def frame_pose_error(model: pin.Model, frame: str, q: np.ndarray, position: np.ndarray | None, axes: Sequence[int],
                     rotation: np.ndarray | None, orientation_axes: Sequence[int]) -> tuple[float, float]:
    """(position error on ``axes`` [m], orientation error [rad]) of ``frame`` at ``q`` against the target.

    Orientation (E = R*ᵀR): all three axes, the rotation angle arccos((tr E − 1)/2); two, the angle between
    the frame's free axis and the target's, arccos E_ff; one, the rotation about it, atan2(E_ba, E_aa)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    placement = data.oMf[model.getFrameId(frame)]
    pos_err = 0.0
    if axes:
        pos_err = float(np.max(np.abs(placement.translation[list(axes)] - np.asarray(position, float))))
    ang_err = 0.0
    if rotation is not None:
        E = np.asarray(rotation, float).T @ placement.rotation
        rows = sorted(orientation_axes)
        if len(rows) == 3:
            ang_err = float(np.arccos(np.clip((np.trace(E) - 1) / 2, -1.0, 1.0)))
        elif len(rows) == 2:
            free = ({0, 1, 2} - set(rows)).pop()
            ang_err = float(np.arccos(np.clip(E[free, free], -1.0, 1.0)))
        else:
            a, b = [k for k in range(3) if k != rows[0]]
            ang_err = abs(float(np.arctan2(E[b, a], E[a, a])))
    return pos_err, ang_err


def motion_checks(model: pin.Model, t: np.ndarray, q: np.ndarray, qd: np.ndarray, stops: Sequence,
                  rest_windows: Sequence[tuple[float, float]]) -> dict:
    """``stop<k>``: the pose error of each frame stop at the start of its window (or its instant), the
    larger of position and orientation; ``rest``: the largest joint speed inside every stop window and rest
    window (nq × n node arrays ``q``, ``qd`` at times ``t``)."""
    from springocp.analysis.verification import check

    spline = CubicHermiteSpline(t, q, qd, axis=1)
    checks = {}
    windows = []
    for k, stop in enumerate(stops):
        t0, t1 = stop.span
        pos, ang = frame_pose_error(model, stop.frame, spline(t0), stop.target_position() if stop.axes else None,
                                    stop.axis_indices, stop.rotation(), stop.orientation_indices)
        checks[f"stop{k}"] = check(max(pos, ang), STOP_TOLERANCE, position_error_m=pos, orientation_error_rad=ang,
                                   at_time=float(t0))
        windows.append((t0, t1))
    windows += [tuple(w) for w in rest_windows]
    if windows:
        speed = 0.0
        for t0, t1 in windows:
            times = np.unique(np.concatenate([[t0, t1], t[(t > t0) & (t < t1)]]))
            speed = max(speed, float(np.max(np.abs(spline(times, 1)))))
        checks["rest"] = check(speed, REST_TOLERANCE, windows=[list(map(float, w)) for w in windows])
    return checks
