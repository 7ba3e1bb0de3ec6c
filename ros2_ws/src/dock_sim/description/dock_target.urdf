<?xml version="1.0"?>
<robot name="space_target" xmlns:dock="urn:dock:mechanism:1">
  <!-- the docking target of Section 6 (docs/mechanism.md); SI units, radians -->
  <link name="target">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.049999999999999996" ixy="0" ixz="0" iyy="0.049999999999999996" iyz="0" izz="0.049999999999999996"/></inertial>
  </link>
  <link name="probe">
    <visual><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
  <joint name="probe" type="fixed"><parent link="target"/><child link="probe"/><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/></joint>
  <dock:probe radius="0.05"/>
  <dock:approach offset="0.2 0.2 0.2" velocity="-0.5 -0.5 -0.5" angular_velocity="0.5235987755982988 0.5235987755982988 0.5235987755982988"/>
</robot>
