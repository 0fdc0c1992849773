# A Franka Panda in front of a wide table with ten 5 cm blocks standing apart,
# with room to grasp each of them and to build a tower of all ten on b0 (front,
# centre).  Blocks sit on the 10 cm grid of the blocks semantics (anchored at b0),
# at least 14 cm apart.  All lengths in metres, angles in radians.
name: panda_tower_room
description: Panda, a 0.5 x 1.2 m table and ten 5 cm blocks standing apart (tower building)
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
  - name: table                           # top at z = 0.2, x from 0.3 to 0.8, y from -0.6 to 0.6
    parent: floor
    pose: {translation: [0.55, 0.0, 0.11]}
    geometry: {type: box, size: [0.5, 1.2, 0.2], color: wood}
    types: [surface]
  - name: b0
    parent: table
    pose: {translation: [-0.10, 0.00, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: red}
    types: [moveable, stackable]
  - name: b1
    parent: table
    pose: {translation: [-0.10, 0.30, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: blue}
    types: [moveable, stackable]
  - name: b2
    parent: table
    pose: {translation: [-0.10, -0.30, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: green}
    types: [moveable, stackable]
  - name: b3
    parent: table
    pose: {translation: [0.10, 0.20, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: yellow}
    types: [moveable, stackable]
  - name: b4
    parent: table
    pose: {translation: [0.10, -0.20, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: [1.0, 0.5, 0.0]}
    types: [moveable, stackable]
  - name: b5
    parent: table
    pose: {translation: [-0.20, 0.50, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: [0.6, 0.2, 0.8]}
    types: [moveable, stackable]
  - name: b6
    parent: table
    pose: {translation: [-0.20, -0.50, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: [0.0, 0.8, 0.8]}
    types: [moveable, stackable]
  - name: b7
    parent: table
    pose: {translation: [0.10, 0.00, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: gray}
    types: [moveable, stackable]
  - name: b8
    parent: table
    pose: {translation: [0.00, 0.40, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: [0.9, 0.4, 0.6]}
    types: [moveable, stackable]
  - name: b9
    parent: table
    pose: {translation: [0.00, -0.40, 0.125]}
    geometry: {type: box, size: [0.05, 0.05, 0.05], color: [0.4, 0.6, 0.2]}
    types: [moveable, stackable]
allowed_collisions:
  - [floor, panda_link0]                  # the robot stands on the floor
