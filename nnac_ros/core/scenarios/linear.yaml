# Section 5 of the paper: linear compensator uL only (Fig. 3), no unmodelled dynamics
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# the paper's Section 5 values and, where the paper leaves a value open, initial weights
# ~ N(0, weight_scale^2) drawn with numpy default_rng(seed), phi(0) = phi0 = 0, plant
# initial state x(0) = 0, a unit step at t = 0 through 2/(s^2 + 1.6 s + 2), a 20 s run.
plant_node:
  ros__parameters:
    plant: paper
controller_node:
  ros__parameters:
    mode: linear
