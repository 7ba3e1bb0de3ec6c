<?xml version="1.0"?>
<robot name="dock_mechanism" xmlns:dock="urn:dock:mechanism:1">
  <!-- the bionic docking mechanism (docs/mechanism.md); SI units, radians.
       Written by dock_sim.urdf; edit a copy and name it in the mechanism option
       of the dock commands or the mechanism_file parameter of the nodes. -->
  <link name="base_link">
    <inertial><origin xyz="0.0 0.0 1.51" rpy="0 0 0"/><mass value="200.0"/><inertia ixx="55.0" ixy="0" ixz="0" iyy="55.0" iyz="0" izz="50.0"/></inertial>
    <visual><origin xyz="0.0 0.0 1.51" rpy="0.0 0.0 0.0"/><geometry><box size="1.224744871391589 1.224744871391589 1.3416407864998738"/></geometry><material name="base"><color rgba="0.75 0.72 0.6 1.0"/></material></visual>
    <visual><origin xyz="0.0 0.0 4.445410196624968" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.03" length="4.52917961"/></geometry><material name="segment"><color rgba="0.8 0.8 0.85 1.0"/></material></visual>
  </link>
  <link name="gyro_frame_2">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.03" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.03"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 1.5707963267948966 0.0"/><geometry><cylinder radius="0.0125" length="0.16"/></geometry><material name="damper"><color rgba="0.55 0.75 1.0 1.0"/></material></visual>
  </link>
  <link name="gyro_frame_3">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.015" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 0.0"/><geometry><cylinder radius="0.0125" length="0.16"/></geometry><material name="damper"><color rgba="0.55 0.75 1.0 1.0"/></material></visual>
  </link>
  <link name="sliding_frame_1">
    <inertial><origin xyz="0.0 0.0 0.21" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.004"/></inertial>
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.0125" length="0.16"/></geometry><material name="damper"><color rgba="0.55 0.75 1.0 1.0"/></material></visual>
    <visual><origin xyz="0.0 0.0 0.105" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.02" length="0.21"/></geometry><material name="damper"><color rgba="0.55 0.75 1.0 1.0"/></material></visual>
  </link>
  <link name="sliding_frame_2">
    <inertial><origin xyz="0.0 0.0 0.13" rpy="0 0 0"/><mass value="8.0"/><inertia ixx="0.5" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="0.25"/></inertial>
    <visual><origin xyz="0.0 0.0 0.08499999999999999" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.011" length="0.27"/></geometry><material name="segment"><color rgba="0.8 0.8 0.85 1.0"/></material></visual>
  </link>
  <link name="docking_plate">
    <visual><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><cylinder radius="0.15" length="0.006"/></geometry><material name="plate"><color rgba="0.2 0.6 0.3 0.9"/></material></visual>
  </link>
  <joint name="gyro_x" type="revolute">
    <parent link="base_link"/><child link="gyro_frame_2"/>
    <origin xyz="0.0 0.0 6.71" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1.2217304763960306" upper="1.2217304763960306" effort="5.0" velocity="10.0"/>
    <dynamics damping="0.011459155902616465"/>
  </joint>
  <joint name="gyro_y" type="revolute">
    <parent link="gyro_frame_2"/><child link="gyro_frame_3"/>
    <origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="5.0" velocity="10.0"/>
    <dynamics damping="0.011459155902616465"/>
  </joint>
  <joint name="gyro_z" type="revolute">
    <parent link="gyro_frame_3"/><child link="sliding_frame_1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="5.0" velocity="10.0"/>
    <dynamics damping="0.011459155902616465"/>
  </joint>
  <joint name="slide_z" type="prismatic">
    <parent link="sliding_frame_1"/><child link="sliding_frame_2"/>
    <origin xyz="0.0 0.0 0.21" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.025" upper="0.025" effort="100.0" velocity="2.0"/>
    <dynamics damping="0.01"/>
  </joint>
  <joint name="plate" type="fixed"><parent link="sliding_frame_2"/><child link="docking_plate"/><origin xyz="0.0 0.0 0.22" rpy="0 0 0"/></joint>
  <!-- dock: extension: the spring fitted [N*m/rad | N/m], Table 1's control amplitude [rad | m], the saturated MR coefficient [N*m*s/rad | N*s/m] -->
  <dock:joint name="gyro_x" stiffness="1.7188733853924696" control_amplitude="0.8726646259971648" damping_max="10.0"/>
  <dock:joint name="gyro_y" stiffness="11.058085446024887" control_amplitude="0.3490658503988659" damping_max="10.0"/>
  <dock:joint name="gyro_z" stiffness="2.4637185190625397" control_amplitude="1.2217304763960306" damping_max="10.0"/>
  <dock:joint name="slide_z" stiffness="850.0" control_amplitude="0.017" damping_max="200.0"/>
  <dock:devices mr_time_constant="0.015" mr_current_max="1.0" lock_kinetic_ratio="0.8" lock_engage_time="0.03"/>
</robot>
