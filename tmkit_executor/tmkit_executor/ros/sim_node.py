"""The sim node: a MuJoCo robot behind a ros2_control joint trajectory controller's interface.

``tmkit node sim --ros-args -p scene:=panda_blocks`` runs :class:`tmkit_executor.sim.SimRobot`
in real time (see ``tmkit_executor/docs/sim.md``):

* subscribes ``<controller>/joint_trajectory`` (``trajectory_msgs/JointTrajectory``;
  ``controller`` is a parameter, default ``joint_trajectory_controller``), the
  topic interface of ros2_control's ``joint_trajectory_controller``: a new trajectory
  replaces the running one, ``header.stamp`` zero means "start now", joints it does not
  name hold, an empty trajectory stops the arm where it is;
* serves ``<controller>/follow_joint_trajectory``
  (``control_msgs/action/FollowJointTrajectory``) as that controller does
  (:mod:`tmkit_executor.sim.goals`): path and goal tolerances over the controller's defaults
  (parameters ``path_tolerance``, ``goal_tolerance``, ``stopped_velocity_tolerance``,
  ``goal_time``), result codes, feedback (desired, actual, error) at ``action_monitor_rate``,
  cancel (the arm holds where it is) and preemption (a new goal or a trajectory on the topic
  replaces the running goal, which aborts with ``INVALID_GOAL``, "preempted");
* where the scene's gripper has a controller of its own (``robot.gripper_controller``), serves
  its ``control_msgs/action/GripperCommand`` action (position, max_effort -> position, effort,
  stalled, reached_goal) and refuses trajectories that name the gripper's joints;
* publishes ``joint_states`` (``sensor_msgs/JointState``: position, velocity, effort
  of every joint) at ``rate`` Hz, each stamped with the node clock at the simulated
  instant it describes;
* follows ``tmkit/reparent`` (``tmkit_msgs/Reparent``): an object reparented to a
  robot frame is welded to it (kinematic grasp), reparented anywhere else released;
* publishes ``sim/world`` (``tmkit_msgs/WorldState``, transient local) at
  ``world_rate`` Hz: the measured robot and every scene frame's pose in ``world``
  as the physics has it;
* takes faults for tests on ``sim/fault`` (``std_msgs/String``): ``lock JOINT``
  (the joint is blocked where it is), ``unlock [JOINT]``, ``mute`` (stop publishing
  ``joint_states``: a robot whose feedback is lost), ``unmute``.

Physics steps at ``physics_rate`` Hz (>= 1000), ``physics_rate / rate`` steps per
published state, against the monotonic clock; it never runs ahead of real time (or of
``real_time_factor``) and, without ``/clock``, catches up when it falls behind.  The
real-time factor is logged every 10 s.

The sim is the clock (``publish_clock``, on by default): after every tick it publishes
the simulated time on ``/clock`` (``rosgraph_msgs/Clock``), the stamp its states carry,
starting at the wall clock's time.  Nodes started with ``use_sim_time:=true`` (the
executor in controller mode, the monitor, the recorder) then keep the sim's time: a sim
that runs slower than real time on a loaded machine is slower for them too, not late.
"""

from __future__ import annotations

import math
import queue
import sys
import threading
import time

import rclpy
from control_msgs.action import FollowJointTrajectory, GripperCommand
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from tmkit_msgs.msg import Reparent
from tmkit_planner.scene import ConfigurationError, SceneError, load_scene
from tmkit_planner.scene.state import SceneState
from tmkit_planner.scene.world import WorldState
from tmkit_ros.interfaces import (
    EVENT_QOS,
    JOINT_STATE_QOS,
    JOINT_STATES_TOPIC,
    REPARENT_TOPIC,
    WORLD_QOS,
    ns_to_stamp,
)
from tmkit_ros.nodeutil import init_rclpy, node_main, spin_until_shutdown, start_parameter
from tmkit_ros.params import declare
from tmkit_ros.planmsg import duration_to_seconds, f64_array, trajectory_arrays
from tmkit_ros.tf import TfPublisher
from tmkit_ros.worldmsg import WorldStateMsg, world_to_msg

from ..sim import (
    GRASPS,
    ControllerTolerances,
    Gains,
    GoalError,
    GoalOutcome,
    SimModelError,
    SimOptions,
    SimRobot,
    Trajectory,
    TrajectoryError,
    build_model,
)
from ..sim.goalbook import Goal, GoalBook
from ..sim.goals import INVALID_GOAL, INVALID_JOINTS, joint_values
from .sim_params import DEFAULT_CONTROLLER, PARAMETERS

__all__ = ["DEFAULT_CONTROLLER", "SIM_FAULT_TOPIC", "SIM_WORLD_TOPIC", "SimNode", "main", "trajectory_from_msg"]

SIM_FAULT_TOPIC = "sim/fault"
SIM_WORLD_TOPIC = "sim/world"
#: QoS of a controller's command topic (reliable, as ros2_control subscribes it)
TRAJECTORY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: /clock, the simulated time: reliable, so that best-effort readers (rclpy's and rclcpp's time
#: sources) and reliable ones (recorders, tools) both match
CLOCK_TOPIC = "/clock"
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)


def trajectory_from_msg(msg: JointTrajectory, sim_time_of_ns) -> Trajectory:
    """The :class:`Trajectory` of a message (:func:`tmkit_ros.planmsg.trajectory_arrays`; a velocity or
    acceleration given at some points only is not used, accelerations only with velocities);
    ``sim_time_of_ns(stamp_ns)`` maps a stamp to simulated time.  Raises :class:`TrajectoryError`."""
    try:
        a = trajectory_arrays(msg, drop_partial=True)
    except ValueError as e:
        raise TrajectoryError(str(e)) from None
    acc = a.accelerations if a.velocities is not None else None
    start = None if a.stamp_ns == 0 else sim_time_of_ns(a.stamp_ns)
    return Trajectory(a.joint_names, a.times, a.positions, a.velocities, acc, start)


def _tolerances(entries) -> list[tuple[str, float, float, float]]:
    return [(t.name, float(t.position), float(t.velocity), float(t.acceleration)) for t in entries]


class SimNode(Node):
    """The simulated robot on ROS (see the module docstring)."""

    def __init__(self, node_name: str = "tmkit_sim", **kwargs):
        super().__init__(node_name, **kwargs)
        p = declare(self, PARAMETERS)
        scene_name = p.scene
        start = p.start
        self.controller = p.controller
        self.rate = p.rate
        physics_rate = p.physics_rate
        stiffness = p.stiffness_per_effort
        damping = p.damping_ratio
        armature = p.armature
        friction = p.friction
        density = p.object_density
        grasp = p.grasp
        self.world_rate = p.world_rate
        self.max_rtf = p.real_time_factor
        squeeze = p.grip_squeeze
        self.monitor_period = 1.0 / p.action_monitor_rate
        if grasp not in GRASPS:
            raise ConfigurationError(f"parameter grasp: {grasp!r} is not one of {', '.join(GRASPS)}")
        steps = physics_rate / self.rate
        if abs(steps - round(steps)) > 1e-9:
            raise ConfigurationError(
                f"parameter physics_rate: {physics_rate:g} Hz is not a multiple of rate {self.rate:g} Hz"
            )
        self.steps_per_tick = int(round(steps))
        self.scene = load_scene(scene_name)
        start_q = start_parameter(self.scene, start)
        opts = SimOptions(
            timestep=1.0 / physics_rate,
            gains=Gains(stiffness_per_effort=stiffness, damping_ratio=damping),
            armature=armature,
            friction=(friction, SimOptions.friction[1], SimOptions.friction[2]),
            object_density=density,
        )
        try:
            self.sim = SimRobot(build_model(self.scene, opts), start_q, grasp=grasp, squeeze=squeeze)
        except ValueError as e:  # a robot.gripper_controller without a finger joint for it
            raise ConfigurationError(str(e)) from None
        arm = [
            n
            for i, n in enumerate(self.scene.joint_names)
            if self.sim.gripper is None or i not in self.sim.gripper.indices
        ]
        path = dict.fromkeys(arm, p.path_tolerance)
        try:
            path.update(joint_values(p.joint_path_tolerances, arm, "joint_path_tolerances"))
        except ValueError as e:
            raise ConfigurationError(str(e)) from None
        self.tolerances = ControllerTolerances(
            path_position=path,
            goal_position=dict.fromkeys(arm, p.goal_tolerance),
            stopped_velocity=p.stopped_velocity_tolerance,
            goal_time=p.goal_time,
        )
        self.goals = GoalBook(self.sim, self.tolerances, self.stamp_ns_of)  # the running goals (physics thread)
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()  # callbacks -> physics thread
        self._muted = False
        self._base_ns = time.time_ns()  # the stamp of simulated time 0: the wall clock at the start
        self._world_version = 0
        self.stats = {"ticks": 0, "late_ticks": 0, "wall_s": 0.0}

        self.state_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, JOINT_STATE_QOS)
        # the sim is the clock: /clock is its simulated time (stamps as its states have them)
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if p.publish_clock else None
        self._clock_msg = Clock()
        self.tf = TfPublisher(self, self.scene, "world", p.tf_rate) if p.publish_tf else None
        if p.publish_clock and self.get_parameter("use_sim_time").value:
            self.get_logger().warning(
                "use_sim_time is set on the sim, which publishes /clock itself: its stamps start at the wall "
                "clock's time and follow the simulated time from there"
            )
        self.world_pub = self.create_publisher(WorldStateMsg, SIM_WORLD_TOPIC, WORLD_QOS)
        group = ReentrantCallbackGroup()
        self.trajectory_topic = f"{self.controller}/joint_trajectory"
        self.create_subscription(
            JointTrajectory, self.trajectory_topic, self._on_trajectory, TRAJECTORY_QOS, callback_group=group
        )
        self.create_subscription(Reparent, REPARENT_TOPIC, self._on_reparent, EVENT_QOS, callback_group=group)
        self.create_subscription(String, SIM_FAULT_TOPIC, self._on_fault, 10, callback_group=group)
        self.action_name = f"{self.controller}/follow_joint_trajectory"
        self._fjt_server = ActionServer(
            self,
            FollowJointTrajectory,
            self.action_name,
            execute_callback=self._execute_trajectory,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=lambda handle: CancelResponse.ACCEPT,
            callback_group=group,
        )
        self._grip_server = None
        if self.sim.gripper is not None:
            self._grip_server = ActionServer(
                self,
                GripperCommand,
                self.sim.gripper.action,
                execute_callback=self._execute_grip,
                goal_callback=lambda goal: GoalResponse.ACCEPT,
                cancel_callback=lambda handle: CancelResponse.ACCEPT,
                callback_group=group,
            )
        self._stop = threading.Event()
        self._msg = JointState()
        self._msg.name = list(self.scene.joint_names)
        self._thread = threading.Thread(target=self._loop, name="tmkit-sim", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"sim ready: scene {self.scene.name}, {len(self.sim.sm.objects)} free bodies, physics "
            f"{physics_rate:g} Hz, joint_states at {self.rate:g} Hz, listening on "
            f"{self.resolve_topic_name(self.trajectory_topic)}, serving {self.resolve_topic_name(self.action_name)}"
            + (
                f" and the gripper's {self.resolve_topic_name(self.sim.gripper.action)}"
                if self.sim.gripper is not None
                else ""
            )
        )

    # ------------------------------------------------------------------ clocks

    def sim_time_of_ns(self, stamp_ns: int) -> float:
        return (stamp_ns - self._base_ns) * 1e-9

    def stamp_ns_of(self, t: float) -> int:
        return self._base_ns + int(round(t * 1e9))

    # ------------------------------------------------------------------ callbacks (queued)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            traj = trajectory_from_msg(msg, self.sim_time_of_ns)
        except TrajectoryError as e:
            self.get_logger().error(f"refused a trajectory on {self.trajectory_topic}: {e}")
            return
        self._inbox.put(("trajectory", traj))

    def _execute_trajectory(self, handle) -> FollowJointTrajectory.Result:
        goal: FollowJointTrajectory.Goal = handle.request
        g = Goal("trajectory", goal)
        try:
            if goal.multi_dof_trajectory.joint_names or goal.component_path_tolerance or goal.component_goal_tolerance:
                raise GoalError(INVALID_JOINTS, "this controller has no multi-dof joints")
            g.request = (
                trajectory_from_msg(goal.trajectory, self.sim_time_of_ns),
                _tolerances(goal.path_tolerance),
                _tolerances(goal.goal_tolerance),
                duration_to_seconds(goal.goal_time_tolerance),
            )
        except TrajectoryError as e:
            g.finish(GoalOutcome("aborted", INVALID_GOAL, str(e)))
        except GoalError as e:
            g.finish(GoalOutcome("aborted", e.code, str(e)))
        if g.outcome is None:
            self._inbox.put(("goal", g))
        fb = FollowJointTrajectory.Feedback()
        while not g.done.wait(self.monitor_period):
            if handle.is_cancel_requested and not g.cancel_sent:
                g.cancel_sent = True
                self._inbox.put(("cancel", g))
            if g.feedback is not None and handle.is_active:
                stamp_ns, names, qd, vd, q, v = g.feedback
                fb.header.stamp = ns_to_stamp(stamp_ns)
                fb.joint_names = list(names)
                fb.desired.positions, fb.desired.velocities = qd.tolist(), vd.tolist()
                fb.actual.positions, fb.actual.velocities = q.tolist(), v.tolist()
                fb.error.positions, fb.error.velocities = (qd - q).tolist(), (vd - v).tolist()
                handle.publish_feedback(fb)
        out = g.outcome
        res = FollowJointTrajectory.Result(error_code=out.code, error_string=out.message)
        self._end(handle, out, f"{self.action_name} goal")
        return res

    def _execute_grip(self, handle) -> GripperCommand.Result:
        cmd = handle.request.command
        g = Goal("grip", (float(cmd.position), float(cmd.max_effort)))
        if not math.isfinite(g.request[0]):
            g.finish(GoalOutcome("aborted", INVALID_GOAL, f"position {g.request[0]} is not a number"))
        else:
            self._inbox.put(("goal", g))
        fb = GripperCommand.Feedback()
        while not g.done.wait(self.monitor_period):
            if handle.is_cancel_requested and not g.cancel_sent:
                g.cancel_sent = True
                self._inbox.put(("cancel", g))
            st = g.status
            if st is not None and handle.is_active:
                fb.position, fb.effort, fb.stalled, fb.reached_goal = (
                    st.position,
                    st.effort,
                    st.stalled,
                    st.reached_goal,
                )
                handle.publish_feedback(fb)
        res = GripperCommand.Result()
        st = g.status
        if st is not None:
            res.position, res.effort, res.stalled, res.reached_goal = (
                st.position,
                st.effort,
                st.stalled,
                st.reached_goal,
            )
        self._end(handle, g.outcome, f"{self.sim.gripper.action} goal")
        return res

    def _end(self, handle, out: GoalOutcome, what: str) -> None:
        if out.status == "succeeded":
            handle.succeed()
        elif out.status == "canceled" and handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.abort()
            self.get_logger().warning(f"{what} aborted: {out.message}")

    def _on_reparent(self, msg: Reparent) -> None:
        self._inbox.put(("reparent", (msg.frame, msg.new_parent)))

    def _on_fault(self, msg: String) -> None:
        self._inbox.put(("fault", msg.data.strip()))

    def _handle(self, kind: str, value) -> None:
        log = self.get_logger()
        if kind == "trajectory":
            try:
                self.sim.command(value)
            except TrajectoryError as e:
                log.error(f"refused a trajectory on {self.trajectory_topic}: {e}")
                return
            self.goals.preempted_by_topic(self.trajectory_topic)  # the topic's trajectory replaces the goal's
        elif kind == "goal":
            self.goals.start(value)
        elif kind == "cancel":
            self.goals.cancel(value)
        elif kind == "reparent":
            frame, parent = value
            try:
                done = self.sim.reparent(frame, parent)
            except KeyError as e:
                log.error(f"reparent {frame} -> {parent}: {e}")
                return
            if done != "ignored":
                log.info(f"{frame} {done} ({parent})")
        elif kind == "fault":
            words = value.split()
            try:
                if words[:1] == ["lock"] and len(words) == 2:
                    self.sim.lock(words[1])
                elif words[:1] == ["unlock"] and len(words) <= 2:
                    self.sim.unlock(words[1] if len(words) == 2 else None)
                elif words == ["mute"]:
                    self._muted = True
                elif words == ["unmute"]:
                    self._muted = False
                else:
                    log.error(f"{SIM_FAULT_TOPIC}: unknown fault {value!r} (lock JOINT, unlock [JOINT], mute, unmute)")
                    return
            except KeyError as e:
                log.error(f"{SIM_FAULT_TOPIC}: {e}")
                return
            log.warning(f"fault injected: {value}")

    # ------------------------------------------------------------------ physics thread

    def _loop(self) -> None:
        period_ns = 1e9 / self.rate / self.max_rtf  # wall time per tick
        self._base_ns = time.time_ns() - int(round(self.sim.time * 1e9))
        t0 = time.monotonic_ns()
        wall0 = time.perf_counter()
        sim0 = self.sim.time
        k = 0
        world_every = max(1, int(round(self.rate / self.world_rate))) if self.world_rate > 0 else 0
        log_every = int(round(10.0 * self.rate))
        while not self._stop.is_set():
            while True:
                try:
                    kind, value = self._inbox.get_nowait()
                except queue.Empty:
                    break
                self._handle(kind, value)
            self.sim.step(self.steps_per_tick)
            if self.clock_pub is not None:  # the time of the state about to be published, before it
                self._clock_msg.clock = ns_to_stamp(self.stamp_ns_of(self.sim.time))
                self.clock_pub.publish(self._clock_msg)
            self.goals.update()
            k += 1
            if not self._muted:
                self._publish_state()
            if world_every and k % world_every == 0:
                self._publish_world()
            deadline = t0 + int(round(k * period_ns))
            now = time.monotonic_ns()
            if now < deadline:
                time.sleep((deadline - now) * 1e-9)
            elif now - deadline > period_ns:
                self.stats["late_ticks"] += 1
                if self.clock_pub is not None:
                    # the sim is the clock: behind, it goes on from here (slower), never in a
                    # burst of ticks to catch up (readers keep only the newest /clock: a burst
                    # would move their time past states they have not taken yet)
                    t0 += now - deadline
            self.stats["ticks"] = k
            wall = time.perf_counter() - wall0
            self.stats["wall_s"] = wall
            if log_every and k % log_every == 0:
                rtf = (self.sim.time - sim0) / wall if wall > 0 else math.nan
                self.get_logger().info(f"real-time factor {rtf:.3f}, {self.stats['late_ticks']} late ticks")

    def real_time_factor(self) -> float:
        wall = self.stats["wall_s"]
        return self.sim.time / wall if wall > 0 else math.nan

    def _publish_state(self) -> None:
        m = self._msg
        m.header.stamp = ns_to_stamp(self.stamp_ns_of(self.sim.time))
        m.position = f64_array(self.sim.positions())
        m.velocity = f64_array(self.sim.velocities())
        m.effort = f64_array(self.sim.efforts())
        try:
            self.state_pub.publish(m)
            if self.tf is not None:
                self.tf.publish(self.sim.positions(), self.stamp_ns_of(self.sim.time))
        except Exception:  # the context went down during shutdown
            if self.context.ok():
                raise

    def world_state(self) -> WorldState:
        """The measured robot and every scene frame with geometry, in ``world``, as simulated now."""
        frames, poses = [], []
        for name, pose in self.sim.sm.start_poses.items():
            frames.append(name)
            poses.append(self.sim.object_pose(name) if name in self.sim.sm.objects else pose)
        self._world_version += 1
        return WorldState(
            version=self._world_version,
            scene=self.scene.name,
            joint_names=tuple(self.scene.joint_names),
            positions=tuple(float(x) for x in self.sim.positions()),
            frames=tuple(frames),
            parents=tuple("world" for _ in frames),
            poses=tuple(poses),
            held=tuple((o, f) for o, f in self.sim.held.items()),
            stamp_ns=self.stamp_ns_of(self.sim.time),
        )

    def _publish_world(self) -> None:
        w = self.world_state()
        if self.tf is not None:  # the bodies on /tf where the physics has them (in world)
            self.tf.set_state(SceneState(names=w.frames, parents=w.parents, poses=w.poses))
        if self.context.ok():
            self.world_pub.publish(world_to_msg(w))

    def shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.goals.end_all("the sim is shutting down")  # running goals end with the sim
        wall = self.stats["wall_s"]
        if wall > 0:
            self.get_logger().info(
                f"sim stopped: {self.sim.time:.2f} s simulated in {wall:.2f} s "
                f"(real-time factor {self.real_time_factor():.3f}), {self.stats['late_ticks']} late ticks"
            )


def main(args: list[str] | None = None) -> int:
    """Run the sim node until shutdown; returns the exit code."""
    return node_main("tmkit_sim", lambda: _main(args))


def _main(args: list[str] | None) -> int:
    init_rclpy(args)
    try:
        node = SimNode()
    except (SceneError, ConfigurationError, SimModelError, FileNotFoundError) as e:
        print(f"tmkit sim: error: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    # threads: the topic and fault callbacks, and the execute callbacks of running (and preempted) goals
    spin_until_shutdown(node, MultiThreadedExecutor(num_threads=6), stop=node.shutdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
