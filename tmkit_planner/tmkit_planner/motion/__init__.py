"""The motion layer: OMPL in the planning group's joint space (ROS-free core).

:class:`MotionPlanner` is built once per scene (and thread) and answers many
queries cheaply: the OMPL state space (bounds from the URDF), space
information, validity checker and motion validator are set up once; each
query only makes a fresh planner object (so that a ``seed`` gives the same
path every time).

A query (:meth:`MotionPlanner.plan_to_configuration`,
:meth:`MotionPlanner.plan_to_pose`):

1. checks the start and the goal (``start_invalid`` / ``goal_invalid``,
   naming the colliding pair or the joint out of its limits);
2. tries the straight line from start to goal, checked with
   :meth:`Checker.check_path` at the resolution -- often valid and far
   cheaper than sampling;
3. otherwise runs the OMPL geometric planner (RRTConnect by default, any
   planner of :func:`available_planners` by name) with validity from the
   checker's fast boolean :meth:`Checker.is_valid` and motions checked by
   interpolating so that no joint moves more than ``resolution`` between
   checked states (the checker's own rule), then OMPL's path simplifier;
4. re-checks the final path with :meth:`Checker.check_path` at the
   resolution: a path that fails is a planning failure (``no_path``), never
   an output.

The result (:class:`MotionResult`) carries the full-configuration waypoints,
the group waypoints as a plan-file :class:`~tmkit_planner.planfile.MotionPlan`
(what goes into the plan file), timing statistics and checker call counts.
:meth:`MotionPlanner.time_parameterize` times a motion at its waypoints under
:func:`tmkit_planner.trajectory.limits.joint_limits` and a speed scale
(:mod:`tmkit_planner.trajectory.timing`, TOPP-RA through the waypoints), checking every
timed segment for collisions; :func:`tmkit_ros.planmsg.motion_to_trajectory`
turns that into a ``trajectory_msgs/JointTrajectory``.

OMPL's random seed is process-global: a query seeds it (``seed``), so do not
run OMPL from several threads at once.

Modules: :mod:`.ompl` (the OMPL planners, seeding, the motion validator),
:mod:`.results` (results and statistics), :mod:`.paths` (path simplification,
the re-check and timing), :mod:`.planner` (:class:`MotionPlanner`).
"""

from .ik import FAILURE_REASONS, MotionPlanningError
from .ompl import DEFAULT_PLANNER, UnknownPlannerError, available_planners
from .planner import DEFAULT_SAMPLE_PERIOD, DEFAULT_SHORTCUT_STEP, MotionPlanner
from .results import MotionResult, PlanStats, path_length

__all__ = [
    "DEFAULT_PLANNER",
    "DEFAULT_SAMPLE_PERIOD",
    "DEFAULT_SHORTCUT_STEP",
    "FAILURE_REASONS",
    "MotionPlanner",
    "MotionPlanningError",
    "MotionResult",
    "PlanStats",
    "UnknownPlannerError",
    "available_planners",
    "path_length",
]
