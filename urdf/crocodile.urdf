<?xml version="1.0"?>
<!--
  crocodile.urdf - the whole crocodile-inspired quadruped of section II.A of the VF-FASA paper:
  base b, front torso link b_f1 with a head (head_pitch), rear torso link b_h1 with a tail
  (tail_pitch, tail_yaw), the two torso joints q_f1 and q_h1 exactly as in crocodile_torso.urdf, and
  four identical sprawling 4-DoF legs (hip yaw, hip roll, knee, ankle; 2 kg each).
  21 actuated DoF, 28.6 kg.

  All joints at zero is the nominal stance: every foot frame is at its Table II position in the base
  frame, (256, +-219, -200) mm at the front and (-266, +-221.8, -200) mm at the rear (right = -y).

  Locking head, tail and legs at zero gives the Table II torso plus the legs:
    b  : Table II exactly (6.5 kg, CoM, inertia).
    b_f1 + head : 6.5 kg, CoM and inertia of Table II, with Izz read as 128.845e-3 kg m^2 (the
                  printed 1288.45e-3 exceeds Ixx + Iyy = 161.84e-3, which no rigid body can have;
                  read as a x10 misprint, as crocodile_torso.urdf does; see urdf/README.md).
    b_h1 + tail : 7.6 kg, CoM and inertia of Table II exactly.
  The b_f1 and b_h1 bodies therefore carry the residual inertia (composite minus head or tail),
  not the inertia of their visual boxes. Every inertia in this file is physically valid.
  See urdf/README.md for every number's source and every assumption.
  Frames: x forward, y left, z up; every link frame is parallel to the base frame at zero.
-->
<robot name="crocodile">
  <material name="torso"><color rgba="0.36 0.50 0.28 1.0"/></material>
  <material name="leg"><color rgba="0.30 0.42 0.24 1.0"/></material>
  <material name="foot"><color rgba="0.15 0.15 0.15 1.0"/></material>

  <!-- base link b: Table II exactly; frame at the base's geometric centre -->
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
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.24 0.16 0.08"/></geometry>
    </collision>
  </link>

  <!-- front torso joint q_f1: as crocodile_torso.urdf -->
  <joint name="q_f1" type="revolute">
    <parent link="b"/>
    <child link="b_f1"/>
    <origin xyz="0.12 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="6"/>
    <dynamics damping="0.007" friction="0"/>
  </joint>
  <!-- front link b_f1 (front torso, without the head): frame at q_f1; the front legs attach here.
       Body = (Table II composite, Izz read as 128.845e-3) minus the head: 5.2 kg at (29.875, 5.875, 0) mm, so
       that b_f1 + head has 6.5 kg at (74.60, 4.70, 0) mm (the Table II CoM (-17.15, 4.70, 0) mm in
       the frame {f1} at the link's midpoint, 91.75 mm ahead of the joint) -->
  <link name="b_f1">
    <inertial>
      <origin xyz="0.029875 0.005875 0" rpy="0 0 0"/>
      <mass value="5.2"/>
      <inertia ixx="0.023910770417" ixy="-0.00075634875" ixz="0" iyy="0.081898200417" iyz="-0.00001" izz="0.073593970833"/>
    </inertial>
    <visual>
      <origin xyz="0.09175 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1835 0.14 0.07"/></geometry>
      <material name="torso"/>
    </visual>
    <collision>
      <origin xyz="0.09175 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1835 0.14 0.07"/></geometry>
    </collision>
  </link>

  <!-- head: pitch about y at the front end of b_f1; a 140 x 100 x 60 mm solid box, 1.3 kg -->
  <joint name="head_pitch" type="revolute">
    <parent link="b_f1"/>
    <child link="head"/>
    <origin xyz="0.1835 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="10" velocity="6"/>
  </joint>
  <link name="head">
    <inertial>
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.001473333333" ixy="0" ixz="0" iyy="0.002513333333" iyz="0" izz="0.003206666667"/>
    </inertial>
    <visual>
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <geometry><box size="0.14 0.1 0.06"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <!-- rear torso joint q_h1: as crocodile_torso.urdf -->
  <joint name="q_h1" type="revolute">
    <parent link="b"/>
    <child link="b_h1"/>
    <origin xyz="-0.12 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="100" velocity="6"/>
    <dynamics damping="0.007" friction="0"/>
  </joint>
  <!-- rear link b_h1 (rear torso, without the tail): frame at q_h1; the hind legs attach here.
       Body = Table II composite minus the tail: 6.4 kg at (-36.311875, 5.415, 0) mm, so that
       b_h1 + tail has 7.6 kg at (-93.71, 4.56, 0) mm (the Table II CoM (4.54, 4.56, 0) mm in the
       frame {h1} at the link's midpoint, 98.25 mm behind the joint) and Table II's inertia -->
  <link name="b_h1">
    <inertial>
      <origin xyz="-0.036311875 0.005415 0" rpy="0 0 0"/>
      <mass value="6.4"/>
      <inertia ixx="0.03042036912" ixy="0.01297918942" ixz="-0.00006" iyy="0.261844452658" iyz="0" izz="0.251934821778"/>
    </inertial>
    <visual>
      <origin xyz="-0.09825 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1965 0.14 0.07"/></geometry>
      <material name="torso"/>
    </visual>
    <collision>
      <origin xyz="-0.09825 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1965 0.14 0.07"/></geometry>
    </collision>
  </link>

  <!-- tail: pitch about y at the rear end of b_h1, then swing (yaw) about z 40 mm further back;
       a 0.2 kg joint housing (cylinder r 30 mm, 40 mm long) and a 1.0 kg tail (solid cylinder
       r 30 mm, 400 mm long) -->
  <joint name="tail_pitch" type="revolute">
    <parent link="b_h1"/>
    <child link="tail_pitch_link"/>
    <origin xyz="-0.1965 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="15" velocity="6"/>
  </joint>
  <link name="tail_pitch_link">
    <inertial>
      <origin xyz="-0.02 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00009" ixy="0" ixz="0" iyy="0.000071666667" iyz="0" izz="0.000071666667"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.04"/></geometry>
      <material name="torso"/>
    </visual>
  </link>
  <joint name="tail_yaw" type="revolute">
    <parent link="tail_pitch_link"/>
    <child link="tail"/>
    <origin xyz="-0.04 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="10" velocity="6"/>
  </joint>
  <link name="tail">
    <inertial>
      <origin xyz="-0.2 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00045" ixy="0" ixz="0" iyy="0.013558333333" iyz="0" izz="0.013558333333"/>
    </inertial>
    <visual>
      <origin xyz="-0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <!-- front right leg (rf): hip on the right side of b_f1; upper leg out along -y, lower leg down -->
  <joint name="rf_hip_joint" type="fixed">
    <parent link="b_f1"/>
    <child link="rf_hip"/>
    <origin xyz="0.136 -0.07 0" rpy="0 0 0"/>
  </joint>
  <link name="rf_hip"/>
  <joint name="rf_hip_yaw" type="revolute">
    <parent link="rf_hip"/>
    <child link="rf_hip_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="20" velocity="6"/>
  </joint>
  <link name="rf_hip_yaw_link">
    <inertial>
      <origin xyz="0 -0.02 0" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000151666667" ixy="0" ixz="0" iyy="0.000177916667" iyz="0" izz="0.000119583333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.02 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.06"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rf_hip_roll" type="revolute">
    <parent link="rf_hip_yaw_link"/>
    <child link="rf_upper_leg"/>
    <origin xyz="0 -0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="40" velocity="6"/>
  </joint>
  <link name="rf_upper_leg">
    <inertial>
      <origin xyz="0 -0.0545 0" rpy="0 0 0"/>
      <mass value="0.85"/>
      <inertia ixx="0.000985008333" ixy="0" ixz="0" iyy="0.000286875" iyz="0" izz="0.000985008333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0545 0" rpy="0 0 0"/>
      <geometry><box size="0.045 0.109 0.045"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rf_knee" type="revolute">
    <parent link="rf_upper_leg"/>
    <child link="rf_lower_leg"/>
    <origin xyz="0 -0.109 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="30" velocity="6"/>
  </joint>
  <link name="rf_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001465316667" ixy="0" ixz="0" iyy="0.001465316667" iyz="0" izz="0.0001573"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.16"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rf_ankle" type="revolute">
    <parent link="rf_lower_leg"/>
    <child link="rf_ankle_link"/>
    <origin xyz="0 0 -0.16" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="10" velocity="6"/>
  </joint>
  <link name="rf_ankle_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.00003215" ixy="0" ixz="0" iyy="0.00003215" iyz="0" izz="0.0000243"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.04"/></geometry>
      <material name="leg"/>
    </visual>
    <!-- the foot sphere's collision, carried by this massive link so that engines which
         derive a missing inertial from geometry do not give the massless foot a mass -->
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="rf_foot_joint" type="fixed">
    <parent link="rf_ankle_link"/>
    <child link="rf_foot"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="rf_foot">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
  </link>

  <!-- front left leg (lf): hip on the left side of b_f1; upper leg out along +y, lower leg down -->
  <joint name="lf_hip_joint" type="fixed">
    <parent link="b_f1"/>
    <child link="lf_hip"/>
    <origin xyz="0.136 0.07 0" rpy="0 0 0"/>
  </joint>
  <link name="lf_hip"/>
  <joint name="lf_hip_yaw" type="revolute">
    <parent link="lf_hip"/>
    <child link="lf_hip_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="20" velocity="6"/>
  </joint>
  <link name="lf_hip_yaw_link">
    <inertial>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000151666667" ixy="0" ixz="0" iyy="0.000177916667" iyz="0" izz="0.000119583333"/>
    </inertial>
    <visual>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.06"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lf_hip_roll" type="revolute">
    <parent link="lf_hip_yaw_link"/>
    <child link="lf_upper_leg"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="40" velocity="6"/>
  </joint>
  <link name="lf_upper_leg">
    <inertial>
      <origin xyz="0 0.0545 0" rpy="0 0 0"/>
      <mass value="0.85"/>
      <inertia ixx="0.000985008333" ixy="0" ixz="0" iyy="0.000286875" iyz="0" izz="0.000985008333"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0545 0" rpy="0 0 0"/>
      <geometry><box size="0.045 0.109 0.045"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lf_knee" type="revolute">
    <parent link="lf_upper_leg"/>
    <child link="lf_lower_leg"/>
    <origin xyz="0 0.109 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="30" velocity="6"/>
  </joint>
  <link name="lf_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001465316667" ixy="0" ixz="0" iyy="0.001465316667" iyz="0" izz="0.0001573"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.16"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lf_ankle" type="revolute">
    <parent link="lf_lower_leg"/>
    <child link="lf_ankle_link"/>
    <origin xyz="0 0 -0.16" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="10" velocity="6"/>
  </joint>
  <link name="lf_ankle_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.00003215" ixy="0" ixz="0" iyy="0.00003215" iyz="0" izz="0.0000243"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.04"/></geometry>
      <material name="leg"/>
    </visual>
    <!-- the foot sphere's collision, carried by this massive link so that engines which
         derive a missing inertial from geometry do not give the massless foot a mass -->
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="lf_foot_joint" type="fixed">
    <parent link="lf_ankle_link"/>
    <child link="lf_foot"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="lf_foot">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
  </link>

  <!-- hind right leg (rh): hip on the right side of b_h1; upper leg out along -y, lower leg down -->
  <joint name="rh_hip_joint" type="fixed">
    <parent link="b_h1"/>
    <child link="rh_hip"/>
    <origin xyz="-0.146 -0.0728 0" rpy="0 0 0"/>
  </joint>
  <link name="rh_hip"/>
  <joint name="rh_hip_yaw" type="revolute">
    <parent link="rh_hip"/>
    <child link="rh_hip_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="20" velocity="6"/>
  </joint>
  <link name="rh_hip_yaw_link">
    <inertial>
      <origin xyz="0 -0.02 0" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000151666667" ixy="0" ixz="0" iyy="0.000177916667" iyz="0" izz="0.000119583333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.02 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.06"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rh_hip_roll" type="revolute">
    <parent link="rh_hip_yaw_link"/>
    <child link="rh_upper_leg"/>
    <origin xyz="0 -0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="40" velocity="6"/>
  </joint>
  <link name="rh_upper_leg">
    <inertial>
      <origin xyz="0 -0.0545 0" rpy="0 0 0"/>
      <mass value="0.85"/>
      <inertia ixx="0.000985008333" ixy="0" ixz="0" iyy="0.000286875" iyz="0" izz="0.000985008333"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.0545 0" rpy="0 0 0"/>
      <geometry><box size="0.045 0.109 0.045"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rh_knee" type="revolute">
    <parent link="rh_upper_leg"/>
    <child link="rh_lower_leg"/>
    <origin xyz="0 -0.109 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="30" velocity="6"/>
  </joint>
  <link name="rh_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001465316667" ixy="0" ixz="0" iyy="0.001465316667" iyz="0" izz="0.0001573"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.16"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="rh_ankle" type="revolute">
    <parent link="rh_lower_leg"/>
    <child link="rh_ankle_link"/>
    <origin xyz="0 0 -0.16" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="10" velocity="6"/>
  </joint>
  <link name="rh_ankle_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.00003215" ixy="0" ixz="0" iyy="0.00003215" iyz="0" izz="0.0000243"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.04"/></geometry>
      <material name="leg"/>
    </visual>
    <!-- the foot sphere's collision, carried by this massive link so that engines which
         derive a missing inertial from geometry do not give the massless foot a mass -->
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="rh_foot_joint" type="fixed">
    <parent link="rh_ankle_link"/>
    <child link="rh_foot"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="rh_foot">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
  </link>

  <!-- hind left leg (lh): hip on the left side of b_h1; upper leg out along +y, lower leg down -->
  <joint name="lh_hip_joint" type="fixed">
    <parent link="b_h1"/>
    <child link="lh_hip"/>
    <origin xyz="-0.146 0.0728 0" rpy="0 0 0"/>
  </joint>
  <link name="lh_hip"/>
  <joint name="lh_hip_yaw" type="revolute">
    <parent link="lh_hip"/>
    <child link="lh_hip_yaw_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="20" velocity="6"/>
  </joint>
  <link name="lh_hip_yaw_link">
    <inertial>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000151666667" ixy="0" ixz="0" iyy="0.000177916667" iyz="0" izz="0.000119583333"/>
    </inertial>
    <visual>
      <origin xyz="0 0.02 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.06"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lh_hip_roll" type="revolute">
    <parent link="lh_hip_yaw_link"/>
    <child link="lh_upper_leg"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="40" velocity="6"/>
  </joint>
  <link name="lh_upper_leg">
    <inertial>
      <origin xyz="0 0.0545 0" rpy="0 0 0"/>
      <mass value="0.85"/>
      <inertia ixx="0.000985008333" ixy="0" ixz="0" iyy="0.000286875" iyz="0" izz="0.000985008333"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0545 0" rpy="0 0 0"/>
      <geometry><box size="0.045 0.109 0.045"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lh_knee" type="revolute">
    <parent link="lh_upper_leg"/>
    <child link="lh_lower_leg"/>
    <origin xyz="0 0.109 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" effort="30" velocity="6"/>
  </joint>
  <link name="lh_lower_leg">
    <inertial>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.001465316667" ixy="0" ixz="0" iyy="0.001465316667" iyz="0" izz="0.0001573"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.022" length="0.16"/></geometry>
      <material name="leg"/>
    </visual>
  </link>
  <joint name="lh_ankle" type="revolute">
    <parent link="lh_lower_leg"/>
    <child link="lh_ankle_link"/>
    <origin xyz="0 0 -0.16" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="10" velocity="6"/>
  </joint>
  <link name="lh_ankle_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.00003215" ixy="0" ixz="0" iyy="0.00003215" iyz="0" izz="0.0000243"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.018" length="0.04"/></geometry>
      <material name="leg"/>
    </visual>
    <!-- the foot sphere's collision, carried by this massive link so that engines which
         derive a missing inertial from geometry do not give the massless foot a mass -->
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
    </collision>
  </link>
  <joint name="lh_foot_joint" type="fixed">
    <parent link="lh_ankle_link"/>
    <child link="lh_foot"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="lh_foot">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="foot"/>
    </visual>
  </link>

</robot>
