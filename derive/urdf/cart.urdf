<?xml version="1.0"?>
<!-- cart: a small differential-drive robot of our own, written as ROS robots ship theirs. The root
     link base_footprint (no inertial) is the pose point: the axle midpoint on the ground. base_link,
     a lidar, an IMU (no inertial), a camera beside the centre line and two caster balls are fixed
     links: they merge into one chassis. The wheel joints are written rpy="-1.57 0 0" with the axis
     along z, as published URDFs do: horizontal to 8e-4 rad. Values are ours. -->
<robot name="cart">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.08 0 0.04" rpy="0 0 0.2"/>
      <mass value="6.0"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.12"/>
    </inertial>
    <collision>
      <origin xyz="-0.06 0 0.04" rpy="0 0 0"/>
      <geometry><box size="0.5 0.36 0.12"/></geometry>
    </collision>
  </link>
  <joint name="lidar_joint" type="fixed">
    <parent link="base_link"/>
    <child link="lidar_link"/>
    <origin xyz="-0.02 0 0.16" rpy="0 0 0"/>
  </joint>
  <link name="lidar_link">
    <inertial>
      <mass value="0.4"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0003"/>
    </inertial>
    <collision><geometry><cylinder radius="0.04" length="0.05"/></geometry></collision>
  </link>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
  </joint>
  <link name="imu_link"/>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.2 0.03 0.08" rpy="0 0.1 0"/>
  </joint>
  <link name="camera_link">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00005" iyz="0" izz="0.0001"/>
    </inertial>
    <collision><geometry><box size="0.03 0.1 0.03"/></geometry></collision>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_link"/>
    <origin xyz="0.2 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_front_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.000008" ixy="0" ixz="0" iyy="0.000008" iyz="0" izz="0.000008"/>
    </inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.3 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="caster_back_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.000008" ixy="0" ixz="0" iyy="0.000008" iyz="0" izz="0.000008"/>
    </inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.2 0" rpy="-1.57 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_left_link">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.00046" ixy="0" ixz="0" iyy="0.00046" iyz="0" izz="0.0009"/>
    </inertial>
    <collision><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.2 0" rpy="-1.57 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="wheel_right_link">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.00046" ixy="0" ixz="0" iyy="0.00046" iyz="0" izz="0.0009"/>
    </inertial>
    <collision><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
</robot>
