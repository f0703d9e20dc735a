<?xml version="1.0"?>
<!--
  The horizontal two-link planar arm of thesis (3.28)-(3.29) as a URDF (eaob_teleop.models.planar_2dof).
  Two revolute joints about z, link lengths l1 = l2 = 1 m, point masses m1 = 1.0 kg and m2 = 2.0 kg at
  the link tips with zero rotational inertia, so theta1 = m1 l1^2 = 1.0 and theta2 = m2 l2^2 = 2.0.
  The joints rotate about z and gravity acts along -z, so g(q) = 0 as in (3.28).
  Each link's frame is its joint frame; the tool frame "tip" is the end of link 2.
-->
<robot name="planar_2dof">
  <link name="base_link"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip"/>
</robot>
