<?xml version="1.0"?>
<!-- The two-wheeled mobile robot of Fukao, Nakagawa & Adachi (2000), Section IV, with the values of
     Section IV-D: b = 0.75 m (half the track), d = 0.3 m (centre of mass ahead of the axle midpoint P0),
     r = 0.15 m, m_c = 30 kg, m_w = 1 kg, I_c = 15.625 kg m^2, I_w = 0.005 kg m^2 (a wheel about its
     axle), I_m = 0.0025 kg m^2 (a wheel about a diameter). The root link's origin is P0 on the ground;
     the axle is 0.15 m above it. The chassis box is 2 m x 1.3 m as Fig. 1 draws it. The paper's model
     has no caster; a massless caster ball 0.8 m ahead of the axle (collision only: it adds nothing to
     the dynamics) keeps a physics plant built from this file standing. -->
<robot name="fukao2000">
  <link name="chassis">
    <inertial>
      <origin xyz="0.3 0 0.3" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="10" ixy="0" ixz="0" iyy="10" iyz="0" izz="15.625"/>
    </inertial>
    <collision>
      <origin xyz="0.3 0 0.35" rpy="0 0 0"/>
      <geometry><box size="2.0 1.3 0.3"/></geometry>
    </collision>
  </link>
  <link name="right_wheel">
    <inertial>
      <mass value="1"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0025"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.15" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="left_wheel">
    <inertial>
      <mass value="1"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.0025"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.15" length="0.05"/></geometry>
    </collision>
  </link>
  <link name="caster">
    <collision>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="chassis"/>
    <child link="caster"/>
    <origin xyz="0.8 0 0.05" rpy="0 0 0"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="chassis"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.75 0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="chassis"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.75 0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
