"""tmkit_planner: task-motion planning after TMKit.

The ROS-free core (plan files, scenes, checking, task and motion layers) is plain
Python; ``tmkit_planner.ros`` holds the ROS 2 adapters and the thin planner node over it.
"""

__version__ = "0.1.0"
