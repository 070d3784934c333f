# Paper map type 5 (section 3.1, Fig. e): two ridges of high efficiency.
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# h has two peaks (0.15 and 0.45 omega_max, ≈ 6.5 and 19 m/s for the Leaf) with a
# valley of 0.63 between them, poor at very low speed; g is low near zero torque.
# Tuned (December 2026) against Table VI (see README, "Reproducing the paper").
kind: product
scale: 0.95
speed_knots: [[0.0, 0.15], [0.08, 0.42], [0.15, 1.0], [0.3, 0.63], [0.45, 1.0], [0.6, 0.8], [0.8, 0.6], [1.0, 0.5]]
torque_knots: [[-1.0, 0.95], [-0.5, 1.0], [-0.15, 0.75], [0.0, 0.5], [0.15, 0.75], [0.5, 1.0], [1.0, 0.95]]
