<!--
  progauto: KUKA LWR4+ (7 DoF) with a two-finger parallel gripper, for torque control at 1 kHz.

  The project's own model, with primitive geometry. Sources and choices
  (see /work/shared/robots/kuka_lwr4plus.md):

  Kinematics: kuka-isir/rtt_lwr offsets. All joint frames parallel at q = 0, z along the arm.
    J1 +z 0.102 above the base, J2 -y +0.2085, J3 +z +0.1915, J4 +y +0.2085, J5 +z +0.1915,
    J6 -y +0.1985, J7 +z +0.078 (the flange is the J7 frame). Base to flange 1.1785 m.

  Masses: the Gaz et al. 2016 split (4.19, 4.30, 3.66, 2.38, 1.70, 0.40, 0.65 kg, sum 17.28 kg)
    scaled by 16.5 / 17.28 = 0.9549 to a 16.5 kg arm (links 1-7), the middle of the
    commonly quoted 16-17 kg. Base 1.2 kg (Gaz; static, no dynamic effect).

  Centres of mass: kuka-isir/rtt_lwr, link frame (= the frame of the joint driving the link).

  Inertias about the COM (kg m^2), link frame axes:
    L2-L5: kuka-isir/rtt_lwr values scaled by (our mass / rtt_lwr mass): a link of the same
      shape and density distribution has inertia proportional to its mass.
    L1: the rtt_lwr L1 inertia is about ten times its mirror link L3 (a typo there); L1 here
      mirrors L3 (same diagonal, Iyz sign flipped as the COM's y is), scaled to L1's mass.
    L6: solid cylinder r 0.06 m, length 0.10 m along z. L7: solid cylinder r 0.04 m,
      length 0.05 m (the flange), since the rtt_lwr L6/L7 values are implausibly large.
    Every inertia is positive definite and meets the triangle inequality
    (tests/test_robot.py checks it on the compiled model).

  Joint limits: position +-170/+-120 deg, torque 176, 176, 100, 100, 100, 38, 38 Nm
    (CentroEPiaggio/kuka-lwr). Velocity limits (110, 110, 128, 128, 204, 184, 184 deg/s) are not
    enforced by the simulation; they are listed here for the controller's use.

  ASSUMPTION: joint armature 0.1 kg m^2 on every arm joint. No public value exists for the
    LWR4+ reflected motor inertia; some armature is needed for stable explicit 1 kHz torque
    control of the light distal links, and 0.1 kg m^2 was stable in a 7-DoF prototype.
    Pinocchio reads the same value into model.armature, so both sides agree.
  Joint damping and friction: 0 (the controller damps).

  Gripper (stand-in for the Barrett BH8 hand, about 1.2 kg): palm 0.60 kg (solid cylinder
    r 0.045 m, 0.06 m long) fixed to the flange, two 0.25 kg fingers (solid boxes
    0.02 x 0.012 x 0.08 m) on slide joints, total 1.10 kg. Finger joint 0 = fully open (the
    reference position Pinocchio locks them at); closing is positive, up to 0.038 m each.
    Finger servo kp 5000 N/m, kv 70 N s/m (critically damped for 0.25 kg, 22 Hz): the
    BH8's fingers are driven through worm gears and do not yield to the arm's motion; with
    the earlier kp 200 / kv 10 (4.5 Hz) they swung under the arm's accelerations, a wrench
    the controller's locked-finger model does not contain (2.2 N on Fig. 8 seed 0; the
    stiffer servo took its energy residual from 0.028 to 0.020 J, benches/energy_analysis.py;
    README, Known limits).
    Tool point: site "ee", 0.12 m beyond the flange, between the fingertips, z axis along the
    approach direction.

  Robot geoms do not collide (contype = conaffinity = 0): grasping is a weld equality
    (see scene.xml), closing the fingers is visual.

  Pinocchio (buildModelFromMJCF) reads this file too: keep the robot the first body under
  <worldbody>, inside the identity wrapper body "lwr_mount" (Pinocchio ignores the pose of a
  body placed directly under <worldbody>), with explicit <inertial> everywhere, and no
  <keyframe> (Pinocchio rejects keyframes whose size differs from its own model, which is
  the case in scenes with free bodies). The home configuration is the custom numeric
  "progauto_home" (radians, one value per arm joint), the closed finger positions
  "progauto_gripper_closed" (metres, one per finger joint).

  scene.xml holds a verbatim copy of this robot (Pinocchio ignores <include>);
  tests/test_robot.py checks that the two compile to the same robot.
-->
<mujoco model="lwr4plus">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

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
  </worldbody>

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
