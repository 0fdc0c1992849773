"""tmkit_planner: task-motion planning after TMKit.

The ROS-free core (plan files, scenes, checking, task and motion layers) is plain
Python; ``planner_node`` is the thin ROS 2 shell over it.
"""

__version__ = "0.1.0"
