# Minimum ½∫‖τ‖²dt motion of a 3-DOF serial arm (no springs): the end effector stops at three
# waypoints during rest windows and the motion is periodic. The default problem of `make demo`.
# The arm is the one of problems/schmit_okada_2013_3dof.yaml (same chain, documented there).
kind: multibody_trajectory
name: arm_3dof_waypoints
description: 3-DOF arm through end-effector waypoints with rest windows, periodic, minimum torque²
robot:
  gravity: [0.0, 0.0, -9.81]
  chain:
    joints:
      - name: base_yaw                 # vertical axis
        type: revolute
        axis: [0, 0, 1]
        limits: {position: [-3.1416, 3.1416]}
        body: {mass: 2.0, com: [0, 0, 0.25], inertia: [0.1, 0.1, 0.1]}   # a turntable
      - name: shoulder_pitch           # horizontal axis, 0.5 m above the base
        type: revolute
        axis: [0, 1, 0]
        placement: {xyz: [0, 0, 0.5]}
        limits: {position: [-2.6, 2.6]}
        body: {mass: 0.8, com: [0.45, 0, 0], inertia: [0.0008, 0.054, 0.054]}
      - name: elbow_pitch              # horizontal axis, 0.9 m along the upper arm
        type: revolute
        axis: [0, 1, 0]
        placement: {xyz: [0.9, 0, 0]}
        limits: {position: [0.3, 2.7]}     # no full fold: keeps the tool off the base axis
        body: {mass: 0.5, com: [0.45, 0, 0], inertia: [0.0005, 0.034, 0.034]}
    frames:
      - name: end_effector
        parent: elbow_pitch
        placement: {xyz: [0.9, 0, 0]}
horizon: 6.0
trajectory:
  intervals: 24
  quadrature_points: 4
constraints:
  periodic: true
  frame_stops:
    - {frame: end_effector, position: [0.30, 0.10, 0.20], window: [0.0, 0.5]}
    - {frame: end_effector, position: [0.60, 0.80, 0.40], window: [2.0, 2.5]}
    - {frame: end_effector, position: [-0.50, -0.40, 0.70], window: [4.0, 4.5]}
formulation: joint
solver:
  tol: 1.0e-8
