# Battery energy of the segment. SI units.
std_msgs/Header header
uint32 stop_id
# Predicted battery energy from now to the stop, J.
float64 predicted_energy_j
# Battery energy used so far in the segment, J.
float64 used_energy_j
# The typical (FTP-75) profile's energy for the whole segment, J.
float64 typical_energy_j
# Expected saving of the segment against the typical profile, %.
float64 saving_pct
