"""A robot that behaves like hardware: MuJoCo physics behind a joint trajectory controller (ROS-free).

* :mod:`.model` -- the MuJoCo model of a scene (robot from its URDF, objects as free bodies);
* :mod:`.robot` -- :class:`SimRobot`, the controller and the physics step, kinematic grasps,
  faults for tests.

The node ``tmkit node sim`` (:mod:`tmkit_executor.ros.sim_node`) puts it on ROS: the
controller's topic interface in, ``joint_states`` out, in real time.
"""

from .model import Gains, SimModel, SimModelError, SimOptions, build_model
from .robot import RESTORE_CLEARANCE, SimRobot, Trajectory, TrajectoryError

__all__ = [
    "RESTORE_CLEARANCE",
    "Gains",
    "SimModel",
    "SimModelError",
    "SimOptions",
    "SimRobot",
    "Trajectory",
    "TrajectoryError",
    "build_model",
]
