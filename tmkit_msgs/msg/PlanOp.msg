# One operation of a task-motion plan: one statement group of a TMKit plan file.
# Exactly one of the payloads below is meaningful, selected by `type`.

# Op types.
uint8 ACTION=0       # a discrete action ("a" line); see `action`
uint8 MOTION_PLAN=1  # a motion plan ("m" line and its "p" lines); see `motion`
uint8 REPARENT=2     # a scene-graph reparent ("r" line); see `frame`, `new_parent`

# Which kind of op this is: ACTION, MOTION_PLAN or REPARENT.
uint8 type

# ACTION: the grounded action text, e.g. "PICK-UP block_a" (empty for TMKit's bare "a").
string action

# MOTION_PLAN: the path. `joint_names` are the plan's configuration variables (the "m"
# line), each point's `positions` one waypoint (a "p" line). `time_from_start`,
# velocities and accelerations are filled when the motion is time-parameterized and
# left empty (all-zero times) for an untimed plan-file motion.
trajectory_msgs/JointTrajectory motion

# REPARENT: the frame that moves to a new parent (e.g. an object being grasped) ...
string frame
# ... and its new parent frame (e.g. the end-effector link, or the surface it is placed on).
string new_parent
