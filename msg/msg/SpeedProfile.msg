# The advised speed profile from now to the stop. SI units.
std_msgs/Header header
uint32 stop_id
# Step between setpoints, s.
float64 dt_s
# Speed setpoints from now to the stop, m/s (empty when there is no plan).
float64[] speeds_mps
# Distance to go at each setpoint, m.
float64[] distances_to_go_m
# The advised speed now (dead-banded), m/s.
float64 advised_speed_mps
# Predicted battery energy from now to the stop, J.
float64 predicted_energy_j
# The typical (FTP-75) profile's energy for the whole segment, J.
float64 typical_energy_j
# OPTIMAL, CONVERGING, FALLBACK_PREVIOUS, FALLBACK_DEFAULT, UNREACHABLE, NO_TARGET,
# STALE, INVALID_INPUT, STOP_PASSED, TIME_WENT_BACKWARDS or ARRIVED.
string status
# One line saying why, for logs.
string detail
# SQP iterations of this plan.
uint32 iterations
# Solve time of this plan, s.
float64 solve_time_s
