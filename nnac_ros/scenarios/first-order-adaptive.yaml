# Second plant, relative degree 1 (not in the paper): adaptive mode
# x1' = -x1 + 0.5 sin(x1) + u + 0.5 u^3 + 0.3 x2, x2' = -2 x2 + x1, y = x1 (nnac_ros.core.plant.FirstOrderPlant).
# Design: N_L/D_L = (10 s + 20)/(s + 1), G_ad = 20 (s + 2)/(s + 3), T(s) = 1, n1 = 3; it passes
# `nnac design --strict` (Gbar SPR, no integrator in D_L so Gbar(0) > 0).
# Values the paper leaves open are stated here: initial weights ~ N(0, weight_scale^2)
# drawn with numpy default_rng(seed); phi(0) = phi0; plant initial state x(0) = 0;
# a unit step at t = 0 through 2/(s^2 + 1.6 s + 2).
/**:
  ros__parameters:
    td: 0.002
    c: 2.0
    relative_degree: 1
    duration: 20.0
plant_node:
  ros__parameters:
    plant: first_order
    substeps: 4
    initial_state: [0.0, 0.0, 0.0]
    divergence_bound: 1000.0
reference_node:
  ros__parameters:
    signal: step
    amplitude: 1.0
    start_time: 0.0
    filter_num: [2.0]
    filter_den: [1.0, 1.6, 2.0]
controller_node:
  ros__parameters:
    mode: adaptive
    nl_num: [10.0, 20.0]
    nl_den: [1.0, 1.0]
    nad_num: [20.0, 40.0]
    nad_den: [1.0, 3.0]
    t_num: [1.0]
    hidden: 20
    n1: 3
    gamma_w: 0.9
    gamma_v: 0.9
    gamma_phi: 0.1
    robust_fn: tanh
    robust_form: bounded     # g with min(||zeta||, zeta_max): see controller.robust_gain; 'paper' = as printed
    zeta_max: 5.0
    epsilon: 0.9
    weight_scale: 0.1
    seed: 0
    phi0: 0.0
    smc_alpha: 1.0
    smc_l: 40.0
    u_min: -100.0
    u_max: 100.0
