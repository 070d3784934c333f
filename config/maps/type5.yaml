# Paper map type 5 (section 3.1, Fig. e): two ridges of high efficiency.
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency.
# h has two separate peaks (≈0.95 after scale) at ≈0.15 and ≈0.45 omega_max with a
# valley of ≈0.6 between them; g is mildly torque-dependent, lowest near T = 0.
# Regeneration (T < 0) mirrors motoring.
# The numbers are a first guess, to be tuned against the paper's tables.
kind: product
scale: 0.95
speed_knots:
  - [0.0, 0.35]
  - [0.05, 0.6]
  - [0.15, 1.0]
  - [0.3, 0.63]
  - [0.45, 1.0]
  - [0.6, 0.8]
  - [0.8, 0.6]
  - [1.0, 0.5]
torque_knots:
  - [-1.0, 0.95]
  - [-0.5, 1.0]
  - [-0.15, 0.8]
  - [0.0, 0.6]
  - [0.15, 0.8]
  - [0.5, 1.0]
  - [1.0, 0.95]
