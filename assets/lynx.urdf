<?xml version="1.0"?>
<!--
  Lynxmotion AL5D-class 5-DOF arm with gripper, SI units (m, kg, rad, N m, N).

  Frames: every link frame is parallel to the base frame at q = 0 (all joint origins have
  rpy = 0 except the tool), so each joint angle is exactly the standard-DH q of the MEAM 520
  Lynx toolbox (same zero, same sign): J1 about +z, J2..J4 about +y, J5 about +x (the approach
  axis at q = 0). At q = 0 the upper arm points up and the forearm along +x.
  Lengths: d1 = 76.2 mm, a2 = 146.05 mm, a3 = 187.325 mm, d4 = 34 mm (wrist to the wrist-rotate
  servo), d5 = 68 mm (wrist to the gripper centre). base_link's frame is frame 0: on the
  mounting surface under joint 1, z up.
  The `tool` frame is DH frame 5 at the gripper centre: z = approach, x along +z0 and
  y along -y0 at q = 0 (R0 = [[0,0,1],[0,-1,0],[1,0,0]]).

  Limits: joint ranges and speeds from the Lynx toolbox; `effort` is the stall torque of each
  Hitec servo at 6 V (datasheets): HS-485HB 0.59, HS-805BB 2.4, HS-755HB 1.3, HS-645MG 0.94,
  HS-225MG 0.47 N m. The gripper (sixth channel, HS-422) opens 0..30 mm at 100 mm/s; each
  finger travels half of that; 10 N per finger is the HS-422's 0.4 N m through its ~40 mm
  linkage.

  Masses: servo masses from the Hitec datasheets (HS-485HB 45 g, HS-805BB 152 g, HS-755HB
  110 g, HS-645MG 55 g, HS-225MG 31 g, HS-422 45.5 g); brackets, tubes and the gripper body
  estimated from their aluminium/ABS dimensions. Total 0.94 kg (the kit is sold as under 1 kg).
  Inertias: each link a sum of solid boxes (servo bodies, tubes, brackets) moved to the link's
  centre of mass by the parallel-axis theorem. Inertial origins carry no rotation.

  Collision geometry: boxes and cylinders only (every URDF tool reads them), sized to the
  outside of servo cases and brackets, a few mm conservative.
-->
<robot name="lynx_al5d">

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="2.604e-4" ixy="0" ixz="0" iyy="2.604e-4" iyz="0" izz="4.167e-4"/>
    </inertial>
    <collision>
      <!-- base hub with the HS-485HB inside, up to the turntable -->
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.4" upper="1.4" effort="0.59" velocity="2.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.07057" rpy="0 0 0"/>
      <mass value="0.22"/>
      <inertia ixx="1.289e-4" ixy="0" ixz="0" iyy="1.178e-4" iyz="0" izz="1.911e-4"/>
    </inertial>
    <collision>
      <!-- turntable -->
      <origin xyz="0 0 0.056" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.012"/></geometry>
    </collision>
    <collision>
      <!-- HS-805BB shoulder servo and its C-bracket, around the shoulder axis -->
      <origin xyz="0 0 0.0762" rpy="0 0 0"/>
      <geometry><box size="0.06 0.09 0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.0762" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.4" effort="2.4" velocity="2.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.11319" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="4.906e-4" ixy="0" ixz="0" iyy="4.613e-4" iyz="0" izz="8.858e-5"/>
    </inertial>
    <collision>
      <!-- upper arm: two side tubes and their hubs -->
      <origin xyz="0 0 0.073025" rpy="0 0 0"/>
      <geometry><box size="0.03 0.07 0.14605"/></geometry>
    </collision>
    <collision>
      <!-- HS-755HB elbow servo at the elbow axis -->
      <origin xyz="0 0 0.14605" rpy="0 0 0"/>
      <geometry><box size="0.05 0.07 0.05"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.14605" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.7" effort="1.3" velocity="2.0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.13846 0 0" rpy="0 0 0"/>
      <mass value="0.115"/>
      <inertia ixx="1.817e-5" ixy="0" ixz="0" iyy="4.398e-4" iyz="0" izz="4.453e-4"/>
    </inertial>
    <collision>
      <!-- forearm tube -->
      <origin xyz="0.0936625 0 0" rpy="0 0 0"/>
      <geometry><box size="0.187325 0.03 0.03"/></geometry>
    </collision>
    <collision>
      <!-- HS-645MG wrist servo and bracket at the wrist axis -->
      <origin xyz="0.187325 0 0" rpy="0 0 0"/>
      <geometry><box size="0.045 0.06 0.045"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.187325 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.7" effort="0.94" velocity="5.0"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0.0181 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="7.357e-6" ixy="0" ixz="0" iyy="6.063e-6" iyz="0" izz="1.191e-5"/>
    </inertial>
    <collision>
      <!-- wrist bracket holding the HS-225MG wrist-rotate servo -->
      <origin xyz="0.017 0 0" rpy="0 0 0"/>
      <geometry><box size="0.04 0.05 0.04"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.034 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="1.5" effort="0.47" velocity="5.0"/>
  </joint>

  <link name="link5">
    <inertial>
      <origin xyz="0.01548 0 0" rpy="0 0 0"/>
      <mass value="0.0805"/>
      <inertia ixx="2.584e-5" ixy="0" ixz="0" iyy="1.024e-5" iyz="0" izz="2.511e-5"/>
    </inertial>
    <collision>
      <!-- gripper palm with the HS-422 gripper servo -->
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <geometry><box size="0.026 0.07 0.04"/></geometry>
    </collision>
  </link>

  <!-- Fingers: opening = left + right displacement; both follow channel 5. -->
  <joint name="finger_left_joint" type="prismatic">
    <parent link="link5"/>
    <child link="finger_left"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.015" effort="10" velocity="0.05"/>
  </joint>

  <link name="finger_left">
    <inertial>
      <origin xyz="0.038 0.003 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="3.633e-7" ixy="0" ixz="0" iyy="9.867e-7" iyz="0" izz="6.833e-7"/>
    </inertial>
    <collision>
      <origin xyz="0.038 0.003 0" rpy="0 0 0"/>
      <geometry><box size="0.028 0.006 0.02"/></geometry>
    </collision>
  </link>

  <joint name="finger_right_joint" type="prismatic">
    <parent link="link5"/>
    <child link="finger_right"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.015" effort="10" velocity="0.05"/>
    <mimic joint="finger_left_joint" multiplier="1" offset="0"/>
  </joint>

  <link name="finger_right">
    <inertial>
      <origin xyz="0.038 -0.003 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="3.633e-7" ixy="0" ixz="0" iyy="9.867e-7" iyz="0" izz="6.833e-7"/>
    </inertial>
    <collision>
      <origin xyz="0.038 -0.003 0" rpy="0 0 0"/>
      <geometry><box size="0.028 0.006 0.02"/></geometry>
    </collision>
  </link>

  <!-- DH frame 5 at the gripper centre, d5 = 68 mm from the wrist: z = approach. -->
  <joint name="tool_joint" type="fixed">
    <parent link="link5"/>
    <child link="tool"/>
    <origin xyz="0.034 0 0" rpy="0 -1.5707963267948966 3.141592653589793"/>
  </joint>

  <link name="tool"/>

</robot>
