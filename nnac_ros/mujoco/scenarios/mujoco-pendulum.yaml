# MuJoCo pendulum (plant mujoco, r = 2): friction loss, propeller thrust u + 0.5 u |u|; robust law, synthesized design
# The model: nnac_ros/mujoco/models/pendulum.xml, a propeller arm on a hinge with damping and Coulomb friction loss,
# y = the hinge angle [rad].  Needs the extra: pip install 'nnac-ros[mujoco]'.  db/du = 2 (1 + |u|) away from the
# friction (gear 0.1 N m over J = 0.05 kg m^2, times the thrust's slope 1 + |u|): c = 3 has its sign and meets (12)
# |c| > |db/du| / 2 for |u| < 2 (the unit step's |u| stays below 1.2).
#
# Synthesized design (nnac design --synthesize), relative degree 2, bandwidth 3 rad/s, plant mujoco: passes `nnac design --strict`
# nnac design --synthesize --relative-degree 2 --c 3 --bandwidth 3 --plant mujoco --set plant_node.mujoco_model=pkg:nnac_ros/mujoco/models/pendulum.xml --set plant_node.mujoco_actuator=propeller --set plant_node.mujoco_output=joint:hinge --set plant_node.u_map=thrust
# What drove each choice (equation numbers are the paper's; nnac_ros/core/synth.py):
#   k = deg D_L = 1: (17) k >= deg N_L >= r - 1: the least order allowed
#   s^r D_L + N_L = (s + 3)^3: denominator of (16) Hurwitz, every linear pole at the bandwidth
#   N_L/D_L = [27.0, 27.0] / [1.0, 9.0]: the quotient and remainder of that polynomial by s^r (17); D_L(0) != 0, no integrator, since SPR (22) needs Gbar(0) > 0
#   D_ad = [1.0, 30.0]: (18) deg D_ad = k; roots at 10 w_b: stable (14), the high bandwidth of Section 5
#   T = [0.3333333, 1.0]: (20) deg T = k + r - 1 - deg N_ad = 1; real roots (T^-1 step response without overshoot) at 1 w_b: the first of 1, 2, 0.5, 3, 5, 10 w_b with the least LP distance below
#   N_ad = [40.0, 120.0]: the sliding polynomial (s + 3)^1 that the SPR linear programme (22) accepts: margin 0.3 (Re Gbar(jw) >= margin Re 1/(jw/w_b + 1) on the grid, times N_ad's scale); positive coefficients (Hurwitz for k <= 2: (14)); scaled to G_ad(0) = 4
#   c = 3: as given: (12) needs sgn c = sgn(db/du) and |c| > |db/du|/2 of the plant
#   plant_node.mujoco_model=pkg:nnac_ros/mujoco/models/pendulum.xml: asked for with --set (not a condition of the design)
#   plant_node.mujoco_actuator=propeller: asked for with --set (not a condition of the design)
#   plant_node.mujoco_output=joint:hinge: asked for with --set (not a condition of the design)
#   plant_node.u_map=thrust: asked for with --set (not a condition of the design)
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# the paper's Section 5 values (learning rates, eps, 20 hidden neurons, a unit step, 20 s).
/**:
  ros__parameters:
    c: 3.0
plant_node:
  ros__parameters:
    plant: mujoco
    mujoco_model: pkg:nnac_ros/mujoco/models/pendulum.xml
    mujoco_actuator: propeller
    mujoco_output: joint:hinge
    u_map: thrust
controller_node:
  ros__parameters:
    mode: robust
    nl_num: [27.0, 27.0]
    nl_den: [1.0, 9.0]
    nad_num: [40.0, 120.0]
    nad_den: [1.0, 30.0]
    t_num: [0.3333333, 1.0]
