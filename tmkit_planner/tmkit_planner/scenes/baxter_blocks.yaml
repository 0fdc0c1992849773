# Rethink Baxter (example-robot-data) and TMKit's baxter-sussman demo world: a front
# table turned -45 degrees about z, three 10 cm blocks (C on A, A and B on the table),
# and TMKit's grasp frame end_effector_grasp on the right gripper.  The right arm plans
# (the grasp frame's chain).  All lengths in metres, angles in radians.
name: baxter_blocks
description: Baxter, TMKit's front table and three 10 cm blocks (Sussman anomaly start)
robot:
  urdf: example-robot-data:baxter_description/urdf/baxter.urdf
  srdf: example-robot-data:baxter_description/srdf/baxter_manipulation.srdf
  group: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
  end_effector: right_gripper           # the frame of URDF joint right_endpoint, approach +z
  gripper_links: [right_hand_link, right_gripper_base_link, right_gripper]
  configurations:
    # TMKit's q0.tmp, except left_s0: 2.042 there is outside this URDF's +-1.7017,
    # and at the limit the left elbow touches the head; 1.2 keeps the left arm clear
    tmkit_q0:
      head_pan: 0.0
      right_s0: 0.15708
      right_s1: -0.785398
      right_e0: 0.0
      right_e1: 0.785398
      right_w0: 0.0
      right_w1: 1.570796
      right_w2: 0.0
      left_s0: 1.2
      left_s1: -1.570796
      left_e0: 0.0
      left_e1: 2.356194
      left_w0: 0.0
      left_w1: 0.785398
      left_w2: 0.0
      l_gripper_l_finger_joint: 0.0
      l_gripper_r_finger_joint: 0.0
      r_gripper_l_finger_joint: 0.0
      r_gripper_r_finger_joint: 0.0
  start: tmkit_q0
contact_tolerance: 0.001
frames:
  - name: table_base                    # TMKit's table.robray: (.1, -.3, .05), yaw -45 deg
    parent: world
    pose: {translation: [0.1, -0.3, 0.05], rpy: [0.0, 0.0, -0.7853981633974483]}
  - name: front_table
    parent: table_base
    pose: {translation: [0.6, 0.0, 0.0]}
    geometry: {type: box, size: [0.75, 0.75, 0.01], color: [0.6, 0.3, 0.6, 0.5]}
    types: [surface]
  - name: block_a                       # on the table: (10 cm + 1 cm) / 2 + 0.1 mm
    parent: front_table
    pose: {translation: [0.0, 0.0, 0.0551]}
    geometry: {type: box, size: [0.1, 0.1, 0.1], color: red}
    types: [moveable, stackable]
  - name: block_b
    parent: front_table
    pose: {translation: [0.0, -0.25, 0.0551]}
    geometry: {type: box, size: [0.1, 0.1, 0.1], color: blue}
    types: [moveable, stackable]
  - name: block_c                       # on block_a: 10 cm + 0.1 mm
    parent: block_a
    pose: {translation: [0.0, 0.0, 0.1001]}
    geometry: {type: box, size: [0.1, 0.1, 0.1], color: green}
    types: [moveable, stackable]
  - name: end_effector_grasp            # TMKit's grasp frame (class.robray), pi about y
    parent: right_gripper
    pose: {translation: [0.0, 0.0, 0.075], quaternion: [0.0, 1.0, 0.0, 0.0]}
