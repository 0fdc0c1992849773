"""tmkit_executor: execute, check, replay and record TMKit task-motion plans on ROS 2."""

__version__ = "0.1.0"
