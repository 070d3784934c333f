# The vehicle's longitudinal state. SI units.
std_msgs/Header header
# Speed, m/s.
float64 speed_mps
# Acceleration, m/s^2.
float64 accel_mps2
# Odometer, m (any origin; only differences are used).
float64 odometer_m
