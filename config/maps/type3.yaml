# Paper map type 3 (section 3.1, Fig. c): hybrid-like, "the maximum efficiency from
# source to the wheel is quite small, around 0.35".
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# The same shape as type 2 (speed- and torque-dependent) with its peak at 0.35.
# Tuned (December 2026) against Table IV (see README, "Reproducing the paper").
kind: product
scale: 0.35
speed_knots: [[0.0, 0.2], [0.1, 0.45], [0.2, 0.72], [0.3, 0.95], [0.4, 1.0], [0.5, 0.97], [0.7, 0.85], [0.85, 0.75], [1.0, 0.65]]
torque_knots: [[-1.0, 0.85], [-0.8, 0.97], [-0.65, 1.0], [-0.5, 0.97], [-0.3, 0.86], [-0.1, 0.7], [0.0, 0.64], [0.1, 0.7], [0.3, 0.86], [0.5, 0.97], [0.65, 1.0], [0.8, 0.97], [1.0, 0.85]]
