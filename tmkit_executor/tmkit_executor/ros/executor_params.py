"""The executor node's parameters: declared with their descriptions and ranges, read as settings."""

from __future__ import annotations

from tmkit_planner import defaults
from tmkit_ros.params import AT_START, SAFETY, SCENE, Param, Values

from ..controller import ControllerSettings, link_kind, settings_of
from ..execution import ExecutionSettings
from .robot_link import AUTO, auto_interface  # registers the node's controller interfaces (topic, action)

__all__ = [
    "CONTROLLER_PARAMETERS",
    "MODES",
    "PARAMETERS",
    "check_mode",
    "controller_interface",
    "controller_settings",
    "settings",
]

#: The executor's modes: it streams the states itself, or commands a controller through a
#: registered controller interface (:func:`controller_interface`).
MODES = ("stream", "controller")

#: The executor's parameters; a job's settings default to :class:`ExecutionSettings`'.
PARAMETERS: tuple[Param, ...] = (
    SCENE,
    Param("start", "", "One-waypoint plan file with the start configuration; empty: the scene's start.", AT_START),
    Param(
        "rate",
        ExecutionSettings.rate,
        "Stream rate of joint_states while executing (Hz); used from the next goal on.",
        fp=(1.0, 10000.0),
    ),
    Param(
        "speed_scale",
        ExecutionSettings.speed_scale,
        "Velocity scale for untimed motions in (0, 1]; a goal's nonzero speed_scale wins.",
        fp=(defaults.MIN_SPEED_SCALE, defaults.MAX_SPEED_SCALE),
    ),
    Param(
        "allow_unchecked",
        ExecutionSettings.allow_unchecked,
        "Stream plans that fail the pre-check (limits, collisions, jumps) with a warning; "
        "online checks still stop the stream.",
        SAFETY,
    ),
    Param("auto_execute", False, "Execute every new plan published on tmkit/plan."),
    Param(
        "idle_rate",
        10.0,
        "Rate of joint_states with the current state while idle (Hz); 0 disables.",
        AT_START,
        fp=(0.0, 1000.0),
    ),
    Param("marker_rate", 10.0, "Rate of tmkit/scene_markers (Hz); 0 disables.", AT_START, fp=(0.0, 100.0)),
    Param("markers_include_robot", False, "Also draw the robot's collision geometries in tmkit/scene_markers."),
    Param("frame_id", "world", "Frame of the scene markers and worlds (the scene's root).", AT_START),
    Param(
        "stream_priority",
        ExecutionSettings.stream_priority,
        "SCHED_FIFO priority (1-99) of the stream thread; 0 keeps normal scheduling. "
        "Needs CAP_SYS_NICE or an rtprio limit; falls back with a warning.",
        ir=(0, 99),
    ),
    Param(
        "check_resolution",
        ExecutionSettings.check_resolution,
        "Maximum joint step between states checked before streaming (rad).",
        SAFETY,
        fp=(1e-5, 1.0),
    ),
    Param(
        "jump_tolerance",
        ExecutionSettings.jump_tolerance,
        "Largest allowed gap between a motion's first waypoint and the current state (rad).",
        SAFETY,
        fp=(0.0, 1.0),
    ),
    Param(
        "world_position_tolerance",
        ExecutionSettings.world_position_tolerance,
        "A plan is held to the world it was made for: how far (m) a frame it touches may be from "
        "where the plan assumed it before the plan is refused.",
        SAFETY,
        fp=(0.0, 1.0),
    ),
    Param(
        "world_angle_tolerance",
        ExecutionSettings.world_angle_tolerance,
        "How much (rad) a frame the plan touches may be turned from the orientation the plan assumed.",
        SAFETY,
        fp=(0.0, 3.2),
    ),
    Param(
        "report_period",
        ExecutionSettings.report_period,
        "Seconds of plan time between running CheckReports while streaming; 0 disables.",
        fp=(0.0, 3600.0),
    ),
    Param(
        "mode",
        "stream",
        "'stream': the executor publishes the states itself (no robot); 'controller': it commands a "
        "joint_trajectory_controller and follows the robot's joint_states.",
        AT_START,
    ),
    Param(
        "controller",
        "joint_trajectory_controller",
        "Controller mode: the controller's name (<controller>/joint_trajectory, <controller>/follow_joint_trajectory).",
        AT_START,
    ),
    Param(
        "controller_interface",
        "auto",
        "Controller mode: 'topic', 'action' (control_msgs/FollowJointTrajectory; needs control_msgs) or 'auto' "
        "(the action where control_msgs is installed, else the topic).",
        AT_START,
    ),
    Param(
        "robot_source",
        "",
        "Controller mode: the node whose joint_states are the robot's (its driver or joint_state_broadcaster; "
        "fully qualified, or relative to this node's namespace); states of other publishers are ignored. "
        "Empty: any publisher (a warning names them when there are several).",
        AT_START,
    ),
    Param(
        "path_tolerance",
        0.05,
        "Controller mode: largest error of every joint from the timed plan while a motion runs (rad).",
        fp=(1e-6, 10.0),
    ),
    Param(
        "joint_path_tolerances",
        "",
        "Controller mode: per-joint path tolerances overriding path_tolerance ('joint=rad,joint=rad').",
    ),
    Param(
        "goal_tolerance",
        0.002,
        "Controller mode: largest error of every joint from a motion's last point for it to be reached (rad).",
        fp=(1e-6, 10.0),
    ),
    Param(
        "joint_goal_tolerances",
        "",
        "Controller mode: per-joint goal tolerances overriding goal_tolerance ('joint=rad,joint=rad').",
    ),
    Param(
        "goal_time_tolerance",
        1.0,
        "Controller mode: seconds after a motion's end within which the goal tolerance must be reached.",
        fp=(0.0, 3600.0),
    ),
    Param(
        "start_tolerance",
        0.01,
        "Controller mode: largest gap between the measured state and a motion's start before it is sent (rad).",
        fp=(1e-6, 1.0),
    ),
    Param(
        "feedback_timeout",
        0.5,
        "Controller mode: seconds without a joint state from the robot after which the goal aborts (lost feedback).",
        fp=(0.001, 60.0),
    ),
    Param("publish_robot_description", True, "Publish the URDF on robot_description (transient local).", AT_START),
    Param(
        "publish_tf",
        True,
        "Publish the robot's links and the scene's frames on /tf (with every joint state) and /tf_static, "
        "as robot_state_publisher does (the executor's own mode; in controller mode the robot's driver does).",
        AT_START,
    ),
    Param(
        "tf_rate",
        50.0,
        "Most /tf messages per second of joint-state time while streaming (0: one per joint state); "
        "a change of the scene (a reparent) goes out at once.",
        AT_START,
        fp=(0.0, 10000.0),
    ),
)


#: The parameters of controller mode's tolerances and times (:func:`controller_settings`).
CONTROLLER_PARAMETERS = (
    "path_tolerance",
    "joint_path_tolerances",
    "goal_tolerance",
    "joint_goal_tolerances",
    "goal_time_tolerance",
    "start_tolerance",
    "feedback_timeout",
)


def settings(values: Values) -> ExecutionSettings:
    """The settings of the next job, from the node's parameters now."""
    return ExecutionSettings(
        rate=values.rate,
        speed_scale=values.speed_scale,
        check_resolution=values.check_resolution,
        jump_tolerance=values.jump_tolerance,
        world_position_tolerance=values.world_position_tolerance,
        world_angle_tolerance=values.world_angle_tolerance,
        allow_unchecked=values.allow_unchecked,
        stream_priority=values.stream_priority,
        report_period=values.report_period,
    )


def controller_settings(values: Values, joint_names) -> ControllerSettings:
    """Controller mode's tolerances and times, from the node's parameters now; raises ValueError."""
    return settings_of(values.of(CONTROLLER_PARAMETERS), joint_names)


def check_mode(values: Values) -> str:
    """The node's ``mode``, one of :data:`MODES`; raises ValueError."""
    if values.mode not in MODES:
        raise ValueError(f"parameter mode: {values.mode!r} is not {' or '.join(repr(m) for m in MODES)}")
    return values.mode


def controller_interface(values: Values) -> str:
    """The registered controller interface the node's ``controller_interface`` names (``auto``:
    the action where control_msgs is installed, else the topic); raises ValueError listing the
    registered ones (:func:`tmkit_executor.controller.link_names`) for a name it does not know."""
    name = values.controller_interface
    if name == AUTO:
        name = auto_interface()
    return link_kind(name, host="node", what="parameter controller_interface", also=(AUTO,)).name
