<?xml version="1.0"?>
<!-- A 0.3 m x 0.3 m x 0.02 m plate on a prismatic z joint and a two-axis gimbal (roll about x,
     then pitch about y), written for chaindyn's contact tests. The gimbal pivot lies on the
     plate's top surface (the `plate_surface` frame, z up), so tilting does not move the surface
     point above the pivot. URDF has no springs: chaindyn's PassiveMechanism takes joint
     stiffness and rest positions as options; the joint dampers below are used by default. -->
<robot name="spring_plate">
  <link name="world"/>
  <link name="carriage">
    <inertial><origin xyz="0 0 -0.03" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="2e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="3e-4"/></inertial>
  </link>
  <joint name="plate_lift" type="prismatic">
    <parent link="world"/><child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.2" upper="0.2" effort="1000" velocity="10"/>
    <dynamics damping="4.0" friction="0.0"/>
  </joint>
  <link name="gimbal">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5e-5" ixy="0" ixz="0" iyy="5e-5" iyz="0" izz="5e-5"/></inertial>
  </link>
  <joint name="plate_roll" type="revolute">
    <parent link="carriage"/><child link="gimbal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
    <dynamics damping="0.3" friction="0.0"/>
  </joint>
  <link name="plate">
    <inertial><origin xyz="0 0 -0.01" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.007533" ixy="0" ixz="0" iyy="0.007533" iyz="0" izz="0.015"/></inertial>
  </link>
  <joint name="plate_pitch" type="revolute">
    <parent link="gimbal"/><child link="plate"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="10"/>
    <dynamics damping="0.3" friction="0.0"/>
  </joint>
  <link name="plate_surface"/>
  <joint name="surface" type="fixed">
    <parent link="plate"/><child link="plate_surface"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
