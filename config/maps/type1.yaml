# Paper map type 1 (section 3.1, Fig. a): torque-dependent only.
# A highly efficient powertrain at high |torque| with no speed dependency:
#   eta = scale * h(omega/omega_max) * g(T/T_max),  h ≡ 1.
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency.
# g: ≈0.95 (after scale) for |T| >= 0.4 T_max, ≈0.25 at T = 0, rising smoothly between;
# regeneration (T < 0) mirrors motoring.
# The numbers are a first guess, to be tuned against the paper's tables.
kind: product
scale: 0.95
speed_knots:
  - [0.0, 1.0]
  - [1.0, 1.0]
torque_knots:
  - [-1.0, 1.0]
  - [-0.4, 1.0]
  - [-0.25, 0.85]
  - [-0.12, 0.55]
  - [0.0, 0.263]
  - [0.12, 0.55]
  - [0.25, 0.85]
  - [0.4, 1.0]
  - [1.0, 1.0]
