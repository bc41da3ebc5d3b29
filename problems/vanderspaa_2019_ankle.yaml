# van der Spaa, Wolfslag & Wisse 2019, section III: the analytic optimal parallel spring of the ankle
# in normal gait (Winter's normal-cadence ensemble averages, per kg), polynomial springs of order 1..20,
# a piecewise polynomial (affine, quadratic, affine) and the smoothed (cam) characteristic (Fig. 4).
# Fields: docs/vanderspaa_2019.md.  Solve: springocp solve problems/vanderspaa_2019_ankle.yaml
kind: gait_spring
name: vanderspaa_2019_ankle
description: Optimal ankle-prosthesis spring from Winter's normal gait (van der Spaa et al. 2019, Figs. 2-4)
data:
  file: null              # null: the shipped copy, springocp/data/winter_normal_gait.csv
  joint: ankle
  repair_outlier: false   # the 94 % ankle moment (0.087) is very likely a slip; kept verbatim by default
  closing_row: drop
processing:
  time_interpolation: spline   # periodic cubic spline in time (or fourier with `harmonics`)
  harmonics: 8
  samples: 200000             # fine time grid: the loss integrals converge to ~1e-5
  eps: 0.01                    # velocity floor [rad/s] at the reversal points
  phase_interpolation: time    # or angle: cubic spline of each phase over the angle (the paper's wording)
springs:
  polynomial_orders: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
  piecewise_breakpoints: null  # null: searched; or [a, b] in rad
  piecewise_search: 24
  smoothing_window: 0.02       # moving-average width [rad] (the paper does not state it)
  characteristic_points: 2000
  check_bins: [50, 200, 1000]
