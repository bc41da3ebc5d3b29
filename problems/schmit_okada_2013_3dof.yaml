# Schmit & Okada 2013, section 5: a 3-DOF serial manipulator with a nonlinear parallel spring on every
# joint, trajectory and spring torque profiles optimized together (cost ½∫‖u‖²dt, u = u₀ − w(q)).
#
# Printed by the paper: T = 20 s; the end-effector stops of Table 1 (p1 (30, 10, 20) cm during [0, 1] s,
# p2 (60, 80, 40) during [5, 6], p3 (−50, −40, 70) during [10, 11], p4 (−50, 100, 120) during [15, 16],
# p5 = p1 at 20 s: periodic); joint 1 about the vertical axis, joints 2–3 about horizontal axes
# (Fig. 2); Hermite springs on N position intervals with curvature weights λ_i (λ₁ = 0.2 in Fig. 5a/6).
#
# NOT printed, chosen here: link lengths ℓ₁ = 0.5 m (column), ℓ₂ = ℓ₃ = 0.9 m, masses 2.0 / 0.8 / 0.5 kg
# with the centres of mass at mid-link (h_i = ℓ_i/2), slender-rod inertias; every Table 1 point is
# reachable (p4 at 1.32 m from the shoulder, p1 at 0.44 m). The paper's N_t and N are not printed:
# N_t = 40 time intervals (Δt = 0.5 s, so every window starts and ends on a node), N = 8 spring intervals,
# 4 Gauss–Legendre points per time interval. λ_i = 0.2 for all joints. Spring ranges: the joint ranges
# fitted to the motion the task needs (see README, "Unvisited spring intervals").
# Initial trajectory: inverse kinematics at each stop, held during the window, cubic smoothstep in
# joint space between stops (springocp.transcription.hermite_trajectory.smoothstep_nodes).
kind: multibody_trajectory
name: schmit_okada_2013_3dof
description: Schmit & Okada 2013 section 5, 3-DOF arm with nonlinear parallel springs (Table 1 stops)
robot:
  gravity: [0.0, 0.0, -9.81]
  chain:
    joints:
      - name: joint1                   # vertical axis
        type: revolute
        axis: [0, 0, 1]
        limits: {position: [-3.1416, 3.1416]}
        body: {mass: 2.0, com: [0, 0, 0.25], inertia: [0.1, 0.1, 0.1]}
      - name: joint2                   # horizontal axis at the top of the 0.5 m column
        type: revolute
        axis: [0, 1, 0]
        placement: {xyz: [0, 0, 0.5]}
        limits: {position: [-2.6, 2.6]}
        body: {mass: 0.8, com: [0.45, 0, 0], inertia: [0.0008, 0.054, 0.054]}
      - name: joint3                   # horizontal axis at the end of link 2
        type: revolute
        axis: [0, 1, 0]
        placement: {xyz: [0.9, 0, 0]}
        limits: {position: [0.3, 2.7]}
        body: {mass: 0.5, com: [0.45, 0, 0], inertia: [0.0005, 0.034, 0.034]}
    frames:
      - name: end_effector
        parent: joint3
        placement: {xyz: [0.9, 0, 0]}
horizon: 20.0
trajectory:
  intervals: 40
  quadrature_points: 4
constraints:
  periodic: true
  frame_stops:
    - {frame: end_effector, position: [0.30, 0.10, 0.20], window: [0.0, 1.0]}
    - {frame: end_effector, position: [0.60, 0.80, 0.40], window: [5.0, 6.0]}
    - {frame: end_effector, position: [-0.50, -0.40, 0.70], window: [10.0, 11.0]}
    - {frame: end_effector, position: [-0.50, 1.00, 1.20], window: [15.0, 16.0]}
springs:
  # ranges fitted to the motion (the joints' reachable ranges on this task), so no interval is left unvisited
  - {joint: joint1, type: hermite, intervals: 8, range: [0.3, 2.1], curvature_weight: 0.2}
  - {joint: joint2, type: hermite, intervals: 8, range: [-1.6, 2.6], curvature_weight: 0.2}
  - {joint: joint3, type: hermite, intervals: 8, range: [1.45, 2.7], curvature_weight: 0.2}
formulation: reduced
solver:
  tol: 1.0e-9
