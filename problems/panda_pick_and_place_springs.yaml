# The Franka Emika Panda (problems/robots/panda_arm.urdf, example-robot-data's URDF without meshes) in a
# NON-periodic pick-and-place over 3 s: it picks low, lifts, and places higher up on the other side, with
# Hermite parallel springs co-designed on panda_joint2 (shoulder) and panda_joint4 (elbow) and DC drives
# on all seven joints, minimizing the electrical energy the motors draw (regeneration credited).
# Issue 23's battery case: a designed spring on a non-periodic motion under an energy cost can start
# loaded and lift the arm for free; constraints.spring_energy (default auto: charged here, the cost prices
# energy and the motion is not periodic) charges what the springs give, and each spring's torque is held
# within its joint's URDF effort limit (torque_limit: effort, the default; 87 N m on joints 2 and 4).
# tests/test_panda_battery.py measures it against the potential-energy rise, with spring_energy=free
# (the battery) and without springs. Measured (one core, ~60 s, 670 iterations): 45.31 J = 35.38 J electrical
# + 9.94 J charged for a 28.09 J lift, springs' peak 36.0 / 22.8 N m; spring_energy=free (with
# springs[0].range=limits): -40.29 J for a 43.88 J lift, both springs at 87 N m, 167 J released;
# no springs (springs=[]): 53.64 J.
#
# Chosen here (no source prints them):
#   - the three tool stops (panda_hand_tcp, tool pointing down at any yaw, inside the Panda's reach):
#     pick low at [0.50, -0.30, 0.10], lift above it at [0.45, -0.15, 0.45], place at [0.30, 0.45, 0.55];
#   - the drives (plausible for a Panda-sized arm, not Franka's data): joints 1-4 (87 N m)
#     k_t = 0.10 N m/A, R = 0.30 ohm, I0 = 0.20 A, J_m = 2.0e-5 kg m^2, n = 100, eta = 0.85 / 0.80
#     -> armature J_m n^2 = 0.20 kg m^2; joints 5-7 (12 N m) k_t = 0.05 N m/A, R = 0.80 ohm, I0 = 0.10 A,
#     J_m = 5.0e-6 kg m^2, n = 100, eta = 0.80 / 0.75 -> armature 0.05 kg m^2;
#   - a coarse grid (15 intervals of 0.2 s, the stop windows on nodes) so that one solve stays well under
#     90 s on one core; spring ranges fitted to the motion (range: auto).
kind: multibody_trajectory
name: panda_pick_and_place_springs
description: Panda non-periodic pick-lift-place, Hermite parallel springs on joints 2 and 4, DC drives, min electrical energy
robot: {urdf: robots/panda_arm.urdf}
horizon: 3.0
trajectory:
  intervals: 15
  quadrature_points: 4
springs:
  - {joint: panda_joint2, type: hermite, intervals: 4, curvature_weight: 0.01}
  - {joint: panda_joint4, type: hermite, intervals: 4, curvature_weight: 0.01}
cost: {type: electrical_energy}
drives:
  panda_joint1: &big
    motor: {torque_constant: 0.10, resistance: 0.30, no_load_current: 0.20, rotor_inertia: 2.0e-5}
    transmission: {ratio: 100.0, eta_forward: 0.85, eta_backward: 0.80}
  panda_joint2: *big
  panda_joint3: *big
  panda_joint4: *big
  panda_joint5: &small
    motor: {torque_constant: 0.05, resistance: 0.80, no_load_current: 0.10, rotor_inertia: 5.0e-6}
    transmission: {ratio: 100.0, eta_forward: 0.80, eta_backward: 0.75}
  panda_joint6: *small
  panda_joint7: *small
constraints:
  periodic: false
  spring_energy: auto
  frame_stops:
    - {frame: panda_hand_tcp, position: [0.50, -0.30, 0.10], orientation: [3.14159265, 0.0, 0.0],
       orientation_axes: [x, y], window: [0.0, 0.4]}
    - {frame: panda_hand_tcp, position: [0.45, -0.15, 0.45], orientation: [3.14159265, 0.0, 0.0],
       orientation_axes: [x, y], window: [1.4, 1.6]}
    - {frame: panda_hand_tcp, position: [0.30, 0.45, 0.55], orientation: [3.14159265, 0.0, 0.0],
       orientation_axes: [x, y], window: [2.6, 3.0]}
formulation: joint
