# Published at the boundaries of a plan's actions while a plan executes.

# Status values.
uint8 STARTED=0   # the action begins (published before its motions stream)
uint8 FINISHED=1  # the action's motions and reparents are all done
uint8 FAILED=2    # execution stopped inside this action (violation, cancel or error)

# Time of the event, in the same clock as the streamed JointStates.
std_msgs/Header header

# Index of the action op in the executed plan (0-based).
uint32 op_index

# The grounded action text, e.g. "UNSTACK block_c block_a".
string action

# STARTED, FINISHED or FAILED.
uint8 status

# Human-readable detail, e.g. the reason for FAILED; empty otherwise.
string message
