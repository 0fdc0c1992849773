# A task-motion plan: the message form of a TMKit plan file.
# Converting a plan file to this message and back is lossless.

# Stamp of planning time; frame_id is the scene's root frame (usually "world").
std_msgs/Header header

# The plan's operations in execution order.
PlanOp[] ops
