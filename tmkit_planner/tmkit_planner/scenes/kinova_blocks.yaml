# A Kinova Jaco 2 (j2s6s200: six joints, three of them continuous) on the floor, a table
# and two 5 cm blocks.  Its fingers are fixed in example-robot-data's URDF, so objects are
# held at the fingertips (think of a suction cup); the grasp frame turns the hand's
# end-effector frame (approach along its +x) into the +z approach the planner uses.
name: kinova_blocks
description: Kinova Jaco 2 (three continuous joints), a table and two 5 cm blocks
robot:
  urdf: example-robot-data:kinova           # SRDF defaults to the package's kinova.srdf
  group: [j2s6s200_joint_1, j2s6s200_joint_2, j2s6s200_joint_3,
          j2s6s200_joint_4, j2s6s200_joint_5, j2s6s200_joint_6]
  tool_frames:
    - name: end_effector_grasp              # approach +z, fingers closing along +y
      parent: j2s6s200_end_effector
      pose: {rpy: [0.0, 1.5707963267948966, 0.0]}
  end_effector: end_effector_grasp
  gripper_links: [j2s6s200_link_6, j2s6s200_end_effector, j2s6s200_link_finger_1,
                  j2s6s200_link_finger_tip_1, j2s6s200_link_finger_2, j2s6s200_link_finger_tip_2]
  configurations:
    ready:   # the hand 0.4 m ahead, 0.45 m up, pointing down
      j2s6s200_joint_1: 1.55
      j2s6s200_joint_2: 2.92
      j2s6s200_joint_3: 4.36
      j2s6s200_joint_4: 0.0
      j2s6s200_joint_5: 1.45
      j2s6s200_joint_6: 0.0
  start: ready
contact_tolerance: 0.001
frames:
  - name: floor
    parent: world
    pose: {translation: [0.0, 0.0, -0.01]}
    geometry: {type: box, size: [2.0, 2.0, 0.02], color: gray}
    types: [surface]
  - name: table                             # top at z = 0.2, x from 0.3 to 0.7
    parent: floor
    pose: {translation: [0.5, 0.0, 0.11]}
    geometry: {type: box, size: [0.4, 0.8, 0.2], color: wood}
    types: [surface]
  - name: block_a
    parent: table
    pose: {translation: [-0.05, 0.12, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: red}
    types: [moveable, stackable]
  - name: block_b
    parent: table
    pose: {translation: [-0.05, -0.12, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: blue}
    types: [moveable, stackable]
allowed_collisions:                         # the package's SRDF disables no pairs: adjacent links touch
  - [floor, base]
  - [floor, j2s6s200_link_base]
  - [j2s6s200_link_base, j2s6s200_link_1]
  - [j2s6s200_link_1, j2s6s200_link_2]
  - [j2s6s200_link_2, j2s6s200_link_3]
  - [j2s6s200_link_3, j2s6s200_link_4]
  - [j2s6s200_link_4, j2s6s200_link_5]
  - [j2s6s200_link_5, j2s6s200_link_6]
  - [j2s6s200_link_6, j2s6s200_link_finger_1]
  - [j2s6s200_link_6, j2s6s200_link_finger_2]
  - [j2s6s200_link_finger_1, j2s6s200_link_finger_tip_1]
  - [j2s6s200_link_finger_2, j2s6s200_link_finger_tip_2]
