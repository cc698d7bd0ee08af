<!--
  progauto: a simpler 6-DoF arm (UR5e-like), no gripper. It shows that any MJCF arm with a
  named end-effector site loads (robot.load_robot, dynamics.Dynamics, plant.Plant).

  Kinematics and masses after Universal Robots' published UR5e parameters, in the body
  layout of mujoco_menagerie's ur5e.xml (shoulder 0.163 m, upper arm 0.425 m, forearm
  0.392 m, wrist offsets 0.127 m / 0.1 m / 0.1 m); inertias about the COM as there, all
  diagonal in a principal frame (positive, triangle inequality holds). Geometry: capsules.

  Same conventions as lwr4plus.xml: motors with gear 1 and ctrlrange = torque limits
  (150 Nm on the three large joints, 28 Nm on the wrist), joint damping 0, and
  ASSUMPTION: joint armature 0.1 kg m^2 on every arm joint (reflected motor inertia, value
  chosen for stable explicit 1 kHz torque control; Pinocchio reads it too).

  The base is mounted with an offset and a 180 deg yaw inside the identity wrapper body
  "arm6_mount": Pinocchio ignores the pose of a body placed directly under <worldbody>, not
  of one nested in it. The tool point "ee" is 0.1 m beyond the flange, its z axis along the
  flange normal.
-->
<mujoco model="arm6">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <custom>
    <!-- Home: tool point at (-0.4, 0.05, 0.35) m (in front of the yawed base), tool
         pointing down, elbow up. -->
    <numeric name="progauto_home" data="-0.46334 -1.5607 1.70913 -1.71922 -1.57079 1.10744"/>
  </custom>

  <worldbody>
    <body name="arm6_mount">
      <body name="arm6_base" pos="0.1 -0.05 0.02" quat="0 0 0 1">
        <inertial pos="0 0 0.03" mass="4.0" diaginertia="0.00443333 0.00443333 0.0072"/>
        <geom type="cylinder" fromto="0 0 0 0 0 0.1" size="0.075" contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"/>
        <body name="shoulder_link" pos="0 0 0.163">
          <joint name="shoulder_pan" type="hinge" axis="0 0 1" range="-6.283185 6.283185" actuatorfrcrange="-150 150" armature="0.1" damping="0"/>
          <inertial pos="0 0 0" mass="3.7" diaginertia="0.0102675 0.0102675 0.00666"/>
          <geom type="capsule" fromto="0 0 -0.06 0 0 0.06" size="0.06" contype="0" conaffinity="0" rgba="0.5 0.6 0.7 1"/>
          <body name="upper_arm_link" pos="0 0.138 0" quat="0.7071068 0 0.7071068 0">
            <joint name="shoulder_lift" type="hinge" axis="0 1 0" range="-6.283185 6.283185" actuatorfrcrange="-150 150" armature="0.1" damping="0"/>
            <inertial pos="0 0 0.2125" mass="8.393" diaginertia="0.133886 0.133886 0.0151074"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.425" size="0.055" contype="0" conaffinity="0" rgba="0.5 0.6 0.7 1"/>
            <body name="forearm_link" pos="0 -0.131 0.425">
              <joint name="elbow" type="hinge" axis="0 1 0" range="-3.141593 3.141593" actuatorfrcrange="-150 150" armature="0.1" damping="0"/>
              <inertial pos="0 0 0.196" mass="2.275" diaginertia="0.0311796 0.0311796 0.004095"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.392" size="0.045" contype="0" conaffinity="0" rgba="0.5 0.6 0.7 1"/>
              <body name="wrist_1_link" pos="0 0 0.392" quat="0.7071068 0 0.7071068 0">
                <joint name="wrist_1" type="hinge" axis="0 1 0" range="-6.283185 6.283185" actuatorfrcrange="-28 28" armature="0.1" damping="0"/>
                <inertial pos="0 0.127 0" mass="1.219" diaginertia="0.0025599 0.0025599 0.0021942"/>
                <geom type="capsule" fromto="0 0 0 0 0.127 0" size="0.04" contype="0" conaffinity="0" rgba="0.5 0.6 0.7 1"/>
                <body name="wrist_2_link" pos="0 0.127 0">
                  <joint name="wrist_2" type="hinge" axis="0 0 1" range="-6.283185 6.283185" actuatorfrcrange="-28 28" armature="0.1" damping="0"/>
                  <inertial pos="0 0 0.1" mass="1.219" diaginertia="0.0025599 0.0025599 0.0021942"/>
                  <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.04" contype="0" conaffinity="0" rgba="0.5 0.6 0.7 1"/>
                  <body name="wrist_3_link" pos="0 0 0.1">
                    <joint name="wrist_3" type="hinge" axis="0 1 0" range="-6.283185 6.283185" actuatorfrcrange="-28 28" armature="0.1" damping="0"/>
                    <inertial pos="0 0.0771 0" quat="0.7071068 0 0 0.7071068" mass="0.1889" diaginertia="9.89041e-05 9.89041e-05 0.0001321"/>
                    <geom type="cylinder" fromto="0 0.06 0 0 0.1 0" size="0.038" contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
                    <site name="flange" pos="0 0.1 0" quat="-0.7071068 0.7071068 0 0" size="0.005"/>
                    <site name="ee" pos="0 0.2 0" quat="-0.7071068 0.7071068 0 0" size="0.006" rgba="1 0 0 1"/>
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
    <motor name="shoulder_pan_motor" joint="shoulder_pan" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="shoulder_lift_motor" joint="shoulder_lift" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="elbow_motor" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-150 150"/>
    <motor name="wrist_1_motor" joint="wrist_1" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
    <motor name="wrist_2_motor" joint="wrist_2" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
    <motor name="wrist_3_motor" joint="wrist_3" gear="1" ctrllimited="true" ctrlrange="-28 28"/>
  </actuator>
</mujoco>
