<?xml version="1.0"?>
<!--
  Human left arm, kinematic skeleton only (no meshes, no inertia).
  Source: lpalfd docs/ARCHITECTURE.md, "Human arm model": the 7-DoF human arm of
  Makondo et al. (Sections 4.2 and 5), upper arm 0.25 m, forearm 0.25 m.
  Torso frame: x forward, y left, z up; shoulder at (0, 0.2, 0). At the zero posture the
  arm points straight forward (+x). The tool point is the wrist centre (origin of the
  link "hand"), where the three wrist axes intersect, so joints 5-7 never move it.
-->
<robot name="human">
  <link name="torso"/>
  <link name="shoulder_pitch_link"/>
  <link name="shoulder_yaw_link"/>
  <link name="upper_arm_link"/>
  <link name="forearm_link"/>
  <link name="forearm_roll_link"/>
  <link name="wrist_flex_link"/>
  <link name="hand"/>

  <!-- positive: arm down -->
  <joint name="shoulder_pitch" type="revolute">
    <origin xyz="0 0.2 0" rpy="0 0 0"/>
    <parent link="torso"/>
    <child link="shoulder_pitch_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="0" velocity="0"/>
  </joint>
  <!-- positive: arm out to the left -->
  <joint name="shoulder_yaw" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="shoulder_pitch_link"/>
    <child link="shoulder_yaw_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="2.2" effort="0" velocity="0"/>
  </joint>
  <!-- roll about the upper arm -->
  <joint name="upper_arm_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="shoulder_yaw_link"/>
    <child link="upper_arm_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.6" upper="2.3" effort="0" velocity="0"/>
  </joint>
  <!-- positive: flexion; at roll 0 the forearm bends inward (toward -y) -->
  <joint name="elbow_flex" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.0" upper="2.5" effort="0" velocity="0"/>
  </joint>
  <joint name="forearm_roll" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="forearm_link"/>
    <child link="forearm_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="0"/>
  </joint>
  <joint name="wrist_flex" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="forearm_roll_link"/>
    <child link="wrist_flex_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="0"/>
  </joint>
  <joint name="wrist_yaw" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="wrist_flex_link"/>
    <child link="hand"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="0" velocity="0"/>
  </joint>
</robot>
