<?xml version="1.0"?>
<!-- A three-joint arm (waist, shoulder, elbow) written for fastarm's demo and tests: thin links
     of aluminium tube with a motor housing at each joint. Part of fastarm; same licence. -->
<robot name="arm3">
  <link name="base"/>
  <link name="waist_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0116" iyz="0" izz="0.0116"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.125 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0053" iyz="0" izz="0.0053"/>
    </inertial>
  </link>
  <link name="tool"/>
  <joint name="waist" type="revolute">
    <parent link="base"/>
    <child link="waist_link"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="40" velocity="3"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="waist_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="1.0" effort="40" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.5" effort="20" velocity="3"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0.25 0 0"/>
  </joint>
</robot>
