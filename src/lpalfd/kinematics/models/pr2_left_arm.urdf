<?xml version="1.0"?>
<!--
  PR2 left arm, kinematic chain only (no meshes, no inertia, no transmissions).
  Source: pr2_description (Willow Garage, BSD), the flattened pr2.urdf: joints
  l_shoulder_pan_joint .. l_wrist_flex_joint and the fixed joints between them, with the
  same origins, axes and hard <limit> lower/upper values. Base link torso_lift_link.
  The tool point used by lpalfd is the origin of l_wrist_flex_link (upper arm 0.400 m,
  forearm 0.321 m, 0.1 m shoulder offset); l_forearm_roll_joint and l_wrist_flex_joint
  are held at 0 (they do not move that point).
-->
<robot name="pr2_left_arm">
  <link name="torso_lift_link"/>
  <link name="l_shoulder_pan_link"/>
  <link name="l_shoulder_lift_link"/>
  <link name="l_upper_arm_roll_link"/>
  <link name="l_upper_arm_link"/>
  <link name="l_elbow_flex_link"/>
  <link name="l_forearm_roll_link"/>
  <link name="l_forearm_link"/>
  <link name="l_wrist_flex_link"/>

  <joint name="l_shoulder_pan_joint" type="revolute">
    <axis xyz="0 0 1"/>
    <origin rpy="0 0 0" xyz="0.0 0.188 0.0"/>
    <parent link="torso_lift_link"/>
    <child link="l_shoulder_pan_link"/>
    <limit effort="30" lower="-0.714601836603" upper="2.2853981634" velocity="2.088"/>
  </joint>
  <joint name="l_shoulder_lift_joint" type="revolute">
    <axis xyz="0 1 0"/>
    <origin rpy="0 0 0" xyz="0.1 0 0"/>
    <parent link="l_shoulder_pan_link"/>
    <child link="l_shoulder_lift_link"/>
    <limit effort="30" lower="-0.5236" upper="1.3963" velocity="2.082"/>
  </joint>
  <joint name="l_upper_arm_roll_joint" type="revolute">
    <axis xyz="1 0 0"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="l_shoulder_lift_link"/>
    <child link="l_upper_arm_roll_link"/>
    <limit effort="30" lower="-0.8" upper="3.9" velocity="3.27"/>
  </joint>
  <joint name="l_upper_arm_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="l_upper_arm_roll_link"/>
    <child link="l_upper_arm_link"/>
  </joint>
  <joint name="l_elbow_flex_joint" type="revolute">
    <axis xyz="0 1 0"/>
    <origin rpy="0 0 0" xyz="0.4 0 0"/>
    <parent link="l_upper_arm_link"/>
    <child link="l_elbow_flex_link"/>
    <limit effort="30" lower="-2.3213" upper="0.00" velocity="3.3"/>
  </joint>
  <joint name="l_forearm_roll_joint" type="continuous">
    <axis xyz="1 0 0"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="l_elbow_flex_link"/>
    <child link="l_forearm_roll_link"/>
    <limit effort="30" velocity="3.6"/>
  </joint>
  <joint name="l_forearm_joint" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <parent link="l_forearm_roll_link"/>
    <child link="l_forearm_link"/>
  </joint>
  <joint name="l_wrist_flex_joint" type="revolute">
    <axis xyz="0 1 0"/>
    <origin rpy="0 0 0" xyz="0.321 0 0"/>
    <parent link="l_forearm_link"/>
    <child link="l_wrist_flex_link"/>
    <limit effort="10" lower="-2.18" upper="0.0" velocity="3.078"/>
  </joint>
</robot>
