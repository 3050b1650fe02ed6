<?xml version="1.0"?>
<!-- qm robot description: Unitree Aliengo quadruped + Kinova Gen2 j2n6s300 arm.
     Single source of truth for the whole stack (see robots/README.md).
     Physical data (masses, inertias, joint frames, limits, dynamics) follow the published
     Aliengo and Kinova j2n6s300 models; geometry is primitive-only (boxes, cylinders, spheres).
     Added: wrist_ft_link, the wrist force/torque sensor frame between link_6 and the end effector. -->
<robot name="aliengo_kinova">
  <material name="trunk"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="leg"><color rgba="1.0 0.4235294117647059 0.0392156862745098 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <material name="arm"><color rgba="0.792156862745098 0.819607843137255 0.933333333333333 1"/></material>

  <link name="base">
    <inertial>
      <origin xyz="0.008465 0.004045 -0.000763" rpy="0 0 0"/>
      <mass value="11.041"/>
      <inertia ixx="0.050874" ixy="-0.000451628" ixz="0.000487603" iyy="0.64036" iyz="4.8356e-05" izz="0.65655"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.647 0.15 0.112"/></geometry>
      <material name="trunk"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.647 0.15 0.112"/></geometry>
    </collision>
  </link>

  <joint name="unitree_imu_joint" type="fixed">
    <parent link="base"/>
    <child link="unitree_imu"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="unitree_imu">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.015 0.015 0.004"/></geometry>
      <material name="leg"/>
    </visual>
  </link>

  <!-- legs: RF, LF, RH, LH; HAA about x, HFE and KFE about y -->
  <joint name="RF_HAA" type="revolute">
    <parent link="base"/>
    <child link="RF_hip"/>
    <origin xyz="0.2407 -0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RF_hip">
    <inertial>
      <origin xyz="-0.022191 -0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002903894" ixy="7.185e-05" ixz="-1.262e-06" iyy="0.004907517" iyz="1.75e-06" izz="0.005586944"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
  </link>

  <joint name="RF_HFE" type="revolute">
    <parent link="RF_hip"/>
    <child link="RF_thigh"/>
    <origin xyz="0 -0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e+22" upper="1e+22" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RF_thigh">
    <inertial>
      <origin xyz="-0.005607 0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.005666803" ixy="-3.597e-06" ixz="0.000491446" iyy="0.005847229" iyz="-1.0086e-05" izz="0.000369811"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="RF_KFE" type="revolute">
    <parent link="RF_thigh"/>
    <child link="RF_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.775073510670984" upper="-0.6457718232379019" effort="44.4" velocity="15.89"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RF_calf">
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.006341369" ixy="-3e-09" ixz="-8.7951e-05" iyy="0.006355157" iyz="-1.336e-06" izz="3.9188e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
  </link>

  <joint name="RF_foot_fixed" type="fixed">
    <parent link="RF_calf"/>
    <child link="RF_FOOT"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>
  <link name="RF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6853999999999998e-05" ixy="0.0" ixz="0.0" iyy="1.6853999999999998e-05" iyz="0.0" izz="1.6853999999999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
  </link>

  <joint name="LF_HAA" type="revolute">
    <parent link="base"/>
    <child link="LF_hip"/>
    <origin xyz="0.2407 0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LF_hip">
    <inertial>
      <origin xyz="-0.022191 0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002903894" ixy="-7.185e-05" ixz="-1.262e-06" iyy="0.004907517" iyz="-1.75e-06" izz="0.005586944"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
  </link>

  <joint name="LF_HFE" type="revolute">
    <parent link="LF_hip"/>
    <child link="LF_thigh"/>
    <origin xyz="0 0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e+22" upper="1e+22" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LF_thigh">
    <inertial>
      <origin xyz="-0.005607 -0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.005666803" ixy="3.597e-06" ixz="0.000491446" iyy="0.005847229" iyz="1.0086e-05" izz="0.000369811"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="LF_KFE" type="revolute">
    <parent link="LF_thigh"/>
    <child link="LF_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.775073510670984" upper="-0.6457718232379019" effort="44.4" velocity="15.89"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LF_calf">
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.006341369" ixy="-3e-09" ixz="-8.7951e-05" iyy="0.006355157" iyz="-1.336e-06" izz="3.9188e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
  </link>

  <joint name="LF_foot_fixed" type="fixed">
    <parent link="LF_calf"/>
    <child link="LF_FOOT"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>
  <link name="LF_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6853999999999998e-05" ixy="0.0" ixz="0.0" iyy="1.6853999999999998e-05" iyz="0.0" izz="1.6853999999999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
  </link>

  <joint name="RH_HAA" type="revolute">
    <parent link="base"/>
    <child link="RH_hip"/>
    <origin xyz="-0.2407 -0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RH_hip">
    <inertial>
      <origin xyz="0.022191 -0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002903894" ixy="-7.185e-05" ixz="1.262e-06" iyy="0.004907517" iyz="1.75e-06" izz="0.005586944"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
  </link>

  <joint name="RH_HFE" type="revolute">
    <parent link="RH_hip"/>
    <child link="RH_thigh"/>
    <origin xyz="0 -0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e+22" upper="1e+22" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RH_thigh">
    <inertial>
      <origin xyz="-0.005607 0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.005666803" ixy="-3.597e-06" ixz="0.000491446" iyy="0.005847229" iyz="-1.0086e-05" izz="0.000369811"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="RH_KFE" type="revolute">
    <parent link="RH_thigh"/>
    <child link="RH_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.775073510670984" upper="-0.6457718232379019" effort="44.4" velocity="15.89"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="RH_calf">
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.006341369" ixy="-3e-09" ixz="-8.7951e-05" iyy="0.006355157" iyz="-1.336e-06" izz="3.9188e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
  </link>

  <joint name="RH_foot_fixed" type="fixed">
    <parent link="RH_calf"/>
    <child link="RH_FOOT"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>
  <link name="RH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6853999999999998e-05" ixy="0.0" ixz="0.0" iyy="1.6853999999999998e-05" iyz="0.0" izz="1.6853999999999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
  </link>

  <joint name="LH_HAA" type="revolute">
    <parent link="base"/>
    <child link="LH_hip"/>
    <origin xyz="-0.2407 0.051 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LH_hip">
    <inertial>
      <origin xyz="0.022191 0.015144 -1.5e-05" rpy="0 0 0"/>
      <mass value="1.993"/>
      <inertia ixx="0.002903894" ixy="7.185e-05" ixz="1.262e-06" iyy="0.004907517" iyz="-1.75e-06" izz="0.005586944"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.0418"/></geometry>
    </collision>
  </link>

  <joint name="LH_HFE" type="revolute">
    <parent link="LH_hip"/>
    <child link="LH_thigh"/>
    <origin xyz="0 0.0868 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1e+22" upper="1e+22" effort="35.278" velocity="20"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LH_thigh">
    <inertial>
      <origin xyz="-0.005607 -0.003877 -0.048199" rpy="0 0 0"/>
      <mass value="0.639"/>
      <inertia ixx="0.005666803" ixy="3.597e-06" ixz="0.000491446" iyy="0.005847229" iyz="1.0086e-05" izz="0.000369811"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.6707963267948966 0"/>
      <geometry><box size="0.25 0.0374 0.043"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.044" length="0.03"/></geometry>
    </collision>
  </link>

  <joint name="LH_KFE" type="revolute">
    <parent link="LH_thigh"/>
    <child link="LH_calf"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.775073510670984" upper="-0.6457718232379019" effort="44.4" velocity="15.89"/>
    <dynamics damping="0.05" friction="0.01"/>
  </joint>
  <link name="LH_calf">
    <inertial>
      <origin xyz="0.002781 6.3e-05 -0.142518" rpy="0 0 0"/>
      <mass value="0.207"/>
      <inertia ixx="0.006341369" ixy="-3e-09" ixz="-8.7951e-05" iyy="0.006355157" iyz="-1.336e-06" izz="3.9188e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.125" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.0208 0.016"/></geometry>
    </collision>
  </link>

  <joint name="LH_foot_fixed" type="fixed">
    <parent link="LH_calf"/>
    <child link="LH_FOOT"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
  </joint>
  <link name="LH_FOOT">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="1.6853999999999998e-05" ixy="0.0" ixz="0.0" iyy="1.6853999999999998e-05" iyz="0.0" izz="1.6853999999999998e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0265"/></geometry>
    </collision>
  </link>

  <!-- Kinova j2n6s300 arm mounted on top of the trunk -->
  <joint name="manipulator_joint" type="fixed">
    <parent link="base"/>
    <child link="arm_base_link"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
  </joint>
  <link name="arm_base_link"/>

  <joint name="j2n6s300_joint_base" type="fixed">
    <parent link="arm_base_link"/>
    <child link="j2n6s300_link_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="j2n6s300_link_base">
    <inertial>
      <origin xyz="0 0 0.1255" rpy="0 0 0"/>
      <mass value="0.46784"/>
      <inertia ixx="0.000951270861568" ixy="0" ixz="0" iyy="0.000951270861568" iyz="0" izz="0.00037427200000000004"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.078375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.15675"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.078375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.15675"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_1" type="revolute">
    <parent link="j2n6s300_link_base"/>
    <child link="j2n6s300_link_1"/>
    <origin xyz="0 0 0.15675" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="40" velocity="0.6283185307179586"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_1">
    <inertial>
      <origin xyz="0 -0.002 -0.0605" rpy="0 0 0"/>
      <mass value="0.7477"/>
      <inertia ixx="0.0015203172520400004" ixy="0" ixz="0" iyy="0.0015203172520400004" iyz="0" izz="0.00059816"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.059375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.11875"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.059375" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.11875"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_2" type="revolute">
    <parent link="j2n6s300_link_1"/>
    <child link="j2n6s300_link_2"/>
    <origin xyz="0 0.0016 -0.11875" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.8203047484373349" upper="5.462880558742252" effort="80" velocity="0.6283185307179586"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_2">
    <inertial>
      <origin xyz="0 -0.2065 -0.01" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.010502207990999999" ixy="0" ixz="0" iyy="0.0007920000000000001" iyz="0" izz="0.010502207990999999"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.205 -0.01" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.41"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 -0.205 -0.01" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.41"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_3" type="revolute">
    <parent link="j2n6s300_link_2"/>
    <child link="j2n6s300_link_3"/>
    <origin xyz="0 -0.410 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.33161255787892263" upper="5.951572749300664" effort="40" velocity="0.6283185307179586"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_3">
    <inertial>
      <origin xyz="0 0.081 -0.0086" rpy="0 0 0"/>
      <mass value="0.6763"/>
      <inertia ixx="0.0014202243190800001" ixy="0" ixz="0" iyy="0.000304335" iyz="0" izz="0.0014202243190800001"/>
    </inertial>
    <visual>
      <origin xyz="0 0.10365 -0.0057" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.2073"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0.10365 -0.0057" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.2073"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_4" type="revolute">
    <parent link="j2n6s300_link_3"/>
    <child link="j2n6s300_link_4"/>
    <origin xyz="0 0.2073 -0.0114" rpy="-1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="20" velocity="0.8377580409572781"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_4">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.734969059999999e-05" ixy="0" ixz="0" iyy="7.734969059999999e-05" iyz="0" izz="0.0001428"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.074"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.074"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_5" type="revolute">
    <parent link="j2n6s300_link_4"/>
    <child link="j2n6s300_link_5"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="20" velocity="0.8377580409572781"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_5">
    <inertial>
      <origin xyz="0 -0.037 -0.0642" rpy="0 0 0"/>
      <mass value="0.426367"/>
      <inertia ixx="7.734969059999999e-05" ixy="0" ixz="0" iyy="7.734969059999999e-05" iyz="0" izz="0.0001428"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.074"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 -0.018515 -0.03207" rpy="2.6179938779914944 0 0"/>
      <geometry><cylinder radius="0.03" length="0.074"/></geometry>
    </collision>
  </link>

  <joint name="j2n6s300_joint_6" type="revolute">
    <parent link="j2n6s300_link_5"/>
    <child link="j2n6s300_link_6"/>
    <origin xyz="0 -0.03703 -0.06414" rpy="1.0471975511965976 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="20" velocity="0.8377580409572781"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="j2n6s300_link_6">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.99"/>
      <inertia ixx="0.00034532361869999995" ixy="0" ixz="0" iyy="0.00034532361869999995" iyz="0" izz="0.0005815999999999999"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.14"/></geometry>
    </collision>
  </link>

  <!-- wrist force/torque sensor frame (massless), then the end-effector frame -->
  <joint name="wrist_ft_joint" type="fixed">
    <parent link="j2n6s300_link_6"/>
    <child link="wrist_ft_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="wrist_ft_link"/>
  <joint name="j2n6s300_joint_end_effector" type="fixed">
    <parent link="wrist_ft_link"/>
    <child link="j2n6s300_end_effector"/>
    <origin xyz="0 0 -0.1600" rpy="3.141592653589793 0 1.5707963267948966"/>
  </joint>
  <link name="j2n6s300_end_effector"/>

</robot>
