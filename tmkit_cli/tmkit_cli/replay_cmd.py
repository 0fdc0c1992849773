"""``tmkit replay PLAN --scene SCENE``: stream a plan file onto the executor's topics.

Runs the executor's streaming in this process (an ``ExecutorNode`` without the
action server): the plan is validated first (parse errors, unknown joints or
frames, limits, collisions, jumps), then streamed on ``/joint_states`` with its
reparent and action events, every state checked online.

Exit status: 0 when the whole plan was streamed; 1 when the plan is invalid or
a violation stopped it (the report is printed); 2 when the scene or the start
file cannot be loaded; 3 when another node already publishes ``joint_states``
(an executor, another replay): two sources would interleave, and a monitor would
read them as jumps and collisions.
"""

from __future__ import annotations

import os
import sys
import threading
import time

import click

from tmkit_cli.options import rate_option, scene_option, speed_scale_option, start_option


@click.command("replay")
@click.argument("plan", type=click.Path(dir_okay=False))
@scene_option("Bundled scene name (e.g. panda_blocks) or path of a scene YAML file")
@rate_option("Stream rate of /joint_states (Hz).")
@speed_scale_option(help="Velocity scale of the time parameterization, in (0, 1].")
@start_option()
@click.option(
    "--wait-subscribers",
    type=int,
    default=1,
    show_default=True,
    metavar="N",
    help="Before streaming, wait until N subscribers of /joint_states (and one of each event "
    "topic) are matched, at most --wait-timeout seconds.",
)
@click.option("--wait-timeout", type=float, default=2.0, show_default=True, help="Seconds to wait for subscribers.")
@click.option(
    "--priority",
    type=int,
    default=0,
    show_default=True,
    help="SCHED_FIFO priority of the stream thread (0: normal scheduling).",
)
@click.option(
    "--record",
    "record_dir",
    type=click.Path(file_okay=False),
    default=None,
    metavar="DIR",
    help="Record the execution (/joint_states and /tmkit/*) to this rosbag2 directory (MCAP).",
)
def replay(
    plan: str,
    scene_name: str,
    rate: float,
    speed_scale: float,
    start_path: str | None,
    wait_subscribers: int,
    wait_timeout: float,
    priority: int,
    record_dir: str | None,
) -> None:
    """Stream PLAN (a TMKit plan file) on /joint_states, /tmkit/reparent and /tmkit/action, checked.

    Accepts TMKit's own plan files when the robot's joint names match the scene's.
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from tmkit_planner import files

    try:  # a regular file within its size limit (never a FIFO or a device), UTF-8
        text = files.read_input(plan, "plan file")
    except files.FileRefused as e:
        click.echo(f"error: {e}", err=True)
        raise SystemExit(2) from None

    if start_path is None:  # the plan's start header (a leading one-waypoint motion), as TMKit reads it
        from tmkit_planner.planfile.start import header_file

        start_path = header_file(text)
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    sys.setswitchinterval(0.0005)
    context = rclpy.Context()
    rclpy.init(args=["tmkit_replay", "--ros-args", "--log-level", "warn"], context=context)
    node = _make_node(context, scene_name, start_path, rate, priority)
    recorder = None
    if record_dir:
        recorder = _start_recorder(node, context, record_dir)
        wait_subscribers = max(wait_subscribers, 1)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    code = 1
    try:
        if wait_subscribers > 0:
            _wait_for_subscribers(node, wait_subscribers, wait_timeout)
        guard = _SourceGuard(node, plan)
        guard.settle(wait_timeout)
        guard.refuse_if_others("already has")
        result = _stream(node, guard, text, plan, speed_scale)
        code = _report(node, result, plan, rate, text)
    except KeyboardInterrupt:
        node.shutdown()
        click.echo(f"{plan}: interrupted", err=True)
        code = 130
    finally:
        if recorder is not None:
            summary = recorder.stop()
            click.echo(
                f"recorded {summary.total} messages to {record_dir}: "
                + ", ".join(f"{t} {n}" for t, n in sorted(summary.counts.items()))
            )
        ex.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
        from tmkit_ros.nodeutil import destroy_node

        destroy_node(node)  # with its action clients: it leaves the DDS graph at once
        rclpy.try_shutdown(context=context)
    raise SystemExit(code)


def _make_node(context, scene_name: str, start_path: str | None, rate: float, priority: int):
    """The executor's streaming without its action server; a scene or start that does not load exits 2."""
    import rclpy
    from rclpy.parameter import Parameter

    from tmkit_executor.ros.executor_node import ExecutorNode
    from tmkit_planner.scene import ConfigurationError, SceneError

    try:
        return ExecutorNode(
            "tmkit_replay",
            serve=False,
            context=context,
            parameter_overrides=[
                Parameter("scene", value=scene_name),
                Parameter("start", value=start_path or ""),
                Parameter("rate", value=float(rate)),
                Parameter("idle_rate", value=0.0),
                Parameter("stream_priority", value=int(priority)),
                Parameter("publish_robot_description", value=False),
            ],
        )
    except (SceneError, ConfigurationError, FileNotFoundError) as e:
        click.echo(f"error: {e}", err=True)
        rclpy.try_shutdown(context=context)
        raise SystemExit(2) from None


def _start_recorder(node, context, record_dir: str):
    """A recorder of this replay's topics into ``record_dir``; a bag that cannot be made exits 2."""
    import rclpy

    from tmkit_executor.bag import BagError
    from tmkit_executor.ros.recorder import Recorder

    try:
        recorder = Recorder(record_dir).start()
    except BagError as e:
        click.echo(f"error: {e}", err=True)
        from tmkit_ros.nodeutil import destroy_node

        destroy_node(node)  # with its action clients: it leaves the DDS graph at once
        rclpy.try_shutdown(context=context)
        raise SystemExit(2) from None
    # the recorder subscribes as the topics appear; wait for the ones we publish
    topics = [node.joint_state_pub.topic_name, node.reparent_pub.topic_name, node.action_pub.topic_name]
    if not recorder.wait_for_topics(topics, timeout=10.0):
        click.echo(f"warning: the recorder did not subscribe to all of {topics} in time", err=True)
    return recorder


#: Seconds the replay waits at its end for the subscribers it knows of to be matched and to acknowledge.
ACK_WAIT = 2.0


def _wait_for_known_subscribers(node, pubs, timeout: float) -> None:
    """Wait until every subscriber the graph shows on each of ``pubs``' topics is matched (at most
    ``timeout`` s): one that subscribed late (a recorder that saw the topics only now) still gets
    the events (transient local) before this process, and its writers' history, ends."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and any(
        p.get_subscription_count() < node.count_subscribers(p.topic_name) for p in pubs
    ):
        time.sleep(0.02)


def _wait_for_subscribers(node, n: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    pubs = (node.reparent_pub, node.action_pub)
    while time.monotonic() < deadline and (
        node.joint_state_pub.get_subscription_count() < n or any(p.get_subscription_count() < 1 for p in pubs)
    ):
        time.sleep(0.02)


class _SourceGuard:
    """Refuses to stream next to another publisher of ``joint_states`` (exit 3)."""

    def __init__(self, node, plan: str):
        self.node, self.plan = node, plan

    def others(self) -> list[str]:
        from tmkit_ros.interfaces import JOINT_STATES_TOPIC
        from tmkit_ros.nodeutil import publisher_names

        names = [n for n in publisher_names(self.node, JOINT_STATES_TOPIC) if not n.endswith("/tmkit_replay")]
        return ["a node not yet known by name" if "_UNKNOWN_" in n else n for n in names]

    def settle(self, wait_timeout: float) -> None:
        """Let discovery settle (the graph unchanged for 0.5 s, at most ``wait_timeout``) before looking."""
        settle_until = time.monotonic() + max(wait_timeout, 0.5)
        last, stable_since = None, time.monotonic()
        while time.monotonic() < settle_until:
            snap = (tuple(sorted(self.node.get_node_names_and_namespaces())), tuple(self.others()))
            if snap != last:
                last, stable_since = snap, time.monotonic()
            elif time.monotonic() - stable_since >= 0.5:
                break
            time.sleep(0.05)

    def refuse_if_others(self, when: str) -> None:
        others = self.others()
        if not others:
            return
        if when == "has":  # one discovered late (or started meanwhile): stop at once
            self.node.shutdown()
        click.echo(
            f"{self.plan}: error: {self.node.joint_state_pub.topic_name} {when} another publisher "
            f"({', '.join(others)}); a second source interleaves with it (a monitor reports it as such). "
            "Stop it, or execute through the running executor: tmkit request --execute",
            err=True,
        )
        raise SystemExit(3)


def _stream(node, guard: _SourceGuard, text: str, plan: str, speed_scale: float):
    """Stream the plan with a progress bar on a terminal; returns the job's result."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from tmkit_executor.ros.executor_node import ExecutionRequest

    err = Console(stderr=True)
    job = node.start_job(ExecutionRequest(text=text, filename=plan, speed_scale=speed_scale, source=plan))
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TextColumn("{task.fields[action]}"),
        TimeRemainingColumn(),
        console=err,
        disable=not err.is_terminal,
        transient=False,
    ) as progress:
        task = progress.add_task("replay", total=1.0, action="")
        while not job.done.wait(0.1):
            guard.refuse_if_others("has")
            if job.schedule is not None and job.streaming:
                p = job.progress
                progress.update(task, completed=p.fraction, action=job.schedule.action_of_op(p.op_index))
        progress.update(task, completed=1.0 if job.result and job.result.success else job.progress.fraction)
    assert job.result is not None
    return job.result


def executed_line(text: str, result) -> str:
    """The outcome of a streamed plan with its counts as :meth:`Plan.summary` defines them
    (a start header is not an op of the plan)."""
    from tmkit_planner import planfile

    sr, sch = result.stream, result.schedule
    counts = planfile.parse_string(text).summary()
    return (
        f"executed {counts}; {len(sch)} states in {sch.duration:.3f} s, {sr.events} events, "
        f"{sr.checks} states checked, no violation"
    )


def _report(node, result, plan: str, rate: float, text: str) -> int:
    """Print what was streamed and the outcome; the exit status (0 streamed, 1 refused or stopped)."""
    import rclpy

    pubs = (node.joint_state_pub, node.reparent_pub, node.action_pub, node.check_pub)
    _wait_for_known_subscribers(node, pubs, ACK_WAIT)
    for pub in pubs:
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=ACK_WAIT))
    sr, sch = result.stream, result.schedule
    if sr is not None and sch is not None:
        reparents = sum(1 for e in sch.events[: sr.events] if e.kind.value == "reparent")
        click.echo(
            f"{plan}: {sr.ticks} states streamed at {rate:g} Hz ({sr.ticks / rate:.3f} s of plan time "
            f"in {sr.wall_s:.3f} s), {sr.events} events ({reparents} reparents, {sr.events - reparents} "
            f"action events), {sr.checks} states checked; jitter p50 {sr.jitter_percentile_us(50):.0f} us, "
            f"p99 {sr.jitter_percentile_us(99):.0f} us, {sr.missed_ticks} late ticks"
        )
    if result.success:
        click.echo(f"{plan}: {executed_line(text, result)}")
        return 0
    click.echo(f"{plan}: error: {result.message}", err=True)
    for v in result.report.violations:
        click.echo(f"  {v}", err=True)
    return 1
