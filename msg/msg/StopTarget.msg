# The upcoming stop, published by the ADAS stack. SI units.
std_msgs/Header header
# A new id starts a segment; the same id refines the remaining distance.
uint32 stop_id
# Distance from the vehicle to the stop, m.
float64 distance_m
# Target average speed for the segment, m/s (<= 0: use arrival_time).
float64 avg_speed_mps
# Target arrival time (zero: use avg_speed_mps).
builtin_interfaces/Time arrival_time
# Speed limit, m/s (<= 0: the node's default).
float64 speed_limit_mps
