<!--
  progauto: the pick-and-place scene. A KUKA LWR4+ with a two-finger gripper on a table, a
  feeder A and a container B in reach (0.5 m apart, both surfaces 0.10 m above the table),
  and three 4 cm, 0.1 kg boxes on the feeder.

  World frame: the robot's base frame; the table top is z = 0. Sites "feeder_A" (centre of the
  feeder's top, where object_0 rests) and "container_B" (centre of the container's floor).

  Grasping: a weld equality per object (grasp_object_i: gripper <-> object_i), inactive at
  start; the plant activates the one of the object it grasps (with the current relative pose)
  and deactivates it on release. The fingers close visually only (robot geoms do not collide).

  The robot between the BEGIN/END markers is a verbatim copy of lwr4plus.xml (which documents
  every number): Pinocchio's MJCF parser ignores <include>, and reads only the first body
  under <worldbody>, so the robot comes first and the static bodies and free objects after it
  (Pinocchio then ignores them, and the equalities). tests/test_robot.py checks that this
  copy and lwr4plus.xml compile to the same robot.
-->
<mujoco model="progauto_lwr4plus_scene">
  <compiler angle="radian" autolimits="true"/>
  <!-- Sleeping: resting objects leave the pipeline (their contacts cost about 10 us per step);
       the actuated robot never sleeps, and contact, a change of qpos or an active weld to the
       robot wakes an object. -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag sleep="enable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <custom>
    <!-- Home: tool point at (0.55, 0, 0.35) m, tool pointing down (x axis towards -x), elbow
         up, arm in the x-z plane. Gripper closed: a 4 cm gap, the shipped objects' size. -->
    <numeric name="progauto_home" data="0.0 -0.46394 0.0 1.42021 0.0 -1.25744 0.0"/>
    <numeric name="progauto_gripper_closed" data="0.02 0.02"/>
  </custom>

  <worldbody>
    <!-- BEGIN LWR4+ robot (scene.xml carries a verbatim copy of this block) -->
    <body name="lwr_mount">
      <body name="lwr_base" pos="0 0 0">
        <inertial pos="0 0 0.05" mass="1.2" diaginertia="0.0025 0.0025 0.0029"/>
        <geom name="lwr_base_geom" type="cylinder" fromto="0 0 0 0 0 0.102" size="0.07" contype="0" conaffinity="0" rgba="0.35 0.35 0.35 1"/>
        <body name="lwr_link_1" pos="0 0 0.102">
          <joint name="lwr_joint_1" type="hinge" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-176 176" armature="0.1" damping="0"/>
          <inertial pos="0 0.0233 0.1181" mass="4.001" fullinertia="0.027155 0.026702 0.007671 0 0 0.005549"/>
          <geom type="capsule" fromto="0 0 0.02 0 0 0.2085" size="0.065" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
          <body name="lwr_link_2" pos="0 0 0.2085">
            <joint name="lwr_joint_2" type="hinge" axis="0 -1 0" range="-2.094395 2.094395" actuatorfrcrange="-176 176" armature="0.1" damping="0"/>
            <inertial pos="0 -0.0327 0.0737" mass="4.106" fullinertia="0.025404 0.025225 0.007587 0 0 0.00407"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.1915" size="0.065" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
            <body name="lwr_link_3" pos="0 0 0.1915">
              <joint name="lwr_joint_3" type="hinge" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-100 100" armature="0.1" damping="0"/>
              <inertial pos="0 -0.0233 0.1182" mass="3.495" fullinertia="0.02372 0.023325 0.006701 0 0 -0.004847"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.2085" size="0.06" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
              <body name="lwr_link_4" pos="0 0 0.2085">
                <joint name="lwr_joint_4" type="hinge" axis="0 1 0" range="-2.094395 2.094395" actuatorfrcrange="-100 100" armature="0.1" damping="0"/>
                <inertial pos="0 0.0327 0.0737" mass="2.273" fullinertia="0.014063 0.013964 0.0042 0 0 -0.002253"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.1915" size="0.06" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
                <body name="lwr_link_5" pos="0 0 0.1915">
                  <joint name="lwr_joint_5" type="hinge" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-100 100" armature="0.1" damping="0"/>
                  <inertial pos="0 0.0208 0.0862" mass="1.623" fullinertia="0.008937 0.008257 0.003652 0 0 0.002648"/>
                  <geom type="capsule" fromto="0 0 0 0 0 0.1985" size="0.055" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
                  <body name="lwr_link_6" pos="0 0 0.1985">
                    <joint name="lwr_joint_6" type="hinge" axis="0 -1 0" range="-2.094395 2.094395" actuatorfrcrange="-38 38" armature="0.1" damping="0"/>
                    <inertial pos="0 -0.0045 -0.003" mass="0.382" diaginertia="0.00066213 0.00066213 0.0006876"/>
                    <geom type="sphere" size="0.06" contype="0" conaffinity="0" rgba="1 0.45 0 1"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.05" size="0.045" contype="0" conaffinity="0" rgba="0.35 0.35 0.35 1"/>
                    <body name="lwr_link_7" pos="0 0 0.078">
                      <joint name="lwr_joint_7" type="hinge" axis="0 0 1" range="-2.96706 2.96706" actuatorfrcrange="-38 38" armature="0.1" damping="0"/>
                      <inertial pos="0 0 -0.0158" mass="0.621" diaginertia="0.00037778 0.00037778 0.0004968"/>
                      <geom type="cylinder" fromto="0 0 -0.028 0 0 0" size="0.04" contype="0" conaffinity="0" rgba="0.2 0.2 0.2 1"/>
                      <site name="flange" pos="0 0 0" size="0.005" rgba="0 0 1 1"/>
                      <body name="gripper" pos="0 0 0">
                        <inertial pos="0 0 0.03" mass="0.6" diaginertia="0.00048375 0.00048375 0.0006075"/>
                        <geom type="cylinder" fromto="0 0 0 0 0 0.05" size="0.045" contype="0" conaffinity="0" rgba="0.25 0.25 0.3 1"/>
                        <geom type="box" pos="0 0 0.055" size="0.015 0.06 0.005" contype="0" conaffinity="0" rgba="0.25 0.25 0.3 1"/>
                        <site name="ee" pos="0 0 0.12" size="0.006" rgba="1 0 0 1"/>
                        <body name="finger_left" pos="0 0.046 0.1">
                          <joint name="finger_left_joint" type="slide" axis="0 -1 0" range="0 0.038" damping="0"/>
                          <inertial pos="0 0 0" mass="0.25" diaginertia="0.00013633 0.00014167 0.000011333"/>
                          <geom type="box" size="0.01 0.006 0.04" contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>
                        </body>
                        <body name="finger_right" pos="0 -0.046 0.1">
                          <joint name="finger_right_joint" type="slide" axis="0 1 0" range="0 0.038" damping="0"/>
                          <inertial pos="0 0 0" mass="0.25" diaginertia="0.00013633 0.00014167 0.000011333"/>
                          <geom type="box" size="0.01 0.006 0.04" contype="0" conaffinity="0" rgba="0.6 0.6 0.65 1"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <!-- END LWR4+ robot -->

    <light name="sun" pos="0.3 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" pos="0 0 -0.74" size="2 2 0.05" rgba="0.8 0.8 0.8 1"/>
    <body name="table" pos="0.35 0 0">
      <geom name="table_top" type="box" pos="0 0 -0.02" size="0.55 0.6 0.02" rgba="0.55 0.4 0.25 1"/>
      <geom type="box" pos="0.5 0.55 -0.38" size="0.03 0.03 0.34" rgba="0.4 0.3 0.2 1"/>
      <geom type="box" pos="0.5 -0.55 -0.38" size="0.03 0.03 0.34" rgba="0.4 0.3 0.2 1"/>
      <geom type="box" pos="-0.5 0.55 -0.38" size="0.03 0.03 0.34" rgba="0.4 0.3 0.2 1"/>
      <geom type="box" pos="-0.5 -0.55 -0.38" size="0.03 0.03 0.34" rgba="0.4 0.3 0.2 1"/>
    </body>
    <body name="feeder" pos="0.55 -0.25 0.05">
      <geom name="feeder_geom" type="box" size="0.12 0.05 0.05" rgba="0.3 0.3 0.35 1"/>
      <site name="feeder_A" pos="0 0 0.05" size="0.008" rgba="1 1 0 1"/>
    </body>
    <body name="container" pos="0.55 0.25 0.05">
      <geom name="container_floor" type="box" size="0.075 0.075 0.05" rgba="0.3 0.35 0.3 1"/>
      <geom type="box" pos="0.07 0 0.075" size="0.005 0.075 0.025" rgba="0.3 0.35 0.3 1"/>
      <geom type="box" pos="-0.07 0 0.075" size="0.005 0.075 0.025" rgba="0.3 0.35 0.3 1"/>
      <geom type="box" pos="0 0.07 0.075" size="0.065 0.005 0.025" rgba="0.3 0.35 0.3 1"/>
      <geom type="box" pos="0 -0.07 0.075" size="0.065 0.005 0.025" rgba="0.3 0.35 0.3 1"/>
      <site name="container_B" pos="0 0 0.05" size="0.008" rgba="0 1 1 1"/>
    </body>
    <body name="object_0" pos="0.55 -0.25 0.12">
      <freejoint name="object_0_free"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="2.6667e-05 2.6667e-05 2.6667e-05"/>
      <geom name="object_0_geom" type="box" size="0.02 0.02 0.02" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="object_1" pos="0.49 -0.25 0.12">
      <freejoint name="object_1_free"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="2.6667e-05 2.6667e-05 2.6667e-05"/>
      <geom name="object_1_geom" type="box" size="0.02 0.02 0.02" rgba="0.2 0.7 0.3 1"/>
    </body>
    <body name="object_2" pos="0.61 -0.25 0.12">
      <freejoint name="object_2_free"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="2.6667e-05 2.6667e-05 2.6667e-05"/>
      <geom name="object_2_geom" type="box" size="0.02 0.02 0.02" rgba="0.2 0.4 0.85 1"/>
    </body>
  </worldbody>

  <equality>
    <weld name="grasp_object_0" body1="gripper" body2="object_0" active="false" solref="0.01 1"/>
    <weld name="grasp_object_1" body1="gripper" body2="object_1" active="false" solref="0.01 1"/>
    <weld name="grasp_object_2" body1="gripper" body2="object_2" active="false" solref="0.01 1"/>
  </equality>

  <actuator>
    <!-- BEGIN LWR4+ actuators (copied verbatim into scene.xml) -->
    <motor name="lwr_motor_1" joint="lwr_joint_1" gear="1" ctrllimited="true" ctrlrange="-176 176"/>
    <motor name="lwr_motor_2" joint="lwr_joint_2" gear="1" ctrllimited="true" ctrlrange="-176 176"/>
    <motor name="lwr_motor_3" joint="lwr_joint_3" gear="1" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="lwr_motor_4" joint="lwr_joint_4" gear="1" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="lwr_motor_5" joint="lwr_joint_5" gear="1" ctrllimited="true" ctrlrange="-100 100"/>
    <motor name="lwr_motor_6" joint="lwr_joint_6" gear="1" ctrllimited="true" ctrlrange="-38 38"/>
    <motor name="lwr_motor_7" joint="lwr_joint_7" gear="1" ctrllimited="true" ctrlrange="-38 38"/>
    <position name="finger_left_act" joint="finger_left_joint" kp="5000" kv="70" ctrllimited="true" ctrlrange="0 0.038"/>
    <position name="finger_right_act" joint="finger_right_joint" kp="5000" kv="70" ctrllimited="true" ctrlrange="0 0.038"/>
    <!-- END LWR4+ actuators -->
  </actuator>
</mujoco>
