# The vendored UR5 (problems/robots/ur5_robot.urdf) doing a periodic pick-and-place between two tool
# stops, with Hermite parallel springs co-designed on shoulder-lift and elbow (Schmit & Okada 2013) and
# DC motors behind harmonic-drive gearboxes (van der Spaa et al. 2019's drive model, eqs. 6-7),
# minimizing the electrical energy the six motors draw over one 3 s cycle (regeneration credited).
#
# No paper prints a UR5 drive; ours are plausible values, not the manufacturer's:
#   shoulder/elbow (size-3 joints): k_t = 0.13 N m/A, R = 0.40 ohm, I0 = 0.25 A, J_m = 3.3e-5 kg m^2,
#     n = 101, eta = 0.85 forward / 0.80 backward  -> armature J_m n^2 = 0.34 kg m^2;
#   wrists: k_t = 0.07 N m/A, R = 1.1 ohm, I0 = 0.15 A, J_m = 1.0e-5 kg m^2, n = 101, eta = 0.80 / 0.75.
# Spring ranges cover the motion found without springs (shoulder-lift -1.68..-1.14 rad, elbow
# 1.66..3.14 rad) with a margin; the elbow leans on its pi limit mid-transit (folding cuts the gravity
# torque). --set "cost=[{term: effort}]" gives the effort problem, which solves in both formulations
# (tests/test_ur5_springs_electrical.py).
kind: system
name: ur5_springs_electrical
description: UR5 pick-and-place, Hermite parallel springs on shoulder-lift and elbow, min electrical energy
robot: {urdf: robots/ur5_robot.urdf}
actuation:
  - joint: shoulder_pan_joint
    actuator: {model: torque_source}
    drive: &big
      motor: {torque_constant: 0.13, resistance: 0.40, no_load_current: 0.25, rotor_inertia: 3.3e-5}
      transmission: {ratio: 101.0, eta_forward: 0.85, eta_backward: 0.80}
  - joint: shoulder_lift_joint
    actuator: {model: torque_source}
    parallel: {type: hermite, range: [-1.9, -0.9], intervals: 4, curvature_weight: 0.01}
    drive: *big
  - joint: elbow_joint
    actuator: {model: torque_source}
    parallel: {type: hermite, range: [1.4, 3.1416], intervals: 4, curvature_weight: 0.01}
    drive: *big
  - joint: wrist_1_joint
    actuator: {model: torque_source}
    drive: &small
      motor: {torque_constant: 0.07, resistance: 1.1, no_load_current: 0.15, rotor_inertia: 1.0e-5}
      transmission: {ratio: 101.0, eta_forward: 0.80, eta_backward: 0.75}
  - {joint: wrist_2_joint, actuator: {model: torque_source}, drive: *small}
  - {joint: wrist_3_joint, actuator: {model: torque_source}, drive: *small}
phases: [{duration: {final_time: 3.0}}]
cost: [{term: electrical_energy}]
constraints:
  periodic: true
  frame_stops:
    - {frame: tool0, position: [0.55, -0.30, 0.20], window: [0.0, 0.4]}
    - {frame: tool0, position: [0.30, 0.50, 0.40], window: [1.6, 2.0]}
transcription:
  method: hermite_time
  hermite_time: {intervals: 30, quadrature_points: 4, initial_guess: {seed: [0.0, -1.0, 1.0, -1.57, -1.57, 0.0]}}
