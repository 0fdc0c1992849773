# ROS parameters of tmkit's nodes, one section per node name, for
#   tmkit node planner --ros-args --params-file examples/params/panda_blocks.yaml
#   tmkit node executor --ros-args --params-file examples/params/panda_blocks.yaml
# (a node reads its own section). Every parameter, its type and default:
# docs/node-parameters.md; tests/test_node_parameters.py keeps this file in step with them.
tmkit_planner:
  ros__parameters:
    scene: panda_blocks        # a bundled scene name or a scene YAML file
    seed: 0                    # request seeds of -1 take a random one
    timeout: 60.0              # s, the longest a request may plan
    workers: 2                 # planning processes
    gripper_motions: true      # false: TMKit's kinematic grasps (tmkit plan --kinematic-grasps)
tmkit_executor:
  ros__parameters:
    scene: panda_blocks
    rate: 250.0                # Hz of joint_states while streaming
    speed_scale: 1.0           # in (0, 1]
tmkit_monitor:
  ros__parameters:
    scene: panda_blocks
