"""The sim node's parameters: declared with their descriptions and ranges (all read at start)."""

from __future__ import annotations

from tmkit_ros.params import AT_START, SCENE, Param

from ..sim import GRIP_SQUEEZE, Gains, SimOptions

__all__ = ["DEFAULT_CONTROLLER", "PARAMETERS"]

DEFAULT_CONTROLLER = "joint_trajectory_controller"

#: The simulated robot's parameters (all read at start).
PARAMETERS: tuple[Param, ...] = (
    SCENE,
    Param("start", "", "One-waypoint plan file with the start configuration; empty: the scene's start.", AT_START),
    Param(
        "controller",
        DEFAULT_CONTROLLER,
        "Name of the simulated joint_trajectory_controller: it listens on <controller>/joint_trajectory.",
        AT_START,
    ),
    Param("rate", 250.0, "Controller rate: joint_states are published at this rate (Hz).", AT_START, fp=(1.0, 1000.0)),
    Param(
        "physics_rate",
        1000.0,
        "Physics steps per second (Hz, >= 1000; a multiple of rate).",
        AT_START,
        fp=(1000.0, 20000.0),
    ),
    Param(
        "stiffness_per_effort",
        Gains.stiffness_per_effort,
        "Servo stiffness per N m of the URDF's effort limit (kp = this * effort; 1/rad).",
        AT_START,
        fp=(0.1, 10000.0),
    ),
    Param(
        "damping_ratio", Gains.damping_ratio, "Servo damping ratio (1: critically damped).", AT_START, fp=(0.0, 10.0)
    ),
    Param("armature", SimOptions.armature, "Rotor inertia added to every joint (kg m^2).", AT_START, fp=(0.0, 10.0)),
    Param(
        "friction",
        SimOptions.friction[0],
        "Sliding friction coefficient of the scene's objects.",
        AT_START,
        fp=(0.0, 10.0),
    ),
    Param(
        "object_density",
        SimOptions.object_density,
        "Density of the free bodies (kg/m^3).",
        AT_START,
        fp=(1.0, 100000.0),
    ),
    Param(
        "grasp",
        "kinematic",
        "How objects are held: 'kinematic' holds an object by the gripper from its reparent to the robot "
        "and releases it on the reparent to a surface; 'friction' holds it by the fingers' contact and "
        "friction only (their servo presses grip_squeeze past a closing command).",
        AT_START,
    ),
    Param("world_rate", 10.0, "Rate of sim/world (Hz); 0 disables.", AT_START, fp=(0.0, 100.0)),
    Param(
        "publish_tf",
        True,
        "Publish the robot's links and the scene's bodies on /tf and /tf_static like robot_state_publisher "
        "(the links from the simulated joints, each body in world where the physics has it).",
        AT_START,
    ),
    Param("tf_rate", 50.0, "Most /tf messages per second of simulated time.", AT_START, fp=(0.0, 1000.0)),
    Param(
        "real_time_factor",
        1.0,
        "Most simulated seconds per wall second (1: real time; less: slow motion, as a loaded machine "
        "would make it). Nodes with use_sim_time:=true follow it.",
        AT_START,
        fp=(0.01, 1.0),
    ),
    Param(
        "publish_clock",
        True,
        "Publish the simulated time on /clock after every tick (the nodes given use_sim_time:=true "
        "follow the sim's clock, so a sim slower than real time is not a fault to them).",
        AT_START,
    ),
    Param(
        "path_tolerance",
        0.0,
        "FollowJointTrajectory: the controller's default path position tolerance of every joint "
        "(rad or m; 0: not checked), for goals that give none.",
        AT_START,
        fp=(0.0, 10.0),
    ),
    Param(
        "joint_path_tolerances",
        "",
        "FollowJointTrajectory: per-joint default path position tolerances over path_tolerance "
        "(joint=value,...; 0: not checked).",
        AT_START,
    ),
    Param(
        "goal_tolerance",
        0.0,
        "FollowJointTrajectory: the controller's default goal position tolerance of every joint "
        "(rad or m; 0: not checked), for goals that give none.",
        AT_START,
        fp=(0.0, 10.0),
    ),
    Param(
        "stopped_velocity_tolerance",
        0.01,
        "FollowJointTrajectory: the default goal velocity tolerance (rad/s or m/s; 0: not checked).",
        AT_START,
        fp=(0.0, 10.0),
    ),
    Param(
        "goal_time",
        0.0,
        "FollowJointTrajectory: the default goal time tolerance (s; 0: no limit), for goals that give none.",
        AT_START,
        fp=(0.0, 1000.0),
    ),
    Param(
        "action_monitor_rate",
        20.0,
        "Rate (Hz) of the actions' feedback.",
        AT_START,
        fp=(1.0, 1000.0),
    ),
    Param(
        "grip_squeeze",
        GRIP_SQUEEZE,
        "grasp:=friction: how far (m) the finger servo aims past a closing command.",
        AT_START,
        fp=(0.0, 0.02),
    ),
)
