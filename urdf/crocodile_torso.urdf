<?xml version="1.0"?>
<!--
  crocodile_torso.urdf - the simplified three-link model of the redundant-torso quadruped
  (Fig. 1(c) and Table II of the VF-FASA paper). Masses, CoM positions, inertia tensors and joint
  damping are as published, with one reading: the front link's Izz is taken as 128.845e-3 kg m^2,
  Table II's 1288.45e-3 read as a x10 misprint. As printed, that inertia violates the triangle
  inequality (1.28845 > Ixx + Iyy = 0.16184 kg m^2), so no rigid body has it; read this way it is
  valid and follows the rear link's pattern (Iyy ~ Izz >> Ixx for a link long along x).
  crocodile_torso_published.urdf keeps the value as printed. See urdf/README.md for every number's
  source, the evidence for the reading and every assumption (joint placement, frame origins,
  limits, geometry).
  Frames: x forward, y left, z up. Feet are massless frames at the nominal stance of Table II,
  with the ground 200 mm below the base frame.
-->
<robot name="crocodile_torso">
  <material name="torso"><color rgba="0.36 0.50 0.28 1.0"/></material>
  <material name="belly"><color rgba="0.72 0.68 0.45 1.0"/></material>
  <material name="foot"><color rgba="0.15 0.15 0.15 1.0"/></material>

  <!-- base link b: 240 mm long; frame at its geometric centre -->
  <link name="b">
    <inertial>
      <origin xyz="-0.00099 0 0.01146" rpy="0 0 0"/>
      <mass value="6.5"/>
      <inertia ixx="0.05301" ixy="0" ixz="-0.00042" iyy="0.03892" iyz="0" izz="0.0607"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.24 0.16 0.08"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <!-- front torso joint q_f1: lateral bending about the base z axis, at the base's front end -->
  <joint name="q_f1" type="revolute">
    <parent link="b"/>
    <child link="b_f1"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="6"/>
    <dynamics damping="0.007" friction="0"/>
  </joint>

  <!-- front link b_f1 (front torso + head): 183.5 mm; the paper's frame {f1} is taken at the
       link's midpoint, 91.75 mm ahead of the joint, so the CoM (-17.15, 4.70, 0) mm in {f1} is
       (74.60, 4.70, 0) mm in this link frame (origin at the joint). Izz = Table II's 1288.45e-3
       read as 128.845e-3 (x10 misprint; urdf/README.md) -->
  <link name="b_f1">
    <inertial>
      <origin xyz="0.0746 0.0047 0" rpy="0 0 0"/>
      <mass value="6.5"/>
      <inertia ixx="0.02542" ixy="0.00061" ixz="0" iyy="0.13642" iyz="-0.00001" izz="0.128845"/>
    </inertial>
    <visual>
      <origin xyz="0.09175 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1835 0.14 0.07"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <!-- rear torso joint q_h1: lateral bending about the base z axis, at the base's rear end -->
  <joint name="q_h1" type="revolute">
    <parent link="b"/>
    <child link="b_h1"/>
    <origin xyz="-0.12 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="6"/>
    <dynamics damping="0.007" friction="0"/>
  </joint>

  <!-- rear link b_h1 (rear torso + tail): 196.5 mm; frame {h1} at the midpoint, 98.25 mm behind
       the joint, so the CoM (4.54, 4.56, 0) mm in {h1} is (-93.71, 4.56, 0) mm here -->
  <link name="b_h1">
    <inertial>
      <origin xyz="-0.09371 0.00456 0" rpy="0 0 0"/>
      <mass value="7.6"/>
      <inertia ixx="0.03099" ixy="0.01099" ixz="-0.00006" iyy="0.41708" iyz="0" izz="0.4072"/>
    </inertial>
    <visual>
      <origin xyz="-0.09825 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1965 0.14 0.07"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <!-- feet: massless points at the nominal stance, (256, +-219, -200) mm and (-266, +-221.8, -200) mm
       in the base frame at q = 0; each is rigidly attached to the torso link that carries its leg -->
  <joint name="rf_foot_joint" type="fixed">
    <parent link="b_f1"/><child link="rf_foot"/>
    <origin xyz="0.136 -0.219 -0.2" rpy="0 0 0"/>
  </joint>
  <link name="rf_foot">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="lf_foot_joint" type="fixed">
    <parent link="b_f1"/><child link="lf_foot"/>
    <origin xyz="0.136 0.219 -0.2" rpy="0 0 0"/>
  </joint>
  <link name="lf_foot">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="rh_foot_joint" type="fixed">
    <parent link="b_h1"/><child link="rh_foot"/>
    <origin xyz="-0.146 -0.2218 -0.2" rpy="0 0 0"/>
  </joint>
  <link name="rh_foot">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
  <joint name="lh_foot_joint" type="fixed">
    <parent link="b_h1"/><child link="lh_foot"/>
    <origin xyz="-0.146 0.2218 -0.2" rpy="0 0 0"/>
  </joint>
  <link name="lh_foot">
    <visual><geometry><sphere radius="0.02"/></geometry><material name="foot"/></visual>
  </link>
</robot>
