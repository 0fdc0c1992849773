"""A robot that behaves like hardware: MuJoCo physics behind a joint trajectory controller (ROS-free).

* :mod:`.model` -- the MuJoCo model of a scene (robot from its URDF, objects as free bodies);
* :mod:`.robot` -- :class:`SimRobot`, the controller and the physics step, kinematic or friction grasps,
  faults for tests;
* :mod:`.goals` -- FollowJointTrajectory and GripperCommand goals as ros2_control's controllers judge
  them (tolerances, result codes, stalls);
* :mod:`.goalbook` -- :class:`GoalBook`, the running goals of the sim node's actions on its
  physics thread (preemption, cancel, the judgement after every controller period);
* :mod:`.link` -- :class:`LockstepLink`, controller mode's link to a SimRobot in the same
  process, stepping in lockstep (tests, benchmarks), registered as the controller interface ``sim``.

The node ``tmkit node sim`` (:mod:`tmkit_executor.ros.sim_node`, its parameters in
:mod:`tmkit_executor.ros.sim_params`) puts it on ROS: the controller's topic and
FollowJointTrajectory action in (and a GripperCommand action where the scene's gripper has a
controller of its own), ``joint_states`` out, in real time.
"""

from .goalbook import Goal, GoalBook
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
    "Goal",
    "GoalBook",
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
