<?xml version="1.0"?>
<!-- Franka Research 3 with the Franka hand, authored for graspapp.
     Kinematics: Franka's published FR3 parameters (identical joint origins to the Panda).
     Joint position/velocity limits: FR3 datasheet. Meshes: example-robot-data Panda
     (FR3 link shapes differ by millimetres). Inertials are approximate. -->
<robot name="fr3">
  <link name="fr3_link0">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link0.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link0.stl"/></geometry></collision>
    <inertial><origin xyz="-0.041 0 0.05" rpy="0 0 0"/><mass value="0.63"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link1">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link1.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link1.stl"/></geometry></collision>
    <inertial><origin xyz="0.0039 0.0021 -0.0476" rpy="0 0 0"/><mass value="4.97"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link2">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link2.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link2.stl"/></geometry></collision>
    <inertial><origin xyz="-0.0031 -0.0287 0.0035" rpy="0 0 0"/><mass value="0.65"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link3">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link3.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link3.stl"/></geometry></collision>
    <inertial><origin xyz="0.0275 0.0393 -0.0665" rpy="0 0 0"/><mass value="3.23"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link4">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link4.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link4.stl"/></geometry></collision>
    <inertial><origin xyz="-0.0532 0.1044 0.0275" rpy="0 0 0"/><mass value="3.59"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link5">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link5.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link5.stl"/></geometry></collision>
    <inertial><origin xyz="-0.012 0.041 -0.038" rpy="0 0 0"/><mass value="1.23"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link6">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link6.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link6.stl"/></geometry></collision>
    <inertial><origin xyz="0.060 -0.014 -0.0105" rpy="0 0 0"/><mass value="1.67"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <link name="fr3_link7">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/link7.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/link7.stl"/></geometry></collision>
    <inertial><origin xyz="0.0105 -0.0043 0.0616" rpy="0 0 0"/><mass value="0.74"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="fr3_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/><parent link="fr3_link0"/><child link="fr3_link1"/>
    <axis xyz="0 0 1"/><limit lower="-2.7437" upper="2.7437" velocity="2.62" effort="87"/>
  </joint>
  <joint name="fr3_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><parent link="fr3_link1"/><child link="fr3_link2"/>
    <axis xyz="0 0 1"/><limit lower="-1.7837" upper="1.7837" velocity="2.62" effort="87"/>
  </joint>
  <joint name="fr3_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><parent link="fr3_link2"/><child link="fr3_link3"/>
    <axis xyz="0 0 1"/><limit lower="-2.9007" upper="2.9007" velocity="2.62" effort="87"/>
  </joint>
  <joint name="fr3_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><parent link="fr3_link3"/><child link="fr3_link4"/>
    <axis xyz="0 0 1"/><limit lower="-3.0421" upper="-0.1518" velocity="2.62" effort="87"/>
  </joint>
  <joint name="fr3_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><parent link="fr3_link4"/><child link="fr3_link5"/>
    <axis xyz="0 0 1"/><limit lower="-2.8065" upper="2.8065" velocity="5.26" effort="12"/>
  </joint>
  <joint name="fr3_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><parent link="fr3_link5"/><child link="fr3_link6"/>
    <axis xyz="0 0 1"/><limit lower="0.5445" upper="4.5169" velocity="4.18" effort="12"/>
  </joint>
  <joint name="fr3_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><parent link="fr3_link6"/><child link="fr3_link7"/>
    <axis xyz="0 0 1"/><limit lower="-3.0159" upper="3.0159" velocity="5.26" effort="12"/>
  </joint>
  <link name="fr3_link8"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="fr3_joint8" type="fixed"><origin xyz="0 0 0.107" rpy="0 0 0"/><parent link="fr3_link7"/><child link="fr3_link8"/></joint>
  <!-- Franka hand: base rotated -45 deg about the flange z axis -->
  <link name="fr3_hand">
    <visual><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/hand.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/collision/hand.stl"/></geometry></collision>
    <inertial><origin xyz="-0.01 0 0.03" rpy="0 0 0"/><mass value="0.73"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/></inertial>
  </link>
  <joint name="fr3_hand_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/><parent link="fr3_link8"/><child link="fr3_hand"/></joint>
  <!-- graspapp gripper frame (ACRONYM convention): origin at the hand base, +z approach,
       +x closing. The hand link's fingers move along its y axis, hence +90 deg about z. -->
  <link name="fr3_grasp"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="fr3_grasp_joint" type="fixed"><origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/><parent link="fr3_hand"/><child link="fr3_grasp"/></joint>
  <link name="fr3_tcp"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="fr3_tcp_joint" type="fixed"><origin xyz="0 0 0.1034" rpy="0 0 0"/><parent link="fr3_grasp"/><child link="fr3_tcp"/></joint>
  <!-- Eye-in-hand RGB-D camera (RealSense D435 sized housing) on the side of the hand,
       optical frame (OpenCV: z forward) looking along the approach axis, pitched 10 deg
       towards the fingertips. -->
  <link name="fr3_camera">
    <visual><origin xyz="0 0 0.0" rpy="0 0 0"/><geometry><box size="0.09 0.025 0.025"/></geometry><material name="cam"><color rgba="0.2 0.2 0.2 1"/></material></visual>
    <collision><geometry><box size="0.09 0.025 0.025"/></geometry></collision>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.07"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="fr3_camera_joint" type="fixed"><origin xyz="0 0.065 0.035" rpy="0 0 0"/><parent link="fr3_grasp"/><child link="fr3_camera"/></joint>
  <link name="fr3_camera_optical"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.001"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="fr3_camera_optical_joint" type="fixed"><origin xyz="0 0 0.0125" rpy="0.17453292519943295 0 0"/><parent link="fr3_camera"/><child link="fr3_camera_optical"/></joint>
  <link name="fr3_leftfinger">
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/finger.dae"/></geometry></visual>
    <collision><origin xyz="0 0.0185 11e-3" rpy="0 0 0"/><geometry><box size="22e-3 15e-3 20e-3"/></geometry></collision>
    <collision><origin xyz="0 0.0068 2.2e-3" rpy="0 0 0"/><geometry><box size="22e-3 8.8e-3 3.8e-3"/></geometry></collision>
    <collision><origin xyz="0 0.0159 28.35e-3" rpy="0.5235987755982988 0 0"/><geometry><box size="17.5e-3 7e-3 23.5e-3"/></geometry></collision>
    <collision><origin xyz="0 0.00758 45.25e-3" rpy="0 0 0"/><geometry><box size="17.5e-3 15.2e-3 18.5e-3"/></geometry></collision>
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="7.5e-07"/></inertial>
  </link>
  <joint name="fr3_finger_joint1" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="fr3_hand"/><child link="fr3_leftfinger"/>
    <axis xyz="0 1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
  <link name="fr3_rightfinger">
    <visual><origin xyz="0 0 0" rpy="0 0 3.141592653589793"/><geometry><mesh filename="package://example-robot-data/robots/panda_description/meshes/visual/finger.dae"/></geometry></visual>
    <collision><origin xyz="0 -0.0185 11e-3" rpy="0 0 0"/><geometry><box size="22e-3 15e-3 20e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.0068 2.2e-3" rpy="0 0 0"/><geometry><box size="22e-3 8.8e-3 3.8e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.0159 28.35e-3" rpy="-0.5235987755982988 0 0"/><geometry><box size="17.5e-3 7e-3 23.5e-3"/></geometry></collision>
    <collision><origin xyz="0 -0.00758 45.25e-3" rpy="0 0 0"/><geometry><box size="17.5e-3 15.2e-3 18.5e-3"/></geometry></collision>
    <inertial><origin xyz="0 0 0.03" rpy="0 0 0"/><mass value="0.015"/><inertia ixx="2.4e-06" ixy="0" ixz="0" iyy="2.4e-06" iyz="0" izz="7.5e-07"/></inertial>
  </link>
  <joint name="fr3_finger_joint2" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="fr3_hand"/><child link="fr3_rightfinger"/>
    <axis xyz="0 -1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
</robot>
