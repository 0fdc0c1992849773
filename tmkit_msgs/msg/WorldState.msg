# The world as the executor keeps it: the robot's configuration and every scene frame's
# parent and pose in that parent.  Published on tmkit/world (reliable, transient local)
# at start, after every reparent and at the end (or abort) of every goal; the planner
# plans from the latest one and the monitor follows it.  The scene file gives only the
# first world.

# Stamp of the change (the stream clock of the state it happened at); frame_id is the
# scene's root frame (usually "world").
std_msgs/Header header

# Increases by one on every change, starting at 1 for the scene file's start.
# 0 means "no world": in a request, plan from the current world (see srv/PlanTask).
uint64 version

# Name of the scene this world belongs to (e.g. "panda_blocks").
string scene

# The robot's configuration: every joint of the scene's robot, positions in rad / m.
sensor_msgs/JointState robot

# Every environment frame of the scene (scene-file order), its parent frame and its pose
# in that parent (aligned arrays).
string[] frames
string[] parents
geometry_msgs/Pose[] poses

# Frames the robot holds now, and for each the frame it was taken from (aligned).
string[] held
string[] held_from
