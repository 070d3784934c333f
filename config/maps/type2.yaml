# Paper map type 2 (section 3.1, Fig. b): speed- and torque-dependent, ICE-like.
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency.
# Low at low speed and low torque; an island of peak efficiency (≈0.9) at
# ≈0.3–0.5 omega_max and ≈0.5–0.8 T_max; falling off at very high speed.
# Regeneration (T < 0) mirrors motoring.
# The numbers are a first guess, to be tuned against the paper's tables.
kind: product
scale: 0.9
speed_knots:
  - [0.0, 0.35]
  - [0.1, 0.6]
  - [0.2, 0.85]
  - [0.3, 0.97]
  - [0.4, 1.0]
  - [0.5, 0.97]
  - [0.7, 0.85]
  - [0.85, 0.7]
  - [1.0, 0.55]
torque_knots:
  - [-1.0, 0.85]
  - [-0.8, 0.97]
  - [-0.65, 1.0]
  - [-0.5, 0.97]
  - [-0.3, 0.75]
  - [-0.1, 0.4]
  - [0.0, 0.25]
  - [0.1, 0.4]
  - [0.3, 0.75]
  - [0.5, 0.97]
  - [0.65, 1.0]
  - [0.8, 0.97]
  - [1.0, 0.85]
