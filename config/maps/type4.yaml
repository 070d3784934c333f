# Paper map type 4 (section 3.1, Fig. d): speed-dependent only.
#   eta = scale * h(omega/omega_max) * g(T/T_max),  g ≡ 1.
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency.
# h: ≈0.3 (after scale) at standstill, rising to ≈0.9 by ≈0.2 omega_max and
# staying high.
# The numbers are a first guess, to be tuned against the paper's tables.
kind: product
scale: 0.9
speed_knots:
  - [0.0, 0.333]
  - [0.05, 0.6]
  - [0.1, 0.8]
  - [0.2, 1.0]
  - [0.7, 1.0]
  - [1.0, 0.97]
torque_knots:
  - [-1.0, 1.0]
  - [1.0, 1.0]
