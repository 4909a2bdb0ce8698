<?xml version="1.0"?>
<!--
  "lanky": a small 4-DoF test arm that lpalfd does not ship (tests/fixtures only).
  Upper arm 0.32 m, forearm 0.28 m with a 0.02 m elbow offset; at the zero posture the
  arm hangs straight down (-z). Its joints come in another order than the human's (turn
  about the vertical first, then lift), and every axis has the opposite sense to the
  human's. Posture mapping (robot = M @ [human; 1]), derived in tests/fixtures/lanky.toml:
    turn = -shoulder_yaw, lift = pi/2 - shoulder_pitch, twist = -upper_arm_roll,
    bend = -elbow_flex.
-->
<robot name="lanky">
  <link name="base"/>
  <link name="turn_link"/>
  <link name="lift_link"/>
  <link name="upper_link"/>
  <link name="fore_link"/>
  <link name="tool"/>

  <joint name="turn" type="revolute">
    <origin xyz="0.02 0.22 0.35" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="turn_link"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.2" upper="1.5" effort="0" velocity="0"/>
  </joint>
  <joint name="lift" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="turn_link"/>
    <child link="lift_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="3.0" effort="0" velocity="0"/>
  </joint>
  <joint name="twist" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="lift_link"/>
    <child link="upper_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.3" upper="2.6" effort="0" velocity="0"/>
  </joint>
  <joint name="bend" type="revolute">
    <origin xyz="0 0.02 -0.32" rpy="0 0 0"/>
    <parent link="upper_link"/>
    <child link="fore_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.5" upper="0.0" effort="0" velocity="0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0 0 -0.28" rpy="0 0 0"/>
    <parent link="fore_link"/>
    <child link="tool"/>
  </joint>
</robot>
