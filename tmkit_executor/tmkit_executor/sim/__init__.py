"""A robot that behaves like hardware: MuJoCo physics behind a joint trajectory controller (ROS-free).

* :mod:`.model` -- the MuJoCo model of a scene (robot from its URDF, objects as free bodies);
* :mod:`.robot` -- :class:`SimRobot`, the controller and the physics step, kinematic or friction grasps,
  faults for tests;
* :mod:`.goals` -- FollowJointTrajectory and GripperCommand goals as ros2_control's controllers judge
  them (tolerances, result codes, stalls);
* :mod:`.link` -- :class:`LockstepLink`, controller mode's link to a SimRobot in the same
  process, stepping in lockstep (tests, benchmarks).

The node ``tmkit node sim`` (:mod:`tmkit_executor.ros.sim_node`) puts it on ROS: the
controller's topic and FollowJointTrajectory action in (and a GripperCommand action where the
scene's gripper has a controller of its own), ``joint_states`` out, in real time.
"""

from .goals import ControllerTolerances, GoalError, GoalOutcome, GripGoal, GripStatus, TrajectoryGoal, start_goal
from .link import LockstepLink
from .mjmodel import Gains, SimModel, SimModelError, SimOptions, build_model
from .robot import GRASPS, GRIP_SQUEEZE, RESTORE_CLEARANCE, SimRobot, Trajectory, TrajectoryError

__all__ = [
    "GRASPS",
    "GRIP_SQUEEZE",
    "RESTORE_CLEARANCE",
    "ControllerTolerances",
    "Gains",
    "GoalError",
    "GoalOutcome",
    "GripGoal",
    "GripStatus",
    "LockstepLink",
    "SimModel",
    "SimModelError",
    "SimOptions",
    "SimRobot",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryGoal",
    "build_model",
    "start_goal",
]
