<?xml version="1.0"?>
<!-- The 2-DOF arm of the paper's Appendix C with Table 1's values: l1 = 0.2 m, l2 = 0.1 m,
     m1 = 10 kg, m2 = 5 kg, a1 = a2 = 50 N·m·s/rad. Each link's mass is a point at its far end,
     the reading whose mass matrix is eq. (25)'s M11 = m2 l2² + 2 l1 l2 m2 c2 + (m1+m2) l1².
     The arm moves in the x-y plane (joints about z); gravity is (0, -g, 0), so θ = 0 points
     the arm horizontally along x. The effort limit is above every scenario's 200 N·m. -->
<robot name="two_link">
  <link name="base"/>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="100"/>
    <dynamics damping="50" friction="0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="10"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.2 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1000" velocity="100"/>
    <dynamics damping="50" friction="0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.1 0 0"/>
      <mass value="5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="tool" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.1 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
