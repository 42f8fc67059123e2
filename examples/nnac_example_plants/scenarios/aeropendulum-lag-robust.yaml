# Aeropendulum with a motor lag (example plug-in, relative degree 3): robust adaptive uL + u_ad + uR
# x1' = x2, x2' = -4 sin(x1) - 0.4 x2 + 2 x3, x3' = (u + 0.5 u |u| - x3) / 0.2, y = x1 [rad]
# (nnac_example_plants.plants.LaggedAeroPendulum, registered as 'aeropendulum_lag'), so
# y''' = b(x, u) with db/du = 10 (1 + |u|): c = 15 in b_hat = c u, so that (12)
# |c| > |db/du| / 2 holds for |u| < 2 (the run stays below 1.1).
# A first design by the conventions of the packaged ones, for r = 3 (not from the paper):
# D_L = s^2 + 10 s + 40, N_L = 80 s^2 + 80 s + 32, so s^3 D_L + N_L = (s + 2)^5;
# T(s) = (0.5 s + 1)^2 (degree r - 1, real roots: no overshoot of T^-1), D_ad = D_L,
# N_ad = 40 (s + 2)^2, so Gbar = D_L N_ad T / (D_ad (s^3 D_L + N_L)) = 10 / (s + 2): SPR;
# n1 = 4 (= r + 1); the pre-filter 2 / ((s + 1)(s^2 + 1.6 s + 2)) of order 3 >= r.
# It passes `nnac design`.  Tuned in nnac sim (20 s runs): with the paper's gamma_phi = 0.1 and
# epsilon = 0.9, phi and uR run away and the run diverges (seeds 0-2), as with gamma_phi 0.01
# or 0.001 at epsilon 0.9, 0.001 at epsilon 2 and 0.01 at epsilon 5; gamma_phi = 0.001 with
# epsilon = 5 tracks (seeds 0-5: max |e| over the last 5 s <= 6e-5 rad, no overshoot, 2 %
# settling 8.1-8.6 s): a narrow margin, not a synthesised design.
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# 20 hidden neurons, the paper's gamma_w, gamma_v, a unit step (1 rad) at t = 0, x(0) = 0, a 20 s run.
/**:
  ros__parameters:
    relative_degree: 3
    c: 15.0
plant_node:
  ros__parameters:
    plant: aeropendulum_lag
reference_node:
  ros__parameters:
    filter_den: [1.0, 2.6, 3.6, 2.0]
controller_node:
  ros__parameters:
    mode: robust
    nl_num: [80.0, 80.0, 32.0]
    nl_den: [1.0, 10.0, 40.0]
    nad_num: [40.0, 160.0, 160.0]
    nad_den: [1.0, 10.0, 40.0]
    t_num: [0.25, 1.0, 1.0]
    gamma_phi: 0.001
    epsilon: 5.0
