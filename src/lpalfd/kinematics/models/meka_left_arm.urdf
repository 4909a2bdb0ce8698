<?xml version="1.0"?>
<!--
  Meka M3 (A2R4 arm, H2R4 hand) left arm, kinematic chain only (no meshes, no inertia).
  Source: meka_description (Meka Robotics), expanded by hand from
    MEKA_BASIC.urdf.xacro: m3_arm side="L" lr="left" reflect="-1" rotate="1",
      parent "upper", origin xyz="0.0 0.18465 0.2337";
    A2R4_arm_defs.urdf.xacro: joints left_arm_j0 .. left_arm_j6 (limits of the
      lr == 'left' branches; reflect=-1 flips the y of the j2 origin to +0.03175);
    H2R4_hand_defs.urdf.xacro: palm_joint_left (fixed, 0.04414 m below handmount_left).
  Limits are the xacro expressions deg*M_PI/180 evaluated in double precision.
  lpalfd uses base link "upper", active j0..j3, j4..j6 held at 0, tool = origin of
  palm_left (upper arm 0.27857 m, forearm 0.27747 m + 0.04414 m to the palm).
-->
<robot name="meka_left_arm">
  <link name="upper"/>
  <link name="shoulderupper_left"/>
  <link name="shoulderpitch_left"/>
  <link name="bicep_left"/>
  <link name="elbowclevis_left"/>
  <link name="wrist_left"/>
  <link name="w_differential_left"/>
  <link name="handmount_left"/>
  <link name="palm_left"/>

  <!-- shoulder pan: -80 .. 200 deg -->
  <joint name="left_arm_j0" type="revolute">
    <axis xyz="0 -1 0"/>
    <origin xyz="0.0 0.18465 0.2337" rpy="0 0 0"/>
    <parent link="upper"/>
    <child link="shoulderupper_left"/>
    <limit effort="40" velocity="0.5235987755982988" lower="-1.3962634015954636" upper="3.490658503988659"/>
  </joint>
  <!-- -150 .. 24 deg (left) -->
  <joint name="left_arm_j1" type="revolute">
    <axis xyz="-1 0 0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="shoulderupper_left"/>
    <child link="shoulderpitch_left"/>
    <limit effort="40" velocity="0.5235987755982988" lower="-2.6179938779914944" upper="0.41887902047863906"/>
  </joint>
  <!-- -85 .. 85 deg -->
  <joint name="left_arm_j2" type="revolute">
    <axis xyz="0 0 -1"/>
    <origin xyz="0 0.03175 -0.27857" rpy="0 0 0"/>
    <parent link="shoulderpitch_left"/>
    <child link="bicep_left"/>
    <limit effort="20" velocity="0.8726646259971648" lower="-1.4835298641951802" upper="1.4835298641951802"/>
  </joint>
  <!-- -0.278978 .. 132.8175 deg -->
  <joint name="left_arm_j3" type="revolute">
    <axis xyz="0 -1 0"/>
    <origin xyz="0.00502 0 0" rpy="0 0 0"/>
    <parent link="bicep_left"/>
    <child link="elbowclevis_left"/>
    <limit effort="20" velocity="0.8726646259971648" lower="-0.004869084640628741" upper="2.3181026792675685"/>
  </joint>
  <!-- -190.7 .. 19.7 deg (left) -->
  <joint name="left_arm_j4" type="revolute">
    <axis xyz="0 0 -1"/>
    <origin xyz="0 0 -0.27747" rpy="0 0 0"/>
    <parent link="elbowclevis_left"/>
    <child link="wrist_left"/>
    <limit effort="4" velocity="2.6179938779914944" lower="-3.328342883553186" upper="0.3438298626428829"/>
  </joint>
  <!-- -58.83 .. 58.83 deg -->
  <joint name="left_arm_j5" type="revolute">
    <axis xyz="0 -1 0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="wrist_left"/>
    <child link="w_differential_left"/>
    <limit effort="8" velocity="0.6981317007977318" lower="-1.026777198948264" upper="1.026777198948264"/>
  </joint>
  <!-- -60 .. 60 deg -->
  <joint name="left_arm_j6" type="revolute">
    <axis xyz="-1 0 0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="w_differential_left"/>
    <child link="handmount_left"/>
    <limit effort="8" velocity="0.6981317007977318" lower="-1.0471975511965976" upper="1.0471975511965976"/>
  </joint>
  <joint name="palm_joint_left" type="fixed">
    <origin xyz="0 0 -0.04414" rpy="0 0 0"/>
    <parent link="handmount_left"/>
    <child link="palm_left"/>
  </joint>
</robot>
