# A Franka Panda on the floor, a table in front of it and TMKit's Sussman-anomaly
# blocks: C on A, A and B on the table.  All lengths in metres, angles in radians.
name: panda_far_table
description: panda_blocks plus a second table 1.6 m away, out of reach
robot:
  urdf: example-robot-data:panda          # SRDF defaults to the package's panda.srdf
  group: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,
          panda_joint5, panda_joint6, panda_joint7]
  end_effector: panda_hand_tcp
  gripper_links: [panda_hand, panda_leftfinger, panda_rightfinger]
  configurations:
    ready:   # Panda's ready pose, fingers open
      panda_joint1: 0.0
      panda_joint2: -0.785
      panda_joint3: 0.0
      panda_joint4: -2.356
      panda_joint5: 0.0
      panda_joint6: 1.571
      panda_joint7: 0.785
      panda_finger_joint1: 0.04           # panda_finger_joint2 mimics it
  start: ready
contact_tolerance: 0.001
frames:
  - name: floor
    parent: world
    pose: {translation: [0.0, 0.0, -0.01]}
    geometry: {type: box, size: [2.0, 2.0, 0.02], color: gray}
    types: [surface]
  - name: table                           # top at z = 0.2, x from 0.35 to 0.75
    parent: floor
    pose: {translation: [0.55, 0.0, 0.11]}
    geometry: {type: box, size: [0.4, 0.9, 0.2], color: wood}
    types: [surface]
  - name: block_a
    parent: table
    pose: {translation: [-0.05, 0.15, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: red}
    types: [moveable, stackable]
  - name: block_b
    parent: table
    pose: {translation: [-0.05, -0.15, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: blue}
    types: [moveable, stackable]
  - name: block_c
    parent: block_a
    pose: {translation: [0.0, 0.0, 0.05]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: green}
    types: [moveable, stackable]
  - name: far_table
    parent: floor
    pose: {translation: [1.8, 0.0, 0.11]}
    geometry: {type: box, size: [0.4, 0.4, 0.2], color: wood}
    types: [surface]
  - name: block_d
    parent: far_table
    pose: {translation: [0.05, 0.05, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: yellow}
    types: [moveable, stackable]
allowed_collisions:
  - [floor, panda_link0]                  # the robot stands on the floor
