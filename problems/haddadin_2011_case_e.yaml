# Haddadin et al. 2011, Table 1 case E: PT2 + SEA + joint-torque feedback + constrained deflection
# (eq. 14), numerical. Model as case D; the deflection limit 0.3 rad (ours; the paper prints none)
# binds after about two half periods of resonant pumping, so the optimum is set by the limit
# (Fig. 5: "the optimization aims at the maximal elastic deflection").
kind: elastic_joint
name: haddadin_2011_case_e
description: Case D with |phi| <= 0.3 rad over three periods
link: {inertia: 1.0}
motor: {model: pt2, velocity_max: 1.0, inertia: 0.1, kp: 1000.0, kd: 14.0, torque_feedback: true}
joint: {model: linear, stiffness: 100.0, deflection_max: 0.3}
horizon: {final_time: 1.8849555921538759}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 600}
# --set formulation=switching_times: resonant pumping with six arcs; the deflection limit is enforced
# at every RK4 node (the paper used the penalty of eqs. 42-43 instead).
switching:
  motor: {arcs: 6, first: min}
  durations: [0.3, 0.314, 0.314, 0.314, 0.314, 0.33]
  steps_per_arc: 60
