# How far one joint may be from its setpoint (position, velocity, acceleration).
# 0: not given here, the controller's default applies; -1: no limit at all.

string name
float64 position      # rad or m
float64 velocity      # rad/s or m/s
float64 acceleration  # rad/s^2 or m/s^2
