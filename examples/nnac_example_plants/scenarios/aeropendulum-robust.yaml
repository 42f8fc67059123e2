# Aeropendulum (example plug-in, relative degree 2): robust adaptive uL + u_ad + uR
# x1' = x2, x2' = -4 sin(x1) - 0.4 x2 + 2 (u + 0.5 u |u|), y = x1 [rad] (nnac_example_plants.plants.AeroPendulum);
# plant 'aeropendulum' is the name the package registers (entry point of nnac_ros.plants);
# without installing it, name it nnac_example_plants.plants:AeroPendulum with the package on PYTHONPATH.
# c = 3 in b_hat = c u: db/du = 2 (1 + |u|), so (12) |c| > |db/du| / 2 holds for |u| < 2
# (the run stays below 1.1); the paper's c = 2 would break it for every u != 0.
# Every parameter not written here is the schema's default (nnac_ros/core/params.py): the
# paper's Section 5 design (N_L/D_L, G_ad, T(s), n1 = 4, 20 hidden neurons, learning
# rates), a unit step (1 rad) at t = 0 through 2/(s^2 + 1.6 s + 2), x(0) = 0, a 20 s run.
/**:
  ros__parameters:
    c: 3.0
plant_node:
  ros__parameters:
    plant: aeropendulum
    initial_state: [0.0, 0.0]
controller_node:
  ros__parameters:
    mode: robust
