# Vehicle type 1 of the paper (Table I): Nissan Leaf-like.
# Mass, C_dA, a_max and d_max are the paper's Table I values.
# Drivetrain figures are the first-generation (2011) Nissan Leaf's published
# specifications, rounded: EM61 synchronous motor 80 kW / 280 N·m, 10,390 rpm maximum
# speed, single reduction 7.94:1, 205/55 R16 tyres (loaded radius ≈ 0.316 m).
# Regenerative limits are not published; 280 N·m and 50 kW are assumptions (the motor's
# own torque limit and a power the 24 kWh pack accepts) and are marked as such.
# rotational_mass_kg is 0 so that energies follow the paper's eq. 8 (m alone).
name: "type 1 (Nissan Leaf-like)"
mass_kg: 1525
rotational_mass_kg: 0
drag_area_m2: 0.6583
air_density_kg_m3: 1.2
rolling_coefficient: 0.01
gravity_mps2: 9.81
wheel_radius_m: 0.316
gear_ratio: 7.94
max_accel_mps2: 4.6
max_decel_mps2: 2.0
motor:
  peak_torque_nm: 280
  peak_power_w: 80000
  max_speed_rpm: 10390
  regen_torque_nm: 280   # assumption: motor torque limit
  regen_power_w: 50000   # assumption
