# Second plant, relative degree 1 (not in the paper): linear mode
# x1' = -x1 + 0.5 sin(x1) + u + 0.5 u^3 + 0.3 x2, x2' = -2 x2 + x1, y = x1 (nnac_ros.core.plant.FirstOrderPlant).
# Design: N_L/D_L = (10 s + 20)/(s + 1), G_ad = 20 (s + 2)/(s + 3), T(s) = 1, n1 = 3; it passes
# `nnac design --strict` (Gbar SPR, no integrator in D_L so Gbar(0) > 0).
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# the paper's Section 5 values and, where the paper leaves a value open, initial weights
# ~ N(0, weight_scale^2) drawn with numpy default_rng(seed), phi(0) = phi0 = 0, plant
# initial state x(0) = 0, a unit step at t = 0 through 2/(s^2 + 1.6 s + 2), a 20 s run.
/**:
  ros__parameters:
    relative_degree: 1
plant_node:
  ros__parameters:
    plant: first_order
controller_node:
  ros__parameters:
    mode: linear
    nl_num: [10.0, 20.0]
    nl_den: [1.0, 1.0]
    nad_num: [20.0, 40.0]
    nad_den: [1.0, 3.0]
    t_num: [1.0]
    n1: 3
