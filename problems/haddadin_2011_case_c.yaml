# Haddadin et al. 2011, Table 1 case C: PT2 (PD position-controlled) motor + SEA, analytical
# (switching function eqs. 12-13; we use the closed form re-derived from Table 2, see docs).
# Link and spring as case A. Motor values are ours (the paper prints none): B = 0.1 kg m^2,
# K_P = 40 N m/rad, K_D = 2.8 N m s/rad: motor eigenfrequency sqrt(K_P/B) = 20 rad/s, damping 0.7,
# slow enough that the phase shift of the switching times is visible.
kind: elastic_joint
name: haddadin_2011_case_c
description: PT2 position-controlled motor without joint-torque feedback, linear spring
link: {inertia: 1.0}
motor: {model: pt2, velocity_max: 1.0, inertia: 0.1, kp: 40.0, kd: 2.8}
joint: {model: linear, stiffness: 100.0}
horizon: {half_periods: 4}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 400}
switching:
  motor: {arcs: 4, first: min}
  durations: [0.3, 0.314, 0.314, 0.33]
  steps_per_arc: 40
