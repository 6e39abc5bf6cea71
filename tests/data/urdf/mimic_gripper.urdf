<?xml version="1.0"?>
<!-- A hand-made test robot for mimic joints (dmoc, tests/data/urdf/README.md): a two-joint
     arm whose wrist follows the elbow (q_wrist = -0.5 q_elbow + 0.3) and a gripper whose
     right finger (q = q_left) and thumb (a revolute joint driven by the prismatic left
     finger: q_thumb = 12.5 q_left - 0.1) follow the left finger. 3 coordinates (shoulder,
     elbow, finger_left), 3 mimic joints, 1 fixed joint. -->
<robot name="mimic_gripper">
  <link name="base"/>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.01 0.02 0.2" rpy="0.1 -0.2 0.3"/>
      <mass value="2.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="-0.002" iyy="0.028" iyz="0.0005" izz="0.004"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 -0.01 0.02" rpy="0 0.05 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0003" iyy="0.011" iyz="0" izz="0.0105"/>
    </inertial>
  </link>
  <link name="wrist_link">
    <inertial>
      <origin xyz="0.03 0 0.01"/>
      <mass value="0.4"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0005" iyz="0.00002" izz="0.0003"/>
    </inertial>
  </link>
  <link name="palm">
    <inertial>
      <origin xyz="0.04 0.005 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0.00001" ixz="0" iyy="0.0002" iyz="0" izz="0.00025"/>
    </inertial>
  </link>
  <link name="left_finger">
    <inertial>
      <origin xyz="0.02 0.01 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.000004" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <link name="right_finger">
    <inertial>
      <origin xyz="0.02 -0.01 0"/>
      <mass value="0.05"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.000004" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
  <link name="thumb">
    <inertial>
      <origin xyz="0.0 0.0 0.03"/>
      <mass value="0.08"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.000005"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0.05 0.4" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="3"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_link"/>
    <origin xyz="0.3 0 0" rpy="0 0 0.1"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="10" velocity="3"/>
    <mimic joint="elbow" multiplier="-0.5" offset="0.3"/>
  </joint>
  <joint name="palm_joint" type="fixed">
    <parent link="wrist_link"/>
    <child link="palm"/>
    <origin xyz="0.06 0 0" rpy="0 0.3 0"/>
  </joint>
  <joint name="finger_left" type="prismatic">
    <parent link="palm"/>
    <child link="left_finger"/>
    <origin xyz="0.08 0.01 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.2"/>
  </joint>
  <joint name="finger_right" type="prismatic">
    <parent link="palm"/>
    <child link="right_finger"/>
    <origin xyz="0.08 -0.01 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="10" velocity="0.2"/>
    <mimic joint="finger_left"/>
  </joint>
  <joint name="finger_thumb" type="revolute">
    <parent link="palm"/>
    <child link="thumb"/>
    <origin xyz="0.05 0 0.02"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="3"/>
    <mimic joint="finger_left" multiplier="12.5" offset="-0.1"/>
  </joint>
</robot>
