# Paper map type 3 (section 3.1, Fig. c): hybrid-like.
# The same kind of shape as type 2, but the maximum efficiency from source to
# wheel is only ≈0.35 (`scale`).
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency.
# Regeneration (T < 0) mirrors motoring.
# The numbers are a first guess, to be tuned against the paper's tables.
kind: product
scale: 0.35
speed_knots:
  - [0.0, 0.4]
  - [0.1, 0.65]
  - [0.2, 0.87]
  - [0.3, 0.97]
  - [0.4, 1.0]
  - [0.5, 0.97]
  - [0.7, 0.85]
  - [0.85, 0.72]
  - [1.0, 0.6]
torque_knots:
  - [-1.0, 0.85]
  - [-0.8, 0.97]
  - [-0.65, 1.0]
  - [-0.5, 0.97]
  - [-0.3, 0.78]
  - [-0.1, 0.48]
  - [0.0, 0.35]
  - [0.1, 0.48]
  - [0.3, 0.78]
  - [0.5, 0.97]
  - [0.65, 1.0]
  - [0.8, 0.97]
  - [1.0, 0.85]
