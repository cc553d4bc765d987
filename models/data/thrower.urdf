<?xml version="1.0"?>
<!-- skipsim's throwing hand (docs/arm.md, "The throwing hand"): the Schunk WSG 50 of
     wsg_50.urdf (same body, fingers, stroke and drive) with a back stop on its palm that seats
     the stone between the pads and holds it by geometry against loads pushing it into the
     hand, designed for this project.

     Why there: the pick leaves the fingers only the part of the stone that overhangs the table
     corner (a lens 16 mm deep), with the stone's centre 19 mm beyond the finger tips, and the
     drag before it holds the stone by its rim with the tips 4 mm above the table: nothing may
     reach beyond the finger tips. After the lift the planner points the approach up and relaxes
     the grip below the stone's weight (planner docs: seating); the stone slides 57 mm down the
     pads onto a V of two idler rollers (modelled as faces of friction 0.05, their rolling
     resistance) that touch its rim at +-25 deg from the approach axis, and is squeezed again
     with its centre 30 mm behind the grasp point, between the pads. A load through the stone's
     centre that pushes it into the hand within 25 deg of the approach is then held by the V by
     geometry, whatever the pads' friction (beyond it a disc rolls out along one face, rubber or
     roller alike: measured in the arm crate's tests).

     Numbers: body mass 0.988882 kg (the WSG 50's) + stem 0.6 g + V rollers 2 x 0.6 g + the
     spinner's motor 20 g (in the palm, driving the disc through a belt in the left finger: a
     motor in the finger made the fingers' masses unequal, which the WSG 50's drive does not
     expect: a relaxed grip then let the stone walk out sideways); inertia of the assembly
     about its centre of mass (solid boxes; the motor's 20 g near the centre not added); V face boxes 10 x 3 x 17.3 mm,
     posed from the angle, a 0.5 mm clearance and the seat of the paper's puck (radius 35 mm:
     models::BackStop; a test checks every face against it). The fingers are wsg_50.urdf's
     (same joints, masses and stroke), with the spinner's discs in their pads.

     The spinner: the seated stone's axis is the fingers' closing axis, so a disc in each pad,
     coaxial with the seated stone, can turn it about its own axis: the left disc is driven
     (a flat brushless motor's class: 0.1 N m, 150 rad/s = 24 rev/s), the right one idles.
     They stand 1 mm proud of the pads, so the squeezed stone is held between them alone and
     the pads' rubber does not brake its spin; the V's rollers then carry the rim as it turns.
     The planner commands the disc's speed during the load-up (release.spin). -->
<robot name="thrower" xmlns:drake="http://drake.mit.edu">
  <link name="thrower_body">
    <inertial>
      <origin xyz="0 0.0000781672 0" rpy="0 0 0"/>
      <mass value="1.010748"/>
      <inertia ixx="0.000642518" ixy="0" ixz="0" iyy="0.001962743" iyz="0" izz="0.002192970"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.146 0.0725 0.05"/></geometry>
    </collision>
    <!-- the stem, palm face (y = 36.25 mm) to 1 mm before the V's apex -->
    <collision>
      <origin xyz="0 0.038040042 0" rpy="0 0 0"/>
      <geometry><box size="0.008 0.003580084 0.008"/></geometry>
    </collision>
    <!-- the V's two roller faces: each box's local y is the face normal (towards the
         seated stone's centre at y = 80 mm), rolled +-25 deg about x -->
    <collision>
      <origin xyz="0 0.043229194 -0.008694210" rpy="0.436332313 0 0"/>
      <geometry><box size="0.010 0.003 0.017320768"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.05"/></drake:proximity_properties>
    </collision>
    <collision>
      <origin xyz="0 0.043229194 0.008694210" rpy="-0.436332313 0 0"/>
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
  <!-- the spinner (docs/arm.md, "The spinner"): a disc in each finger's pad, coaxial with the
       seated stone (its centre 30.5 mm behind the grasp point, the V's seat less its clearance:
       y = 79.5 mm in the body frame; a stone off the axis would be made to orbit it),
       standing 1 mm proud of the pad so that the seated, squeezed stone is held by the two
       discs alone (with 40 N the contacts sink 0.2 mm in): the left one driven (speed servo, torque and speed limit of the joint's
       <limit>, rotor inertia of its transmission), the right one idling on a bearing. Discs:
       aluminium with a rubber face, radius 9 mm, 3 mm thick, 2 g; the motor is in the palm. -->
  <link name="thrower_spinner">
    <inertial>
      <origin xyz="-0.0005 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="8.1e-08" ixy="0" ixz="0" iyy="4.2e-08" iyz="0" izz="4.2e-08"/>
    </inertial>
    <collision>
      <origin xyz="-0.0005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.009" length="0.003"/></geometry>
    </collision>
  </link>
  <link name="thrower_idler">
    <inertial>
      <origin xyz="0.0005 0 0" rpy="0 0 0"/>
      <mass value="0.002"/>
      <inertia ixx="8.1e-08" ixy="0" ixz="0" iyy="4.2e-08" iyz="0" izz="4.2e-08"/>
    </inertial>
    <collision>
      <origin xyz="0.0005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.009" length="0.003"/></geometry>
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
  <joint name="thrower_spinner_joint" type="continuous">
    <parent link="thrower_left_finger"/>
    <child link="thrower_spinner"/>
    <origin xyz="0 0.002367 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="0.1" velocity="150"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="thrower_idler_joint" type="continuous">
    <parent link="thrower_right_finger"/>
    <child link="thrower_idler"/>
    <origin xyz="0 0.002367 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="0.1" velocity="150"/>
    <dynamics damping="0.000001" friction="0"/>
  </joint>
  <transmission name="thrower_spinner_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="thrower_spinner_joint"/>
    <actuator name="thrower_spinner_motor">
      <drake:gear_ratio value="1"/>
      <drake:rotor_inertia value="0.000003"/>
    </actuator>
  </transmission>
  <!-- the idler's bearing carries a hub of the rotor's inertia: the two discs then have the
       same (a bare 2 g disc, 8e-8 kg m^2, is too light a link for the multibody's contact
       steps: it spun up to 10^4 rad/s under a squeeze) -->
  <transmission name="thrower_idler_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="thrower_idler_joint"/>
    <actuator name="thrower_idler_hub">
      <drake:gear_ratio value="1"/>
      <drake:rotor_inertia value="0.000003"/>
    </actuator>
  </transmission>
</robot>
