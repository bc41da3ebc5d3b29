# Haddadin et al. 2011, Table 1 case D: PT2 motor + SEA + joint-torque feedback, numerical.
# Link and spring as case A. Motor values are ours: B = 0.1 kg m^2, K_P = 1000 N m/rad (ten times K_J;
# the paper's footnote 2 puts the real PD stiffness three orders above K_J), K_D = 14 N m s/rad
# (motor eigenfrequency 100 rad/s, damping 0.7).
kind: elastic_joint
name: haddadin_2011_case_d
description: PT2 motor with the elastic torque fed back on the motor inertia (eq. 37 without limits)
link: {inertia: 1.0}
motor: {model: pt2, velocity_max: 1.0, inertia: 0.1, kp: 1000.0, kd: 14.0, torque_feedback: true}
joint: {model: linear, stiffness: 100.0}
horizon: {final_time: 1.2566370614359172}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 400}
switching:
  motor: {arcs: 4, first: min}
  durations: [0.31, 0.314, 0.314, 0.32]
  steps_per_arc: 60
