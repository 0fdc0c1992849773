"""A robot that behaves like hardware: MuJoCo physics behind a joint trajectory controller (ROS-free).

* :mod:`.model` -- the MuJoCo model of a scene (robot from its URDF, objects as free bodies);
* :mod:`.robot` -- :class:`SimRobot`, the controller and the physics step, kinematic or friction grasps,
  faults for tests;
* :mod:`.link` -- :class:`LockstepLink`, controller mode's link to a SimRobot in the same
  process, stepping in lockstep (tests, benchmarks).

The node ``tmkit node sim`` (:mod:`tmkit_executor.ros.sim_node`) puts it on ROS: the
controller's topic interface in, ``joint_states`` out, in real time.
"""

from .link import LockstepLink
from .mjmodel import Gains, SimModel, SimModelError, SimOptions, build_model
from .robot import GRASPS, GRIP_SQUEEZE, RESTORE_CLEARANCE, SimRobot, Trajectory, TrajectoryError

__all__ = [
    "GRASPS",
    "GRIP_SQUEEZE",
    "RESTORE_CLEARANCE",
    "Gains",
    "LockstepLink",
    "SimModel",
    "SimModelError",
    "SimOptions",
    "SimRobot",
    "Trajectory",
    "TrajectoryError",
    "build_model",
]
