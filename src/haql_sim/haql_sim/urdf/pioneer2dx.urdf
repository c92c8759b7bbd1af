<?xml version="1.0"?>
<!-- Pioneer 2DX (ActivMedia), our own model for the HAQL simulator (Bianchi et al. (2008), Sec. 6.3).
     Dimensions from the P2DX operations manual: body 0.445 x 0.38 x 0.19 m (collision box = footprint incl.
     wheels), two drive wheels of radius 0.0825 m with 0.33 m separation, a rear caster. base_link is on the
     floor below the midpoint of the wheel axle (like base_footprint), x forward, y left, z up.
     The eight front sonars are not links: their mounts are in haql_sim.robot.SONAR_MOUNTS. -->
<robot name="pioneer2dx">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.02 0 0.13"/>
      <mass value="8.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.16" iyz="0" izz="0.23"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.135"/>
      <geometry><box size="0.445 0.30 0.19"/></geometry>
      <material name="red"><color rgba="0.8 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 0.135"/>
      <geometry><box size="0.445 0.38 0.19"/></geometry>
    </collision>
  </link>

  <link name="left_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0017"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.0825" length="0.037"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.0825" length="0.037"/></geometry></collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="left_wheel"/>
    <origin xyz="0 0.165 0.0825"/><axis xyz="0 1 0"/>
    <limit effort="4.0" velocity="20.0"/>
  </joint>

  <link name="right_wheel">
    <inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0017"/></inertial>
    <visual><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.0825" length="0.037"/></geometry>
      <material name="black"/></visual>
    <collision><origin rpy="1.5707963 0 0"/><geometry><cylinder radius="0.0825" length="0.037"/></geometry></collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="right_wheel"/>
    <origin xyz="0 -0.165 0.0825"/><axis xyz="0 1 0"/>
    <limit effort="4.0" velocity="20.0"/>
  </joint>

  <link name="caster">
    <inertial><mass value="0.1"/><inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00002"/></inertial>
    <visual><geometry><sphere radius="0.025"/></geometry><material name="black"/></visual>
    <collision><geometry><sphere radius="0.025"/></geometry></collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/><child link="caster"/>
    <origin xyz="-0.19 0 0.025"/>
  </joint>
</robot>
