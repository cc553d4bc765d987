<?xml version="1.0"?>
<!-- skipsim's Schunk WSG 50 two-finger gripper, written for this project from the numbers of
     Drake's wsg_50_description/sdf/schunk_wsg_50_with_tip.sdf (see CREDITS.md):
     body 0.988882 kg, collision box 0.146 x 0.0725 x 0.05 m; fingers 0.05 kg, box
     0.012 x 0.082 x 0.02 m whose centres sit 0.077133 m out along the body's +y (the approach
     direction); prismatic fingers with 0..55 mm stroke each, 80 N effort (the real gripper).
     Differences from that file, on purpose:
     - inertias are the solid-box values for these masses and boxes (the source's 0.16 kg m^2
       for a 50 g finger is a placeholder that would make the fingers sluggish);
     - each finger's coordinate is its opening: at q = 0 the inner finger faces meet at the
       centre, so the grasp width is q_left + q_right (0..110 mm);
     - velocity 0.21 m/s per finger (the real gripper's 420 mm/s is the width rate). -->
<robot name="wsg_50">
  <link name="wsg_body">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.988882"/>
      <inertia ixx="0.000639168" ixy="0" ixz="0" iyy="0.001962601" iyz="0" izz="0.002189735"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.146 0.0725 0.05"/></geometry>
    </collision>
  </link>
  <link name="wsg_left_finger">
    <inertial>
      <origin xyz="-0.006 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2.96833e-05" ixy="0" ixz="0" iyy="2.26667e-06" iyz="0" izz="2.86167e-05"/>
    </inertial>
    <collision>
      <origin xyz="-0.006 0 0" rpy="0 0 0"/>
      <geometry><box size="0.012 0.082 0.02"/></geometry>
    </collision>
  </link>
  <link name="wsg_right_finger">
    <inertial>
      <origin xyz="0.006 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="2.96833e-05" ixy="0" ixz="0" iyy="2.26667e-06" iyz="0" izz="2.86167e-05"/>
    </inertial>
    <collision>
      <origin xyz="0.006 0 0" rpy="0 0 0"/>
      <geometry><box size="0.012 0.082 0.02"/></geometry>
    </collision>
  </link>
  <joint name="wsg_left_finger_joint" type="prismatic">
    <parent link="wsg_body"/>
    <child link="wsg_left_finger"/>
    <origin xyz="0 0.077133 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.21"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="wsg_right_finger_joint" type="prismatic">
    <parent link="wsg_body"/>
    <child link="wsg_right_finger"/>
    <origin xyz="0 0.077133 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.21"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
