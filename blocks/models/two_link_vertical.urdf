<?xml version="1.0"?>
<!--
  A vertical planar two-link arm with a payload at the wrist, as a serial chain with its motors
  at the joints (shoulder motor on the ground, elbow motor on the upper arm).

  Plane and convention: the arm moves in the vertical x-z plane (z up); both joints turn about
  the same horizontal axis -y, so seen from the -y side (x to the right, z up) positive angles
  are counter-clockwise. Drake's default gravity g = 9.81 m/s² along -z lies in the plane of
  motion. q = [q1, q2] are the relative joint angles: q1 the upper arm's angle above the
  horizontal +x, q2 the forearm's angle relative to the upper arm; q = 0 is the arm stretched
  horizontally along +x.

  Links (uniform rods: center of mass at half the length, central inertia m l² / 12):
  - link1, upper arm: l1 = 0.5 m, m1 = 4 kg, lc1 = 0.25 m,
    I1 = 4 · 0.5² / 12 = 0.08333333333333333 kg·m².
  - link2, forearm: l2 = 0.4 m, 2.5 kg, center of mass 0.2 m from the elbow,
    2.5 · 0.4² / 12 = 0.03333333333333333 kg·m².
  - payload, welded at the forearm's tip (0.4 m from the elbow): a uniform sphere of 0.5 kg and
    radius 0.05 m, central inertia (2/5) · 0.5 · 0.05² = 0.0005 kg·m².
  Forearm and payload together (one rigid body for the dynamics): m2 = 3 kg,
  lc2 = (2.5 · 0.2 + 0.5 · 0.4) / 3 = 0.23333 m, I2 = 0.0505 kg·m² (parallel axes).
  The mass matrix M_q = [[A + C + 2B cos q2, C + B cos q2], [C + B cos q2, C]] then has
  A = I1 + m1 lc1² + m2 l1² = 1.083333, B = m2 l1 lc2 = 0.35, C = I2 + m2 lc2² = 0.213833 kg·m².
  ixx = iyy = izz for each body: planar motion about y uses iyy only, and equal moments satisfy
  the triangle inequality of a physical inertia.

  Torque limits (<limit effort>, N·m, read by Drake into each JointActuator's effort limit):
  - shoulder: holding the arm stretched horizontally (the worst pose) takes
    g (m1 lc1 + m2 l1 + m2 lc2) = 9.81 · 3.2 = 31.39 N·m; accelerating both joints at 1 rad/s²
    in that pose adds M11 + M12 = (A + C + 2B) + (C + B) = 2.56 N·m: 33.95 N·m. Limit 50 N·m
    (1.47 times that, headroom for the feedback).
  - elbow: holding g m2 lc2 = 6.87 N·m plus M21 + M22 = 2C + B = 0.78 N·m at 1 rad/s²:
    7.64 N·m. Limit 12 N·m (1.57 times that).
  velocity = 3 rad/s: the URDF format requires a speed limit with every <limit>; a continuous
  Drake plant does not enforce it and nothing here reads it.
  The actuators shoulder_motor and elbow_motor apply the joint torques directly
  (mechanicalReduction 1: the actuation matrix is the identity).
  tests/diagrams/test_urdf_arm_vertical.py checks these numbers against Drake's plant.
-->
<robot name="two_link_vertical">
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.08333333333333333" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0"
               izz="0.08333333333333333"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.03333333333333333" ixy="0" ixz="0" iyy="0.03333333333333333" iyz="0"
               izz="0.03333333333333333"/>
    </inertial>
  </link>
  <link name="payload">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="world"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="50.0" velocity="3.0"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="12.0" velocity="3.0"/>
  </joint>
  <joint name="wrist" type="fixed">
    <parent link="link2"/>
    <child link="payload"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <transmission name="shoulder_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="shoulder_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
  <transmission name="elbow_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="elbow_motor">
      <mechanicalReduction>1</mechanicalReduction>
    </actuator>
  </transmission>
</robot>
