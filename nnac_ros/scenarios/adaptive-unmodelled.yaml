# Section 5 of the paper: uL + u_ad with the unmodelled state x3 (Fig. 8)
# Values the paper leaves open are stated here: initial weights ~ N(0, weight_scale^2)
# drawn with numpy default_rng(seed); phi(0) = phi0; plant initial state x(0) = 0;
# a unit step at t = 0 through 2/(s^2 + 1.6 s + 2).
/**:
  ros__parameters:
    td: 0.002
    c: 2.0
    relative_degree: 2
    duration: 20.0
plant_node:
  ros__parameters:
    plant: paper_unmodelled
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
    nl_num: [18.0, 16.0, 12.0]
    nl_den: [1.0, 7.0, 0.0]
    nad_num: [50.0, 300.0, 300.0]
    nad_den: [1.0, 30.0, 200.0]
    t_num: [0.5, 1.0]
    hidden: 20
    n1: 4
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
