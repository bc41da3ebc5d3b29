# Haddadin et al. 2011, Table 1 case G: velocity source + variable stiffness + constrained
# deflection, numerical. As case F with |phi| <= 0.2 rad (ours) and a horizon of 2 s, long enough to
# reach the limit. Sec. 5.2: with a deflection limit independent of the preset, stiffness changes do not
# help; our bound theta_dot_max + omega_max phi_max = 1 + sqrt(150) 0.2 = 3.449 rad/s (docs).
kind: elastic_joint
name: haddadin_2011_case_g
description: Variable stiffness with a constant deflection limit
link: {inertia: 1.0}
motor: {model: velocity_source, velocity_max: 1.0}
joint: {model: variable_linear, stiffness_min: 50.0, stiffness_max: 150.0, deflection_max: 0.2}
horizon: {final_time: 2.0}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 600, initial_guess: resonant}
