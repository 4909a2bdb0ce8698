<?xml version="1.0"?>
<!--
  Human left arm, kinematic skeleton only (no meshes, no inertia).
  Source: lpalfd docs/ARCHITECTURE.md, "Human arm model": the 7-DoF human arm of
  Makondo et al. (Sections 4.2 and 5), upper arm 0.25 m, forearm 0.25 m.
  Torso frame: x forward, y left, z up; shoulder at (0, 0.2, 0). At the zero posture the
  arm points straight forward (+x). The tool point is the wrist centre (origin of the
  link "hand"), where the three wrist axes intersect, so joints 5-7 never move it.

  Joint ranges: people's active ranges of motion, American Academy of Orthopaedic
  Surgeons, "Joint Motion: Method of Measuring and Recording" (AAOS, 1965), as tabled in
  Norkin & White, "Measurement of Joint Motion: A Guide to Goniometry" (F. A. Davis,
  5th ed. 2016, Appendix A): shoulder flexion 180 deg, extension 60 deg, abduction
  180 deg, internal / external rotation 70 / 90 deg; elbow flexion 150 deg; forearm
  pronation / supination 80 / 80 deg; wrist flexion / extension 80 / 70 deg, radial /
  ulnar deviation 20 / 30 deg. In this chain's angles (pitch about the torso's y axis,
  0 = arm forward, +pi/2 = arm down):
  * shoulder_pitch upper 2.618 = pi/2 + 60 deg of extension (the arm 60 deg behind the
    torso; an ordinary walk swings it ~53 deg behind, which the earlier 2.0 clipped);
    lower -2.0 (flexion to overhead is -pi/2; the margin keeps overhead postures that
    combine flexion and abduction);
  * shoulder_yaw and upper_arm_roll span more than the anatomical ranges because this
    chain's yaw/roll are not the anatomical abduction/rotation angles (a posture has two
    (pitch, yaw, roll) solutions; the projection keeps the one within these limits);
  * elbow_flex [0, 2.618] = 0-150 deg (the projection of directions gives no
    hyperextension);
  * forearm_roll +-1.5 (80 deg), wrist_flex +-1.2, wrist_yaw +-0.5 (held at 0 by
    default).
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
    <limit lower="-2.0" upper="2.618" effort="0" velocity="0"/>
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
    <limit lower="0.0" upper="2.618" effort="0" velocity="0"/>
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
