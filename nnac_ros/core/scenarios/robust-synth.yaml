# Synthesized design (nnac design --synthesize), relative degree 2, bandwidth 3 rad/s, plant paper: passes `nnac design --strict`
# nnac design --synthesize --relative-degree 2 --c 2 --bandwidth 3 --plant paper
# What drove each choice (equation numbers are the paper's; nnac_ros/core/synth.py):
#   k = deg D_L = 1: (17) k >= deg N_L >= r - 1: the least order allowed
#   s^r D_L + N_L = (s + 3)^3: denominator of (16) Hurwitz, every linear pole at the bandwidth
#   N_L/D_L = [27.0, 27.0] / [1.0, 9.0]: the quotient and remainder of that polynomial by s^r (17); D_L(0) != 0, no integrator, since SPR (22) needs Gbar(0) > 0
#   D_ad = [1.0, 30.0]: (18) deg D_ad = k; roots at 10 w_b: stable (14), the high bandwidth of Section 5
#   T = [0.3333333, 1.0]: (20) deg T = k + r - 1 - deg N_ad = 1; real roots (T^-1 step response without overshoot) at 1 w_b: the first of 1, 2, 0.5, 3, 5, 10 w_b with the least LP distance below
#   N_ad = [40.0, 120.0]: the sliding polynomial (s + 3)^1 that the SPR linear programme (22) accepts: margin 0.3 (Re Gbar(jw) >= margin Re 1/(jw/w_b + 1) on the grid, times N_ad's scale); positive coefficients (Hurwitz for k <= 2: (14)); scaled to G_ad(0) = 4
#   c = 2: as given: (12) needs sgn c = sgn(db/du) and |c| > |db/du|/2 of the plant
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# the paper's Section 5 values (learning rates, eps, 20 hidden neurons, a unit step, 20 s).
plant_node:
  ros__parameters:
    plant: paper
controller_node:
  ros__parameters:
    mode: robust
    nl_num: [27.0, 27.0]
    nl_den: [1.0, 9.0]
    nad_num: [40.0, 120.0]
    nad_den: [1.0, 30.0]
    t_num: [0.3333333, 1.0]
