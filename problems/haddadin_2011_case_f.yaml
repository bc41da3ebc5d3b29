# Haddadin et al. 2011, Table 1 case F: velocity source + variable stiffness K_J(t) in
# [K_min, K_max] as a second control (eqs. 21-33), analytical: the stiffness is bang-bang (eq. 31).
# M = 1 kg m^2 as case A; K_J in [50, 150] N m/rad around case A's 100 (our choice), no deflection
# limit, t_f = 0.8 s (about 1.3 periods at K_max).
kind: elastic_joint
name: haddadin_2011_case_f
description: Velocity source with the joint stiffness as a bang-bang control
link: {inertia: 1.0}
motor: {model: velocity_source, velocity_max: 1.0}
joint: {model: variable_linear, stiffness_min: 50.0, stiffness_max: 150.0}
horizon: {final_time: 0.8}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 400, initial_guess: resonant}
# --set formulation=switching_times: the arc sequence the collocation solution shows (both controls
# bang-bang, eq. 30-31: 8 arcs), durations started off the collocation values.
switching:
  motor:     [max, max, min, min, min, max, max, max]
  stiffness: [min, max, max, min, max, max, min, max]
  durations: [0.05, 0.13, 0.03, 0.14, 0.13, 0.02, 0.17, 0.13]
  steps_per_arc: 30
