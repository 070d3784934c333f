# Loss model `loss-leaf`: PM synchronous motor + inverter, Nissan Leaf-like
# (EM61: 80 kW, 280 N·m, 10,390 rpm; the range comes from the vehicle's motor limits).
#
#   P_loss(omega, T) = k_cu*T^2 + k_h*omega + k_e*omega^2 + T_fric*omega + P_0   [W]
#   P_bat            = T*omega + P_loss       (motoring and regenerating alike)
#
# Choice of the coefficients (assumptions, not published data):
# * k_cu: 6.3 kW of current-dependent loss (winding copper + inverter conduction) at
#   the 280 N·m peak torque -> 0.08 W/(N·m)^2.
# * k_h, k_e, T_fric: iron loss about 4.7 kW and friction/windage about 0.3 kW at
#   the 10,390 rpm (1088 rad/s) maximum speed; 1.25 kW in total at 3000 rpm, T = 0.
# * P_0: 350 W of inverter switching/gate-drive and auxiliary draw at standstill.
#
# Resulting equivalent efficiency (P_mech/P_bat motoring, P_bat/P_mech regenerating):
#   speed    torque   P_mech    P_loss   motoring  regen
#   5800 rpm 132 N·m  80.0 kW   3.8 kW   0.955 (peak within the 80 kW envelope)
#   6000 rpm 127 N·m  79.8 kW   3.8 kW   0.955     0.952
#   3000 rpm 140 N·m  44.0 kW   2.8 kW   0.940     0.936
#   2730 rpm 280 N·m  80.0 kW   7.4 kW   0.915     0.907  (base point, peak torque)
#  10000 rpm  70 N·m  73.3 kW   5.1 kW   0.935     0.930
#   3000 rpm  28 N·m   8.8 kW   1.3 kW   0.870     0.851  (10 % load)
#   1000 rpm  28 N·m   2.9 kW   0.67 kW  0.813     0.770  (10 % load, low speed)
#   1000 rpm 280 N·m  29.3 kW   6.9 kW   0.810     0.765
kind: loss
copper_w_per_nm2: 0.08       # k_cu, W/(N·m)^2
hysteresis_w_per_rad_s: 2.0  # k_h, W/(rad/s)
eddy_w_per_rad_s2: 0.0018    # k_e, W/(rad/s)^2
friction_torque_nm: 0.3      # T_fric, N·m
constant_w: 350              # P_0, W
