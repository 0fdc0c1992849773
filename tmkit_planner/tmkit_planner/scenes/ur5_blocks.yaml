# A UR5 on the floor with a table and the Sussman-anomaly blocks.  The UR5 of
# example-robot-data has no gripper: tool0 is the end effector, and objects are
# held at the tool flange (think of a suction cup).
name: ur5_blocks
description: UR5 (no gripper, tool0 as end effector), a table and three 5 cm blocks
robot:
  urdf: example-robot-data:ur5            # SRDF defaults to the package's ur5.srdf
  group: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint,
          wrist_1_joint, wrist_2_joint, wrist_3_joint]
  end_effector: tool0
  gripper_links: [wrist_3_link, ee_link]
  configurations:
    up:      # elbow up, tool pointing down
      shoulder_pan_joint: 0.0
      shoulder_lift_joint: -1.571
      elbow_joint: 1.571
      wrist_1_joint: -1.571
      wrist_2_joint: -1.571
      wrist_3_joint: 0.0
  start: up
contact_tolerance: 0.001
frames:
  - name: floor
    parent: world
    pose: {translation: [0.0, 0.0, -0.01]}
    geometry: {type: box, size: [2.0, 2.0, 0.02], color: gray}
    types: [surface]
  - name: table
    parent: floor
    pose: {translation: [0.0, 0.55, 0.11]}
    geometry: {type: box, size: [0.9, 0.4, 0.2], color: wood}
    types: [surface]
  - name: block_a
    parent: table
    pose: {translation: [0.15, -0.05, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: red}
    types: [moveable, stackable]
  - name: block_b
    parent: table
    pose: {translation: [-0.15, -0.05, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: blue}
    types: [moveable, stackable]
  - name: block_c
    parent: block_a
    pose: {translation: [0.0, 0.0, 0.05]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: green}
    types: [moveable, stackable]
allowed_collisions:
  - [floor, base_link]
