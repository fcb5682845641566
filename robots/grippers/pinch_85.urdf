<?xml version="1.0"?>
<!-- Floating 85 mm pinch gripper for grasp labelling, authored for graspapp. The root link is the
     graspapp gripper frame (origin at the flange, +z approach, +x closing); geometry as in ur10e.urdf. -->
<robot name="pinch_85">
  <link name="grasp_frame"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="body_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="grasp_frame"/><child link="gripper_base"/></joint>
  <link name="gripper_base">
    <visual><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.075"/></geometry><material name="grey"><color rgba="0.35 0.35 0.38 1"/></material></visual>
    <visual><origin xyz="0 0 0.085" rpy="0 0 0"/><geometry><box size="0.14 0.045 0.02"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.075"/></geometry></collision>
    <collision><origin xyz="0 0 0.085" rpy="0 0 0"/><geometry><box size="0.14 0.045 0.02"/></geometry></collision>
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.9"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <link name="left_finger">
    <visual><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry><material name="pad"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry></collision>
    <inertial><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.3e-05" ixy="0" ixz="0" iyy="1.3e-05" iyz="0" izz="2.6e-06"/></inertial>
  </link>
  <link name="right_finger">
    <visual><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry><material name="pad"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry></collision>
    <inertial><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.3e-05" ixy="0" ixz="0" iyy="1.3e-05" iyz="0" izz="2.6e-06"/></inertial>
  </link>
  <joint name="finger_joint1" type="prismatic">
    <origin xyz="0 0 0.095" rpy="0 0 0"/><parent link="gripper_base"/><child link="left_finger"/>
    <axis xyz="1 0 0"/><limit lower="0.0" upper="0.0425" velocity="0.15" effort="100"/>
  </joint>
  <joint name="finger_joint2" type="prismatic">
    <origin xyz="0 0 0.095" rpy="0 0 0"/><parent link="gripper_base"/><child link="right_finger"/>
    <axis xyz="-1 0 0"/><limit lower="0.0" upper="0.0425" velocity="0.15" effort="100"/>
  </joint>
</robot>
