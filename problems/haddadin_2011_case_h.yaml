# Haddadin et al. 2011, Table 1 case H: DLR QA-joint, PT2 motor with joint-torque feedback, bounded
# motor torque (eq. 38) and the stiffness preset sigma as a control (eqs. 36-37, 44), numerical.
# The paper prints the torque law (eq. 36) and the preset range [3, 15] deg but not the inertias, gains
# or limits. Ours, chosen so that the speed gains land in the paper's range (Fig. 8):
#   link inertia M = 1.2 kg m^2 (small-deflection eigenfrequency 9.7 rad/s at sigma = 9 deg),
#   motor inertia B = 0.05 kg m^2, K_P = 5000 N m/rad (about 40x the joint stiffness at 9 deg),
#   K_D = 22 N m s/rad (motor eigenfrequency 316 rad/s, damping 0.7), |tau_m| <= 30 N m,
#   commanded motor velocity 65 deg/s = 1.1345 rad/s (the paper's best speed gain).
# Stiffness adjustment starts from the paper's moderate preset sigma = 9 deg and may only stiffen
# (sigma in [3, 9] deg), the comparison of Sec. 6.2; --set joint.sigma_max=0.2618 opens eq. 44's range.
# --set joint.sigma=0.15708 fixes the preset at 9 deg (the baseline).
kind: elastic_joint
name: haddadin_2011_case_h
description: QA-joint with stiffness adjustment sigma(t) over a fixed 0.6 s horizon
link: {inertia: 1.2}
motor: {model: pt2, velocity_max: 1.1344640137963142, inertia: 0.05, kp: 5000.0, kd: 22.0,
        torque_feedback: true, torque_max: 30.0}
joint: {model: qa, amplitude: 40.0, rate: 15.0, sigma_min: 0.05235987755982988, sigma_max: 0.15707963267948966}
# Collocation: fixed t_f = 0.6 s (about one period at the preset). With sigma as a control and a free
# t_f IPOPT did not converge in 3000 iterations (measured); with sigma fixed a free t_f converges.
horizon: {final_time: 0.6}
formulation: collocation
collocation: {method: hermite_simpson, intervals: 300}
# --set formulation=switching_times: strike out (min), throw (max) at the preset, then from the
# deflection maximum t_b the stiffness law of eq. 47 until launch. The reproduction frees the launch
# time for this one-cycle throw (horizon.final_time=null, final_time_min/max).
switching:
  motor: [min, max, max]
  stiffness: [max, max, eq47]
  durations: [0.3, 0.1, 0.2]
  steps_per_arc: 60
