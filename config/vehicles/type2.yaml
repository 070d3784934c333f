# Vehicle type 2 of the paper (Table I): Tesla Model S-like.
# Mass, C_dA, a_max and d_max are the paper's Table I values.
# The drivetrain is the dual-motor Model S (P85D, 2015) lumped into one equivalent motor
# behind the published 9.73:1 reduction: about 930 N·m combined motor torque and about
# 345 kW combined peak power (Tesla's published figures, rounded), 16,000 rpm maximum
# motor speed, 245/45 R19 tyres (loaded radius ≈ 0.352 m). These let the car reach
# Table I's 8 m/s² (930·9.73/0.352/2018 ≈ 12.7 m/s² torque-limited).
# Regenerative limits are not published; 600 N·m and 80 kW are assumptions.
# rotational_mass_kg is 0 so that energies follow the paper's eq. 8 (m alone).
name: "type 2 (Tesla Model S-like)"
mass_kg: 2018
rotational_mass_kg: 0
drag_area_m2: 0.6720
air_density_kg_m3: 1.2
rolling_coefficient: 0.01
gravity_mps2: 9.81
wheel_radius_m: 0.352
gear_ratio: 9.73
max_accel_mps2: 8.0
max_decel_mps2: 2.5
motor:
  peak_torque_nm: 930
  peak_power_w: 345000
  max_speed_rpm: 16000
  regen_torque_nm: 600   # assumption
  regen_power_w: 80000   # assumption
