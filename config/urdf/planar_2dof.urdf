<?xml version="1.0"?>
<!--
  config/urdf/planar_2dof.urdf: the planar 2-DOF arm of the planar scenario files as a URDF, the
  example robot of the scenario key `model: urdf` (config/scenarios/urdf_planar_2dof.yaml,
  urdf_planar_2dof_bilateral.yaml; README "Your own robot").

  The same arm as eaob_teleop/models/planar_2dof.py with the parameters every planar scenario uses
  (thesis (3.28)-(3.29), 3.7 / 4.3.4.1 / 4.5.4): link lengths l1 = l2 = 1 m, point masses
  m1 = 1.0 kg and m2 = 2.0 kg at the link tips, no rotational inertia of their own, so
  theta = [m1 l1^2, m2 l2^2] = [1.0, 2.0] kg m^2. Both joints turn about z and gravity acts along
  -z (the world z of `model_params.gravity`, default [0, 0, -9.81]), so the arm moves in the
  horizontal plane and g(q) = 0, as in (3.28). Its M(q), C(q, qd) and g(q) equal the closed form
  (test/models/test_urdf_planar_config.py: 1e-9 at random states).

  What the URDF model reads: the joints (revolute / prismatic; continuous joints are not
  supported), their origins and axes, each link's <inertial> (mass, centre of mass, inertia
  tensor about the centre of mass in the <inertial> frame) and the position limits (the safety
  layer's joint range; a missing limit is -pi .. pi). Visual and collision geometry (meshes) is
  never loaded: a mesh file need not exist.

  theta of a link (pinocchio's order): [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
  with c and I about the origin of the link's joint frame: link2 here is
  [2, 2, 0, 0, 0, 0, 2, 0, 0, 2] (c = (1, 0, 0) m, I_yy = I_zz = m c_x^2).
  The tool frame (fk, the task-space walls) is the last frame: "tip", the end of link 2.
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
      <!-- the point mass m1 at the tip of link 1 (l1 = 1 m) -->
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
      <!-- the point mass m2 at the tip of link 2 (l2 = 1 m) -->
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
