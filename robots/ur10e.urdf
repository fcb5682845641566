<?xml version="1.0"?>
<!-- UR10e with an 85 mm two-finger parallel pinch gripper, authored for graspapp.
     Kinematics and joint limits: Universal Robots' published UR10e DH parameters and
     datasheet. Arm meshes: example-robot-data UR10 (the UR10e links are ~5 cm longer at
     the base and slightly slimmer; see README). The gripper is a simple parallel gripper
     restricted to an 85 mm stroke, as the paper ran its Robotiq 3F in pinch mode. -->
<robot name="ur10e">
  <link name="base_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/base.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/base.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="shoulder_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/shoulder.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/shoulder.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="7.37"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="upper_arm_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/upperarm.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/upperarm.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.306" rpy="0 0 0"/><mass value="13.05"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="forearm_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/forearm.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/forearm.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.286" rpy="0 0 0"/><mass value="3.99"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="wrist_1_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/wrist1.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/wrist1.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.1"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="wrist_2_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/wrist2.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/wrist2.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.98"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="wrist_3_link">
    <visual><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/visual/wrist3.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/ur_description/meshes/ur10/collision/wrist3.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.615"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <origin xyz="0 0 0.1807" rpy="0 0 0"/><parent link="base_link"/><child link="shoulder_link"/>
    <axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0944" effort="330"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <origin xyz="0 0.176 0" rpy="0 1.5707963267948966 0"/><parent link="shoulder_link"/><child link="upper_arm_link"/>
    <axis xyz="0 1 0"/><limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0944" effort="330"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <origin xyz="0 -0.137 0.6127" rpy="0 0 0"/><parent link="upper_arm_link"/><child link="forearm_link"/>
    <axis xyz="0 1 0"/><limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.1416" effort="150"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <origin xyz="0 0 0.57155" rpy="0 1.5707963267948966 0"/><parent link="forearm_link"/><child link="wrist_1_link"/>
    <axis xyz="0 1 0"/><limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="56"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <origin xyz="0 0.13515 0" rpy="0 0 0"/><parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="56"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <origin xyz="0 0 0.11985" rpy="0 0 0"/><parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <axis xyz="0 1 0"/><limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.1416" effort="56"/>
  </joint>
  <link name="tool0"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="tool0_joint" type="fixed"><origin xyz="0 0.11655 0" rpy="-1.5707963267948966 0 0"/><parent link="wrist_3_link"/><child link="tool0"/></joint>
  <!-- Gripper body. Its frame is the graspapp gripper frame (ACRONYM convention): origin at
       the flange, +z approach, +x closing. -->
  <link name="gripper_base">
    <visual><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.075"/></geometry><material name="grey"><color rgba="0.35 0.35 0.38 1"/></material></visual>
    <visual><origin xyz="0 0 0.085" rpy="0 0 0"/><geometry><box size="0.14 0.045 0.02"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.0375" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.075"/></geometry></collision>
    <collision><origin xyz="0 0 0.085" rpy="0 0 0"/><geometry><box size="0.14 0.045 0.02"/></geometry></collision>
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.9"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="gripper_base_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="tool0"/><child link="gripper_base"/></joint>
  <link name="ur10e_grasp"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="ur10e_grasp_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 0"/><parent link="gripper_base"/><child link="ur10e_grasp"/></joint>
  <link name="ur10e_tcp"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="ur10e_tcp_joint" type="fixed"><origin xyz="0 0 0.135" rpy="0 0 0"/><parent link="ur10e_grasp"/><child link="ur10e_tcp"/></joint>
  <link name="ur10e_camera">
    <visual><geometry><box size="0.09 0.025 0.025"/></geometry><material name="cam"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><geometry><box size="0.09 0.025 0.025"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.07"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="ur10e_camera_joint" type="fixed"><origin xyz="0 0.07 0.04" rpy="0 0 0"/><parent link="gripper_base"/><child link="ur10e_camera"/></joint>
  <link name="ur10e_camera_optical"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="ur10e_camera_optical_joint" type="fixed"><origin xyz="0 0 0.0125" rpy="0.17453292519943295 0 0"/><parent link="ur10e_camera"/><child link="ur10e_camera_optical"/></joint>
  <link name="left_finger">
    <visual><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry><material name="pad"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry></collision>
    <inertial><origin xyz="0.006 0 0.0275" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.3e-05" ixy="0" ixz="0" iyy="1.3e-05" iyz="0" izz="2.6e-06"/></inertial>
  </link>
  <joint name="finger_joint1" type="prismatic">
    <origin xyz="0 0 0.095" rpy="0 0 0"/><parent link="gripper_base"/><child link="left_finger"/>
    <axis xyz="1 0 0"/><limit lower="0.0" upper="0.0425" velocity="0.15" effort="100"/>
  </joint>
  <link name="right_finger">
    <visual><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry><material name="pad"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><geometry><box size="0.012 0.022 0.055"/></geometry></collision>
    <inertial><origin xyz="-0.006 0 0.0275" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.3e-05" ixy="0" ixz="0" iyy="1.3e-05" iyz="0" izz="2.6e-06"/></inertial>
  </link>
  <joint name="finger_joint2" type="prismatic">
    <origin xyz="0 0 0.095" rpy="0 0 0"/><parent link="gripper_base"/><child link="right_finger"/>
    <axis xyz="-1 0 0"/><limit lower="0.0" upper="0.0425" velocity="0.15" effort="100"/>
  </joint>
</robot>
