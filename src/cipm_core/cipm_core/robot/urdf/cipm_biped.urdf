<?xml version="1.0"?>
<!--
  cipm_biped: the 12-DOF small humanoid of the CIPM paper (Table I, Fig. 1).

  This file is the one source of truth for the robot: the simulator loads it and
  cipm_core.robot.description reads link lengths, joint axes, limits and masses from it.

  From the paper (Table I): thigh 0.12 m, shank 0.12 m, each leg (lower limb) 1.10 kg,
  trunk and waist 1.20 kg, hip width 0.06 m (distance between the two hip joint centres).
  Total mass 3.40 kg.

  Not given in the paper, chosen here (docs/design.md section 1):
  - Mass split of a leg, servos lumped where they sit: hip block (hip roll + hip pitch servos)
    0.30 kg, thigh (frame + knee servo) 0.30 kg, shank 0.22 kg, ankle block (ankle pitch +
    roll servos) 0.16 kg, foot 0.12 kg.  Trunk and waist: pelvis (base_link) 0.30 kg, waist
    cross 0.05 kg, torso 0.85 kg.  With all joints at zero the whole-body COM lies about
    0.045 m below the hip axis, i.e. about 0.225 m above the ground.
  - Ankle height 0.03 m (ankle axes above the sole), foot 0.09 x 0.05 m centred under the
    ankle; hip axis 0.27 m above the ground with straight legs.
  - Every link is a uniform box; its <inertial> is that box's: mass m, COM at the box centre,
    Ixx = m (b^2 + c^2) / 12, Iyy = m (a^2 + c^2) / 12, Izz = m (a^2 + b^2) / 12 for a box
    of size a x b x c [m] (x, y, z), in [kg m^2].  The collision and visual boxes are the same
    boxes.  Load in PyBullet with URDF_USE_INERTIA_FROM_FILE (otherwise it recomputes them).
  - Joints (order used by every joint array, docs/contract.md): waist_pitch, waist_roll,
    then per leg (l_, r_) hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll from the pelvis
    to the foot.  Pitch axes +y, roll axes +x, angles by the right-hand rule.  Hip roll and
    hip pitch axes intersect at the hip joint centre; ankle pitch and roll axes intersect at
    the ankle joint centre (analytic leg IK).
  - Limits of small humanoid servos: leg joints effort 6.0 N m (docs/design.md section 7: 5 N m walked,
    2 N m fell), velocity 10 rad/s (no-load speed about 0.1 s/60 deg, typical of small-humanoid
    hobby servos; the fast paper walk, S = 0.12 m, T = 0.6 s, needs up to 8.7 rad/s at the
    swing knee); waist joints 3.0 N m, 6.0 rad/s.  Position limits [rad]: hip roll +-0.6, hip pitch -1.6 .. 1.0 (negative swings
    the thigh forward), knee 0 .. 2.3 (0 straight, no hyperextension), ankle pitch +-1.2,
    ankle roll +-0.6, waist pitch +-0.5, waist roll +-0.4.
  - Joint damping 0.05 N m s/rad and friction 0.01 N m (docs/design.md section 7: 1.0 N m s/rad made the
    prototype fall, 0.1 was fine).
-->
<robot name="cipm_biped">
  <material name="grey"><color rgba="0.7 0.7 0.7 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.25 1"/></material>
  <material name="blue"><color rgba="0.2 0.35 0.8 1"/></material>
  <material name="red"><color rgba="0.8 0.25 0.2 1"/></material>
  <!-- Pelvis: carries both hips and the waist. Uniform box 0.06 x 0.10 x 0.04 m, 0.30 kg, centred on the link origin (the midpoint of the two hip joint centres), so the base inertial frame coincides with the base_link frame. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="2.900000e-04" ixy="0" ixz="0" iyy="1.300000e-04" iyz="0" izz="3.400000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.1 0.04"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.1 0.04"/></geometry>
    </collision>
  </link>
  <!-- Waist pitch (paper joint 1), 0.035 m above the hip axis. Axis +y. -->
  <joint name="waist_pitch" type="revolute">
    <parent link="base_link"/>
    <child link="waist_link"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="3" velocity="6"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Waist cross between the two waist servos: box 0.03 x 0.03 x 0.02 m, 0.05 kg. -->
  <link name="waist_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="5.416667e-06" ixy="0" ixz="0" iyy="5.416667e-06" iyz="0" izz="7.500000e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.02"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.02"/></geometry>
    </collision>
  </link>
  <!-- Waist roll (paper joint 2), axis +x, intersecting the waist pitch axis. -->
  <joint name="waist_roll" type="revolute">
    <parent link="waist_link"/>
    <child link="torso"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" effort="3" velocity="6"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Trunk (with whatever the paper's robot carries above the waist): box 0.07 x 0.12 x 0.15 m, 0.85 kg, centre 0.085 m above the waist axes. -->
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <mass value="0.85"/>
      <inertia ixx="2.613750e-03" ixy="0" ixz="0" iyy="1.940833e-03" iyz="0" izz="1.367083e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.07 0.12 0.15"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.085" rpy="0 0 0"/>
      <geometry><box size="0.07 0.12 0.15"/></geometry>
    </collision>
  </link>
  <!-- ===================== left leg (1.10 kg) ===================== -->
  <!-- Left hip roll, axis +x, at the hip joint centre (y = 0.03 m: hip width 0.06 m). -->
  <joint name="l_hip_roll" type="revolute">
    <parent link="base_link"/>
    <child link="l_hip_link"/>
    <origin xyz="0 0.03 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Hip block: the hip roll and hip pitch servos with their U-bracket, box 0.05 x 0.04 x 0.05 m, 0.30 kg, centred on the hip joint centre. -->
  <link name="l_hip_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.025000e-04" ixy="0" ixz="0" iyy="1.250000e-04" iyz="0" izz="1.025000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.05"/></geometry>
    </collision>
  </link>
  <!-- Hip pitch, axis +y, intersecting the hip roll axis (negative = thigh swings forward). -->
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_hip_link"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Thigh: frame plus the knee servo, box 0.04 x 0.04 x 0.12 m, 0.30 kg, from the hip to the knee. -->
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="4.000000e-04" ixy="0" ixz="0" iyy="4.000000e-04" iyz="0" izz="8.000000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
    </collision>
  </link>
  <!-- Knee, axis +y, 0.12 m (thigh length) below the hip; 0 = straight, positive = flexed (shank swings back), no hyperextension. -->
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.3" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Shank: frame, box 0.04 x 0.04 x 0.12 m, 0.22 kg, from the knee to the ankle. -->
  <link name="l_shank">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.22"/>
      <inertia ixx="2.933333e-04" ixy="0" ixz="0" iyy="2.933333e-04" iyz="0" izz="5.866667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
    </collision>
  </link>
  <!-- Ankle pitch, axis +y, 0.12 m (shank length) below the knee. -->
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_shank"/>
    <child link="l_ankle_link"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Ankle block: the ankle pitch and roll servos, box 0.04 x 0.04 x 0.03 m, 0.16 kg, centred on the ankle joint centre. -->
  <link name="l_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="3.333333e-05" ixy="0" ixz="0" iyy="3.333333e-05" iyz="0" izz="4.266667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </collision>
  </link>
  <!-- Ankle roll, axis +x, intersecting the ankle pitch axis. -->
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_ankle_link"/>
    <child link="l_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Foot: sole plate 0.09 x 0.05 x 0.01 m, 0.12 kg, centred under the ankle, its underside 0.03 m (ankle height) below the ankle axes. The only link meant to touch the ground. -->
  <link name="l_foot">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.600000e-05" ixy="0" ixz="0" iyy="8.200000e-05" iyz="0" izz="1.060000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><box size="0.09 0.05 0.01"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><box size="0.09 0.05 0.01"/></geometry>
    </collision>
  </link>
  <!-- Sole frame: on the underside of the foot, under the ankle, z up. -->
  <joint name="l_sole_joint" type="fixed">
    <parent link="l_foot"/>
    <child link="l_sole"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/>
  </joint>
  <link name="l_sole">
    <!-- A frame only: an explicit zero mass, or PyBullet would give it 1 kg. -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <!-- ===================== right leg (1.10 kg) ===================== -->
  <!-- Right hip roll, axis +x, at the hip joint centre (y = -0.03 m: hip width 0.06 m). -->
  <joint name="r_hip_roll" type="revolute">
    <parent link="base_link"/>
    <child link="r_hip_link"/>
    <origin xyz="0 -0.03 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Hip block: the hip roll and hip pitch servos with their U-bracket, box 0.05 x 0.04 x 0.05 m, 0.30 kg, centred on the hip joint centre. -->
  <link name="r_hip_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.025000e-04" ixy="0" ixz="0" iyy="1.250000e-04" iyz="0" izz="1.025000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.04 0.05"/></geometry>
    </collision>
  </link>
  <!-- Hip pitch, axis +y, intersecting the hip roll axis (negative = thigh swings forward). -->
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_hip_link"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Thigh: frame plus the knee servo, box 0.04 x 0.04 x 0.12 m, 0.30 kg, from the hip to the knee. -->
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="4.000000e-04" ixy="0" ixz="0" iyy="4.000000e-04" iyz="0" izz="8.000000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
    </collision>
  </link>
  <!-- Knee, axis +y, 0.12 m (thigh length) below the hip; 0 = straight, positive = flexed (shank swings back), no hyperextension. -->
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.3" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Shank: frame, box 0.04 x 0.04 x 0.12 m, 0.22 kg, from the knee to the ankle. -->
  <link name="r_shank">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.22"/>
      <inertia ixx="2.933333e-04" ixy="0" ixz="0" iyy="2.933333e-04" iyz="0" izz="5.866667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.12"/></geometry>
    </collision>
  </link>
  <!-- Ankle pitch, axis +y, 0.12 m (shank length) below the knee. -->
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_shank"/>
    <child link="r_ankle_link"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Ankle block: the ankle pitch and roll servos, box 0.04 x 0.04 x 0.03 m, 0.16 kg, centred on the ankle joint centre. -->
  <link name="r_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.16"/>
      <inertia ixx="3.333333e-05" ixy="0" ixz="0" iyy="3.333333e-05" iyz="0" izz="4.266667e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.03"/></geometry>
    </collision>
  </link>
  <!-- Ankle roll, axis +x, intersecting the ankle pitch axis. -->
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_ankle_link"/>
    <child link="r_foot"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="6" velocity="10"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <!-- Foot: sole plate 0.09 x 0.05 x 0.01 m, 0.12 kg, centred under the ankle, its underside 0.03 m (ankle height) below the ankle axes. The only link meant to touch the ground. -->
  <link name="r_foot">
    <inertial>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="2.600000e-05" ixy="0" ixz="0" iyy="8.200000e-05" iyz="0" izz="1.060000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><box size="0.09 0.05 0.01"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><box size="0.09 0.05 0.01"/></geometry>
    </collision>
  </link>
  <!-- Sole frame: on the underside of the foot, under the ankle, z up. -->
  <joint name="r_sole_joint" type="fixed">
    <parent link="r_foot"/>
    <child link="r_sole"/>
    <origin xyz="0 0 -0.03" rpy="0 0 0"/>
  </joint>
  <link name="r_sole">
    <!-- A frame only: an explicit zero mass, or PyBullet would give it 1 kg. -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
</robot>
