# Published when a plan's reparent op is executed: `frame` now moves with `new_parent`.

# Time of the reparent, in the same clock as the streamed JointStates;
# frame_id is the new parent frame.
std_msgs/Header header

# Index of the reparent op in the executed plan (0-based).
uint32 op_index

# The frame being reparented (e.g. "block_a").
string frame

# Its new parent frame (e.g. "panda_hand_tcp" after a grasp, "table" after a place).
string new_parent

# Pose of `frame` expressed in `new_parent` at the moment of the reparent, computed by
# the scene graph (the world pose of the frame is unchanged by a reparent).
geometry_msgs/Pose pose
