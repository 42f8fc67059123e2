<!-- A seven-joint arm with the kinematics of a Franka Emika Panda (nnac_ros, plant mujoco; scenario mujoco-arm-elbow).
     Link offsets as Franka publishes them (0.333, 0.316, 0.0825, 0.384, 0.088, 0.107 m), capsule links with rounded
     masses of the same order (written for nnac_ros, not the vendor's or MuJoCo Menagerie's model: no meshes), a 0.5 kg
     payload at the flange.  Joints 1-3 and 5-7 are held by the model's own position servos (ctrl = the target angle,
     the keyframe "home"); the elbow, joint 4, is driven by a torque motor (ctrl 1 = 20 N m) that the controller
     commands, y = the elbow angle.  The elbow's zero is the arm's home bend (the body elbow_bend turns the forearm by
     -pi/2, Panda's home elbow angle), so that a run starts at y = 0.  Every joint: damping 1 N m s, friction loss
     0.2 N m, armature 0.1 kg m^2.  Every link is gravity-compensated (gravcomp="1"), as a torque-controlled arm's own
     controller does: the motor's torque goes on top of it. -->
<mujoco model="nnac_arm7">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="1" frictionloss="0.2" armature="0.1" range="-2.9 2.9"/>
    <geom type="capsule" size="0.045" contype="0" conaffinity="0" rgba="0.9 0.9 0.92 1"/>
    <position kp="2000" kv="200" ctrlrange="-2.9 2.9" forcerange="-87 87"/>
  </default>
  <worldbody>
    <light pos="0 -1.5 2" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="1 1 0.01" rgba="0.3 0.3 0.3 1"/>
    <geom name="base" fromto="0 0 0 0 0 0.2" size="0.07" mass="0" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.333" gravcomp="1">
      <joint name="joint1"/>
      <geom fromto="0 0 -0.13 0 0 0" size="0.06" mass="4.0"/>
      <body name="link2" quat="1 -1 0 0" gravcomp="1">
        <joint name="joint2" range="-1.76 1.76"/>
        <geom fromto="0 0 0 0 -0.12 0" size="0.06" mass="0.6"/>
        <body name="link3" pos="0 -0.316 0" quat="1 1 0 0" gravcomp="1">
          <joint name="joint3"/>
          <geom fromto="0 0 -0.2 0 0 0" size="0.055" mass="3.2"/>
          <geom fromto="0 0 0 0.0825 0 0" size="0.05" mass="0"/>
          <body name="link4" pos="0.0825 0 0" quat="1 1 0 0" gravcomp="1">
            <joint name="elbow" range="-1.5 1.5"/>
            <geom fromto="0 0 0 -0.0825 0 0" size="0.05" mass="0.6"/>
            <body name="elbow_bend" euler="0 0 -1.5708" gravcomp="1">
              <geom fromto="-0.0825 0 0 -0.0825 0.25 0" size="0.05" mass="3.0"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0" gravcomp="1">
                <joint name="joint5"/>
                <geom fromto="0 0 -0.15 0 0 0" size="0.05" mass="1.2"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <joint name="joint6" range="-0.02 3.75"/>
                  <geom fromto="0 0 0 0.088 0 0" size="0.045" mass="1.7"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0" gravcomp="1">
                    <joint name="joint7"/>
                    <geom fromto="0 0 0 0 0 0.07" size="0.04" mass="0.7"/>
                    <geom name="payload" type="box" pos="0 0 0.107" size="0.04 0.04 0.03" mass="0.5" rgba="0.2 0.5 0.8 1"/>
                    <site name="flange" pos="0 0 0.107"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo1" joint="joint1" kp="4500" kv="450"/>
    <position name="servo2" joint="joint2" kp="4500" kv="450" ctrlrange="-1.76 1.76"/>
    <position name="servo3" joint="joint3" kp="3500" kv="350"/>
    <motor name="elbow_motor" joint="elbow" gear="20"/>
    <position name="servo5" joint="joint5" forcerange="-12 12"/>
    <position name="servo6" joint="joint6" ctrlrange="-0.02 3.75" forcerange="-12 12"/>
    <position name="servo7" joint="joint7" forcerange="-12 12"/>
  </actuator>
  <sensor>
    <jointpos name="elbow_angle" joint="elbow"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="0 0 0 0 0 1.5708 0.7854" ctrl="0 0 0 0 0 1.5708 0.7854"/>
  </keyframe>
</mujoco>
