"""The executor node's parameters: declared with their descriptions and ranges, read as settings."""

from __future__ import annotations

from rclpy.node import Node

from tmkit_planner.checker import DEFAULT_JUMP_TOLERANCE, DEFAULT_RESOLUTION
from tmkit_ros.nodeutil import declare

from ..controller import ControllerSettings, settings_of
from ..execution import ExecutionSettings
from ..stream import DEFAULT_RATE

__all__ = ["PARAMETERS", "controller_settings", "declare_parameters", "settings"]

_AT_START = "read at start"
_SAFETY = "a safety setting, fixed for the node's life"
#: (name, default, description, read-only reason, float range, integer range)
PARAMETERS = [
    ("scene", "panda_blocks", "Bundled scene name or scene YAML path.", _AT_START, None, None),
    (
        "start",
        "",
        "One-waypoint plan file with the start configuration; empty: the scene's start.",
        _AT_START,
        None,
        None,
    ),
    (
        "rate",
        float(DEFAULT_RATE),
        "Stream rate of joint_states while executing (Hz); used from the next goal on.",
        None,
        (1.0, 10000.0),
        None,
    ),
    (
        "speed_scale",
        1.0,
        "Velocity scale for untimed motions in (0, 1]; a goal's nonzero speed_scale wins.",
        None,
        (0.001, 1.0),
        None,
    ),
    (
        "allow_unchecked",
        False,
        "Stream plans that fail the pre-check (limits, collisions, jumps) with a warning; "
        "online checks still stop the stream.",
        _SAFETY,
        None,
        None,
    ),
    ("auto_execute", False, "Execute every new plan published on tmkit/plan.", None, None, None),
    (
        "idle_rate",
        10.0,
        "Rate of joint_states with the current state while idle (Hz); 0 disables.",
        _AT_START,
        (0.0, 1000.0),
        None,
    ),
    ("marker_rate", 10.0, "Rate of tmkit/scene_markers (Hz); 0 disables.", _AT_START, (0.0, 100.0), None),
    (
        "markers_include_robot",
        False,
        "Also draw the robot's collision geometries in tmkit/scene_markers.",
        None,
        None,
        None,
    ),
    ("frame_id", "world", "Frame of the scene markers and worlds (the scene's root).", _AT_START, None, None),
    (
        "stream_priority",
        0,
        "SCHED_FIFO priority (1-99) of the stream thread; 0 keeps normal scheduling. "
        "Needs CAP_SYS_NICE or an rtprio limit; falls back with a warning.",
        None,
        None,
        (0, 99),
    ),
    (
        "check_resolution",
        DEFAULT_RESOLUTION,
        "Maximum joint step between states checked before streaming (rad).",
        _SAFETY,
        (1e-5, 1.0),
        None,
    ),
    (
        "jump_tolerance",
        DEFAULT_JUMP_TOLERANCE,
        "Largest allowed gap between a motion's first waypoint and the current state (rad).",
        _SAFETY,
        (0.0, 1.0),
        None,
    ),
    (
        "report_period",
        1.0,
        "Seconds of plan time between running CheckReports while streaming; 0 disables.",
        None,
        (0.0, 3600.0),
        None,
    ),
    (
        "mode",
        "stream",
        "'stream': the executor publishes the states itself (no robot); 'controller': it commands a "
        "joint_trajectory_controller and follows the robot's joint_states.",
        _AT_START,
        None,
        None,
    ),
    (
        "controller",
        "joint_trajectory_controller",
        "Controller mode: the controller's name (<controller>/joint_trajectory, <controller>/follow_joint_trajectory).",
        _AT_START,
        None,
        None,
    ),
    (
        "controller_interface",
        "auto",
        "Controller mode: 'topic', 'action' (control_msgs/FollowJointTrajectory; needs control_msgs) or 'auto' "
        "(the action where control_msgs is installed, else the topic).",
        _AT_START,
        None,
        None,
    ),
    (
        "robot_source",
        "",
        "Controller mode: the node whose joint_states are the robot's (its driver or joint_state_broadcaster; "
        "fully qualified, or relative to this node's namespace); states of other publishers are ignored. "
        "Empty: any publisher (a warning names them when there are several).",
        _AT_START,
        None,
        None,
    ),
    (
        "path_tolerance",
        0.05,
        "Controller mode: largest error of every joint from the timed plan while a motion runs (rad).",
        None,
        (1e-6, 10.0),
        None,
    ),
    (
        "joint_path_tolerances",
        "",
        "Controller mode: per-joint path tolerances overriding path_tolerance ('joint=rad,joint=rad').",
        None,
        None,
        None,
    ),
    (
        "goal_tolerance",
        0.002,
        "Controller mode: largest error of every joint from a motion's last point for it to be reached (rad).",
        None,
        (1e-6, 10.0),
        None,
    ),
    (
        "joint_goal_tolerances",
        "",
        "Controller mode: per-joint goal tolerances overriding goal_tolerance ('joint=rad,joint=rad').",
        None,
        None,
        None,
    ),
    (
        "goal_time_tolerance",
        1.0,
        "Controller mode: seconds after a motion's end within which the goal tolerance must be reached.",
        None,
        (0.0, 3600.0),
        None,
    ),
    (
        "start_tolerance",
        0.01,
        "Controller mode: largest gap between the measured state and a motion's start before it is sent (rad).",
        None,
        (1e-6, 1.0),
        None,
    ),
    (
        "feedback_timeout",
        0.5,
        "Controller mode: seconds without a joint state from the robot after which the goal aborts (lost feedback).",
        None,
        (0.001, 60.0),
        None,
    ),
    (
        "publish_robot_description",
        True,
        "Publish the URDF on robot_description (transient local).",
        _AT_START,
        None,
        None,
    ),
]


def declare_parameters(node: Node) -> None:
    """Declare every executor parameter on ``node``."""
    for name, default, description, read_only, fp, ir in PARAMETERS:
        declare(node, name, default, description, read_only=read_only, fp=fp, ir=ir)


def settings(node: Node) -> ExecutionSettings:
    """The settings of the next job, from the node's parameters now."""
    v = lambda name: node.get_parameter(name).value  # noqa: E731
    return ExecutionSettings(
        rate=float(v("rate")),
        speed_scale=float(v("speed_scale")),
        check_resolution=float(v("check_resolution")),
        jump_tolerance=float(v("jump_tolerance")),
        allow_unchecked=bool(v("allow_unchecked")),
        stream_priority=int(v("stream_priority")),
        report_period=float(v("report_period")),
    )


def controller_settings(node: Node) -> ControllerSettings:
    """Controller mode's tolerances and times, from the node's parameters now; raises ValueError."""
    names = (
        "path_tolerance",
        "joint_path_tolerances",
        "goal_tolerance",
        "joint_goal_tolerances",
        "goal_time_tolerance",
        "start_tolerance",
        "feedback_timeout",
    )
    return settings_of({n: node.get_parameter(n).value for n in names}, node.scene.joint_names)
