"""tmkit_planner: task-motion planning after TMKit.

The ROS-free core (plan files, scenes, checking, task and motion layers) is plain
Python; ``tmkit_planner.ros`` holds the thin planner and dispatcher nodes over it, on
``tmkit_ros``, the ROS layer every node shares (shipped by this ROS package).
"""

__version__ = "0.1.0"
