<?xml version="1.0"?>
<!-- skipsim's throwing hand (docs/arm.md, "The throwing hand"): the Schunk WSG 50 of
     wsg_50.urdf (same body, fingers, stroke and drive) with a back stop that holds the stone
     by geometry along the throw, designed for this project.

     Why a back stop on the palm: the pick leaves the fingers only the part of the stone that
     overhangs the table corner (a lens 16 mm deep), with the stone's centre 19 mm beyond the
     finger tips, and the drag before it holds the stone by its rim with the tips 4 mm above
     the table. Anything beyond the finger tips (a lip behind the stone's far rim, a pad on its
     axis) would be driven into the table in that drag; what is left is the stone's near rim,
     8 mm behind the grasp point. The back stop is a V of two idler rollers (modelled as faces
     of friction 0.05, their rolling resistance) touching the near rim at +-25 deg from the
     approach axis, 0.5 mm clear of it when the stone is grasped, carried on a stem between the
     fingers (8 x 8 mm, aluminium). Its front end is 1.3 mm above the stone's top face in the
     drag's rim grasp. A load through the stone's centre that pushes it back into the hand
     within 25 deg of the approach is held by the V by geometry, whatever the pads' friction
     (beyond it the disc rolls out along one face, rubber or roller alike: measured in the arm
     crate's tests), so the faces may as well roll.

     Sized for the paper's puck at the planner's corner inset (radius 35 mm, centre 27 mm
     ahead of the grasp point): models::Hand::fits refuses a stone the V would cut into.

     Numbers: body mass 0.988882 kg (the WSG 50's) + stem 10.5 g + V rollers 2 x 0.6 g;
     inertia of the assembly about its centre of mass (solid boxes); V face boxes 10 x 3 x
     17.3 mm, posed from the angle, the 0.5 mm clearance and the stone's seat (models::BackStop;
     a test checks every face against them).
     The fingers are wsg_50.urdf's. -->
<robot name="thrower" xmlns:drake="http://drake.mit.edu">
  <link name="thrower_body">
    <inertial>
      <origin xyz="0 0.000821062 0" rpy="0 0 0"/>
      <mass value="1.000597"/>
      <inertia ixx="0.000700754" ixy="0" ixz="0" iyy="0.001962848" iyz="0" izz="0.002251206"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.146 0.0725 0.05"/></geometry>
    </collision>
    <!-- the stem, palm face (y = 36.25 mm) to 1 mm before the V's apex -->
    <collision>
      <origin xyz="0 0.066540042 0" rpy="0 0 0"/>
      <geometry><box size="0.008 0.060580084 0.008"/></geometry>
    </collision>
    <!-- the V's two roller faces: each box's local y is the face normal (towards the
         stone's centre at y = 137 mm), rolled +-25 deg about x -->
    <collision>
      <origin xyz="0 0.100229194 -0.008694210" rpy="0.436332313 0 0"/>
      <geometry><box size="0.010 0.003 0.017320768"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.05"/></drake:proximity_properties>
    </collision>
    <collision>
      <origin xyz="0 0.100229194 0.008694210" rpy="-0.436332313 0 0"/>
      <geometry><box size="0.010 0.003 0.017320768"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.05"/></drake:proximity_properties>
    </collision>
  </link>
  <link name="thrower_left_finger">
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
  <link name="thrower_right_finger">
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
  <joint name="thrower_left_finger_joint" type="prismatic">
    <parent link="thrower_body"/>
    <child link="thrower_left_finger"/>
    <origin xyz="0 0.077133 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.21"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="thrower_right_finger_joint" type="prismatic">
    <parent link="thrower_body"/>
    <child link="thrower_right_finger"/>
    <origin xyz="0 0.077133 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.055" effort="80" velocity="0.21"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
