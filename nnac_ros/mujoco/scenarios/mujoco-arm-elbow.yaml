# MuJoCo arm, elbow (plant mujoco, r = 2): a 7-joint arm, the other joints held by the model's position servos
# The model: nnac_ros/mujoco/models/arm7.xml, Panda kinematics with capsule links, a 0.5 kg payload, gravity
# compensated; y = the elbow angle [rad] from the home bend (keyframe home), u = the elbow motor's torque / 20 N m;
# joints 1-3 and 5-7 held at home by their position servos (kp 2000-4500).  Needs the extra: pip install
# 'nnac-ros[mujoco]'.  db/du at home about 50 (20 N m over the elbow's inertia with armature): c = 30 has its sign
# and meets (12) |c| > |db/du| / 2.
#
# Synthesized design (nnac design --synthesize), relative degree 2, bandwidth 3 rad/s, plant mujoco: passes `nnac design --strict`
# nnac design --synthesize --relative-degree 2 --c 30 --bandwidth 3 --plant mujoco --set plant_node.mujoco_model=pkg:nnac_ros/mujoco/models/arm7.xml --set plant_node.mujoco_actuator=elbow_motor --set plant_node.mujoco_output=joint:elbow --set plant_node.mujoco_keyframe=home
# What drove each choice (equation numbers are the paper's; nnac_ros/core/synth.py):
#   k = deg D_L = 1: (17) k >= deg N_L >= r - 1: the least order allowed
#   s^r D_L + N_L = (s + 3)^3: denominator of (16) Hurwitz, every linear pole at the bandwidth
#   N_L/D_L = [27.0, 27.0] / [1.0, 9.0]: the quotient and remainder of that polynomial by s^r (17); D_L(0) != 0, no integrator, since SPR (22) needs Gbar(0) > 0
#   D_ad = [1.0, 30.0]: (18) deg D_ad = k; roots at 10 w_b: stable (14), the high bandwidth of Section 5
#   T = [0.3333333, 1.0]: (20) deg T = k + r - 1 - deg N_ad = 1; real roots (T^-1 step response without overshoot) at 1 w_b: the first of 1, 2, 0.5, 3, 5, 10 w_b with the least LP distance below
#   N_ad = [40.0, 120.0]: the sliding polynomial (s + 3)^1 that the SPR linear programme (22) accepts: margin 0.3 (Re Gbar(jw) >= margin Re 1/(jw/w_b + 1) on the grid, times N_ad's scale); positive coefficients (Hurwitz for k <= 2: (14)); scaled to G_ad(0) = 4
#   c = 30: as given: (12) needs sgn c = sgn(db/du) and |c| > |db/du|/2 of the plant
#   plant_node.mujoco_model=pkg:nnac_ros/mujoco/models/arm7.xml: asked for with --set (not a condition of the design)
#   plant_node.mujoco_actuator=elbow_motor: asked for with --set (not a condition of the design)
#   plant_node.mujoco_output=joint:elbow: asked for with --set (not a condition of the design)
#   plant_node.mujoco_keyframe=home: asked for with --set (not a condition of the design)
# Every parameter not written here is the schema's default (nnac_ros/core/params.py):
# the paper's Section 5 values (learning rates, eps, 20 hidden neurons, a unit step, 20 s).
/**:
  ros__parameters:
    c: 30.0
plant_node:
  ros__parameters:
    plant: mujoco
    mujoco_model: pkg:nnac_ros/mujoco/models/arm7.xml
    mujoco_actuator: elbow_motor
    mujoco_output: joint:elbow
    mujoco_keyframe: home
controller_node:
  ros__parameters:
    mode: robust
    nl_num: [27.0, 27.0]
    nl_den: [1.0, 9.0]
    nad_num: [40.0, 120.0]
    nad_den: [1.0, 30.0]
    t_num: [0.3333333, 1.0]
