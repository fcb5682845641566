<?xml version="1.0"?>
<!-- Floating Franka hand for grasp labelling, authored for graspapp. The root link is the graspapp
     gripper frame (ACRONYM convention: origin at the hand base, +z approach, +x closing); hand and
     finger geometry as in fr3.urdf (example-robot-data Panda hand mesh, Franka finger pads). -->
<robot name="franka_hand">
  <link name="grasp_frame"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>
  <joint name="hand_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/><parent link="grasp_frame"/><child link="fr3_hand"/></joint>
  <link name="fr3_hand">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/hand.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/hand.stl"/></geometry></collision>
    <inertial><origin xyz="-0.01 0 0.03" rpy="0 0 0"/><mass value="0.73"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/></inertial>
  </link>
  <link name="fr3_leftfinger">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/finger.dae"/></geometry></visual>
    <collision><origin xyz="0 0.0185 11e-3" rpy="0 0 0"/><geometry><box size="22e-3 15e-3 20e-3"/></geometry></collision>
    <collision><origin xyz="0 0.0068 2.2e-3" rpy="0 0 0"/><geometry><box size="22e-3 8.8e-3 3.8e-3"/></geometry></collision>
    <collision><origin xyz="0 0.0159 28.35e-3" rpy="0.5235987755982988 0 0"/><geometry><box size="17.5e-3 7e-3 23.5e-3"/></geometry></collision>
    <collision><origin xyz="0 0.00758 45.25e-3" rpy="0 0 0"/><geometry><box size="17.5e-3 15.2e-3 18.5e-3"/></geometry></collision>
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="7.5e-07"/></inertial>
  </link>
  <link name="fr3_rightfinger">
    <visual><origin xyz="0 0 0" rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/finger.dae"/></geometry></visual>
    <collision><origin xyz="0 -0.0185 11e-3" rpy="0 0 0"/><geometry><box size="22e-3 15e-3 20e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.0068 2.2e-3" rpy="0 0 0"/><geometry><box size="22e-3 8.8e-3 3.8e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.0159 28.35e-3" rpy="-0.5235987755982988 0 0"/><geometry><box size="17.5e-3 7e-3 23.5e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.00758 45.25e-3" rpy="0 0 0"/><geometry><box size="17.5e-3 15.2e-3 18.5e-3"/></geometry></collision>
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="7.5e-07"/></inertial>
  </link>
  <joint name="fr3_finger_joint1" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="fr3_hand"/><child link="fr3_leftfinger"/>
    <axis xyz="0 1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
  <joint name="fr3_finger_joint2" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="fr3_hand"/><child link="fr3_rightfinger"/>
    <axis xyz="0 -1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
</robot>
