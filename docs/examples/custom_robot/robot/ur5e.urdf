<?xml version="1.0"?>
<!--
  A UR5e-like arm in the layout of ROS2 ur_description (ur_macro.xacro): base_link,
  base_link_inertia turned by pi, shoulder_link ... wrist_3_link, the ROS-Industrial
  flange and tool0 frames, and the e-series kinematics
  (d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996).

  Instead of the meshes of ur_description, every link is drawn and collided as a few
  cylinders sized like the real link. Used by "A worked custom-robot example" in
  docs/cells.md.
-->
<robot name="ur5e">
  <material name="ur_grey"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="ur_blue"><color rgba="0.35 0.55 0.75 1"/></material>
  <material name="ur_dark"><color rgba="0.2 0.2 0.22 1"/></material>

  <!-- REP-103 base frame: x forward, z up -->
  <link name="base_link"/>

  <link name="base_link_inertia">
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
    </collision>
    <inertial>
      <mass value="4.0"/>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <inertia ixx="0.0083" ixy="0" ixz="0" iyy="0.0083" iyz="0" izz="0.0113"/>
    </inertial>
  </link>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <!-- ur_description turns the link frames by pi about z to match the controller -->
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <!-- shoulder: pan motor (vertical) and the housing of the lift motor -->
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="0 -0.04 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.14"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 -0.04 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
    </collision>
    <inertial>
      <mass value="3.761"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="0.0095" ixy="0" ixz="0" iyy="0.0095" iyz="0" izz="0.0068"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
  </joint>

  <!-- upper arm: its tube lies 0.138 out along the lift axis (ur5e shoulder_offset) -->
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.305"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.425 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.305"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.425 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.11"/></geometry>
    </collision>
    <inertial>
      <mass value="8.058"/>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <inertia ixx="0.1337" ixy="0" ixz="0" iyy="0.1337" iyz="0" izz="0.0151"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
  </joint>

  <!-- forearm: its tube lies 0.007 out along the elbow axis (ur5e elbow_offset) -->
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0.007" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.2 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.29"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.3922 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.007" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.2 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.29"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.3922 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </collision>
    <inertial>
      <mass value="2.846"/>
      <origin xyz="-0.2 0 0.007" rpy="0 1.5707963267948966 0"/>
      <inertia ixx="0.0311" ixy="0" ixz="0" iyy="0.0311" iyz="0" izz="0.0041"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.141592653589793"/>
  </joint>

  <link name="wrist_1_link">
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
    <inertial>
      <mass value="1.37"/>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <inertia ixx="0.0023" ixy="0" ixz="0" iyy="0.0023" iyz="0" izz="0.0014"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>

  <link name="wrist_2_link">
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.11"/></geometry>
    </collision>
    <inertial>
      <mass value="1.3"/>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <inertia ixx="0.0020" ixy="0" ixz="0" iyy="0.0020" iyz="0" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>

  <!-- wrist 3 ends in the tool flange (its +z points out of the flange) -->
  <link name="wrist_3_link">
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0315" length="0.005"/></geometry>
      <material name="ur_dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0315" length="0.005"/></geometry>
    </collision>
    <inertial>
      <mass value="0.365"/>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0004"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.570796326589793 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
  </joint>

  <!-- ROS-Industrial 'base' frame: the base frame of the UR controller -->
  <link name="base"/>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <!-- ROS-Industrial 'flange' frame: x out of the flange -->
  <link name="flange"/>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>

  <!-- ROS-Industrial 'tool0' frame: z out of the flange; the tools of a cell mount here -->
  <link name="tool0"/>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
</robot>
