# Where the gripper is to go, and the most effort it may exert getting there.
float64 position
float64 max_effort
