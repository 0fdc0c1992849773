# A task-motion plan: the message form of a TMKit plan file.
# Converting a plan file to this message and back is lossless.

# Stamp of planning time; frame_id is the scene's root frame (usually "world").
std_msgs/Header header

# The world the plan was made for: the version of the world it started from (0: the
# scene file's start) and, for every frame it touches (the frames it reparents, the
# frames it puts them on and their parents up the tree), the parent and the pose in
# that parent (aligned arrays; the fields of tmkit_msgs/WorldState of those frames).
# The plan's first op, a one-waypoint motion (its start header), is the start
# configuration.  An executor refuses the plan when its own world differs.  Version 0
# with no frames states nothing; the executor then judges the plan's reparents by
# geometry alone.
uint64 world_version
string world_scene
string[] world_frames
string[] world_parents
geometry_msgs/Pose[] world_poses

# The plan's operations in execution order.
PlanOp[] ops

