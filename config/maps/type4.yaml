# Paper map type 4 (section 3.1, Fig. d): depends on motor speed only.
#   eta = scale * h(omega/omega_max)    (g = 1)
# Poor at low speed (0.09 at standstill, 0.45 at 0.2 omega_max ≈ 8.6 m/s for the Leaf),
# peak 0.9 from 0.45 omega_max up.
# Tuned (December 2026) against Table V (see README, "Reproducing the paper").
kind: product
scale: 0.9
speed_knots: [[0.0, 0.1], [0.1, 0.28], [0.2, 0.5], [0.3, 0.75], [0.45, 1.0], [1.0, 0.95]]
torque_knots: [[-1.0, 1.0], [1.0, 1.0]]
