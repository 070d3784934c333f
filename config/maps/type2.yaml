# Paper map type 2 (section 3.1, Fig. b): speed- and torque-dependent, ICE-like.
#   eta = scale * h(omega/omega_max) * g(T/T_max)
# Shape knots are normalized to a peak of 1; `scale` is the peak efficiency. The paper
# says the maximum of this map is "around 0.35"-0.45 (its text is ambiguous between
# types 2 and 3); we take 0.45.
# Low at low speed (ICE-like: 0.2 of peak at standstill) and at low torque (0.64 of
# peak at T = 0); an island of peak efficiency at 0.4 omega_max and 0.65 T_max;
# falling off at very high speed. Regeneration (T < 0) mirrors motoring.
# Tuned (December 2026) so that the savings of all ten Table III cells land within
# ±10 percentage points of the paper's (see README, "Reproducing the paper").
kind: product
scale: 0.45
speed_knots: [[0.0, 0.2], [0.1, 0.45], [0.2, 0.72], [0.3, 0.95], [0.4, 1.0], [0.5, 0.97], [0.7, 0.85], [0.85, 0.75], [1.0, 0.65]]
torque_knots: [[-1.0, 0.85], [-0.8, 0.97], [-0.65, 1.0], [-0.5, 0.97], [-0.3, 0.86], [-0.1, 0.7], [0.0, 0.64], [0.1, 0.7], [0.3, 0.86], [0.5, 0.97], [0.65, 1.0], [0.8, 0.97], [1.0, 0.85]]
