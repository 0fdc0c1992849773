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

# The monitor's own counts (all 0 in the executor's reports, whose states_checked counts the
# states it streamed).  The monitor receives every state of the stream it judges and either
# checks it (states_checked), skips it inside a span it certified in one step while behind
# (states_skipped: its limits checked, its collisions covered by the span), does not check it
# (states_unchecked: two publishers interleave, or a malformed message) or, when it stopped
# first, leaves it (states_left).
uint64 states_received
uint64 states_skipped
uint64 states_unchecked
uint64 states_left

# States the publisher sent that never arrived (gaps in its publication sequence numbers).
uint64 states_lost

# Steps between received states that could not be proven collision-free (not collisions).
uint64 uncertified_steps

# Violation episodes reported so far (violations lists the distinct texts, at most 20).
uint64 violation_count

# Largest time (s) from receiving a state to checking it.
float64 max_lag

# True on the monitor's last report, sent when it stops.
bool final
