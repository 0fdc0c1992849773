"""Controller mode: command a joint trajectory controller and follow the robot's joint states (ROS-free).

In its own mode the executor *is* the robot: it streams the states.  In controller mode
(:class:`ControllerRunner`, handed to :class:`~tmkit_executor.execution.Executor` as its
``runner``) a real or simulated arm moves, and the executor watches it:

1. **Before anything is sent** the controller must be reachable (:meth:`RobotLink.ready`:
   a subscriber on its command topic, or its action server) and the robot's state fresh
   (one within ``feedback_timeout``); otherwise the plan is refused.
2. **Per motion**, the robot must be at the motion's start (every joint within
   ``start_tolerance`` of the checked plan; for the first motion the plan is refused,
   later the goal aborts); then the motion's checked, timed trajectory goes to the
   controller, to start ``lead_time`` from now.
3. **Tracking.** Each measured state (the robot's ``joint_states``, taken as the truth)
   is compared with the timed plan at its stamp: every joint within its
   **path tolerance** while the motion runs; once its time is over, every joint within
   its **goal tolerance** within ``goal_time_tolerance`` seconds (then the motion is
   done), as ``control_msgs/FollowJointTrajectory`` defines them.
4. **Events** (reparents, actions) are emitted when the robot has reached the motion
   before them, stamped with that measured state, and the world follows the measured
   configuration.
5. **Stops.** On a tolerance violation, a cancel, or lost feedback (no state for
   ``feedback_timeout`` seconds) the controller gets a **hold trajectory** at the last
   measured state (one point, at rest), and the goal ends with a result that says
   which: aborted (violation, lost feedback) or canceled.  After a hold, the runner
   waits up to ``settle_time`` for the arm to come to rest (:data:`REST_MOTION` over
   :data:`REST_STATES` states), so the world says where it stopped.

The package, by seam:

* :mod:`.link` -- :class:`RobotLink`, the interface the runner drives, and the registry of
  controller interfaces by name (:func:`register_link`, :func:`create_link`);
* :mod:`.runner` -- :class:`ControllerRunner`, the rules above;
* :mod:`.gripper` -- a gripper with a controller of its own (``robot.gripper_controller``);
* :mod:`.settings` -- :class:`ControllerSettings` and the node's parameters read as them;
* :mod:`.tracking` -- the tracking errors of a goal and how a goal stops.
"""

from .gripper import GripperPath, OwnGripper, own_gripper
from .link import (
    LIMIT_SLACK,
    GripResult,
    LinkKind,
    Measured,
    RobotLink,
    create_link,
    link_kind,
    link_names,
    register_link,
)
from .runner import REST_MOTION, REST_STATES, ControllerRunner
from .settings import ControllerSettings, parse_tolerances, settings_of, tolerance_summary
from .tracking import Stop, TrackingStats

__all__ = [
    "LIMIT_SLACK",
    "REST_MOTION",
    "REST_STATES",
    "ControllerRunner",
    "ControllerSettings",
    "GripResult",
    "GripperPath",
    "LinkKind",
    "Measured",
    "OwnGripper",
    "RobotLink",
    "Stop",
    "TrackingStats",
    "create_link",
    "link_kind",
    "link_names",
    "own_gripper",
    "parse_tolerances",
    "register_link",
    "settings_of",
    "tolerance_summary",
]
