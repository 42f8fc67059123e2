<!-- A one-joint pendulum driven by a propeller at its tip (nnac_ros, plant mujoco; scenario mujoco-pendulum).
     The arm hangs from a horizontal hinge (axis y, angle 0 = hanging).  Its inertial is given, not taken from the
     geoms: mass 0.4 kg with its centre 0.05 m below the hinge, inertia 0.05 kg m^2 about the hinge, so that
     J q'' = -m g l sin(q) - beta q' - friction + gear ctrl reads q'' = -3.92 sin(q) - 0.4 q' + 2 ctrl - friction
     (the aeropendulum of examples/nnac_example_plants, with Coulomb friction loss 0.01 N m = 0.2 rad/s^2 added).
     The scenario's u_map: thrust gives ctrl = u + 0.5 u |u|, the propeller's non-affine thrust. -->
<mujoco model="nnac_pendulum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" gravity="0 0 -9.81"/>
  <worldbody>
    <light pos="0 -1 1" dir="0 1 -1"/>
    <geom name="pivot" type="cylinder" fromto="0 -0.03 0 0 0.03 0" size="0.012" contype="0" conaffinity="0"/>
    <body name="arm">
      <inertial pos="0 0 -0.05" mass="0.4" diaginertia="0.049 0.049 0.001"/>
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.02" frictionloss="0.01"/>
      <geom name="rod" type="capsule" fromto="0 0 0.1 0 0 -0.3" size="0.008" contype="0" conaffinity="0"/>
      <geom name="counterweight" type="sphere" pos="0 0 0.1" size="0.025" contype="0" conaffinity="0"/>
      <geom name="propeller" type="box" pos="0 0 -0.3" size="0.06 0.004 0.012" contype="0" conaffinity="0"/>
      <site name="tip" pos="0 0 -0.3"/>
    </body>
  </worldbody>
  <actuator>
    <!-- torque = gear * ctrl: the thrust's moment about the hinge; no ctrl limit (the controller's u_min/u_max) -->
    <motor name="propeller" joint="hinge" gear="0.1"/>
  </actuator>
  <sensor>
    <jointpos name="angle" joint="hinge"/>
    <jointvel name="rate" joint="hinge"/>
  </sensor>
</mujoco>
