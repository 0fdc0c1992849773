# The result of checking robot states against the scene (joint limits, self-collision,
# collisions with the environment and with attached objects).

# Time of the checked state (stream clock), or of the check for whole plans.
std_msgs/Header header

# True when no violation was found.
bool ok

# Index of the plan op being executed/checked when the report was made (0-based);
# -1 when the report is not tied to a plan op (e.g. a monitor watching a raw stream).
int32 op_index

# Index of the waypoint within that op's motion (0-based), -1 when not applicable.
int32 waypoint_index

# Time of the checked state since the start of the plan, in seconds.
float64 time

# One line per violation, e.g. "collision panda_link1 <-> panda_hand" or
# "panda_joint4 above upper limit -0.0698". Empty when ok.
string[] violations

# Smallest distance between any checked pair of bodies, in meters (negative for
# penetration); NaN when distances were not computed.
float64 min_distance

# Number of states checked so far for this report (a monitor's running count).
uint64 states_checked
