"""``tmkit request``: call a running planner node's ``tmkit/plan_task`` service, and with
``--execute`` run the plan on the running executor (``tmkit/execute_plan``).

The planner plans from the current world (where the last execution left the robot
and the blocks), so ``tmkit request --goal G --execute`` repeated with new goals is
a live plan -> execute loop.  Every wait is bounded, a server that leaves the graph
ends the wait within about a second, Ctrl-C exits 130.

Exit status: 0 success; 1 no plan or the execution failed; 2 no server, a server
gone or a deadline passed; 130 interrupted.
"""

from __future__ import annotations

import sys

import click

from .options import speed_scale_option
from .rosclient import ClientError, client_session, wait_for_server, wait_future

#: Seconds added to the planning time limit for the answer to arrive.
ANSWER_MARGIN = 30.0
#: Planning time assumed when a request leaves the limit to the planner (its default is 60 s).
DEFAULT_PLANNING = 120.0
#: Seconds ``--execute`` waits after the execution for the monitor's report that covers its last state.
MONITOR_WAIT = 5.0


class MonitorWatch:
    """The reports of the monitor node (``tmkit_monitor`` of the client's namespace) itself,
    by their publisher (the executor's reports share ``tmkit/check``)."""

    def __init__(self, node):
        from tmkit_msgs.msg import CheckReport
        from tmkit_ros.interfaces import CHECK_TOPIC, EVENT_QOS
        from tmkit_ros.sourced import SourcedReader, expected_node

        self.name = expected_node(node, "tmkit_monitor")
        self.latest = None
        self._reader = SourcedReader(node)
        self._reader.subscribe(CheckReport, CHECK_TOPIC, EVENT_QOS, self._on)
        self._reader.start()

    def _on(self, msg, sender) -> None:
        if sender.node == self.name:
            self.latest = msg

    def wait_covering(self, node, stamp_ns: int, limit: float = MONITOR_WAIT):
        """``(report, covers)``: the monitor's first report stamped at or after ``stamp_ns``, or
        after ``limit`` s its latest one (None when it sent none)."""
        import time

        import rclpy

        from tmkit_ros.interfaces import stamp_to_ns

        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            m = self.latest
            if m is not None and stamp_to_ns(m.header.stamp) >= stamp_ns:
                return m, True
            rclpy.spin_once(node, timeout_sec=0.05)
        return self.latest, False

    def close(self) -> None:
        self._reader.close()


def monitor_line(name: str, m, covers: bool = True) -> str:
    """One line of a monitor's own counts (its running summary, since it started)."""
    if m is None:
        return (
            f"monitor: no report of {name} within {MONITOR_WAIT:g} s (is one running, with a summary_period above 0?)"
        )
    behind = "" if covers else f" (not yet up to the execution's end after {MONITOR_WAIT:g} s: it is behind)"
    md = "n/a" if m.min_distance != m.min_distance else f"{m.min_distance:.4f} m"
    return (
        f"monitor ({name}, since it started): {m.states_received} states received, {m.states_checked} checked, "
        f"{m.states_skipped} skipped in certified spans, {m.states_unchecked} not checked, "
        f"{m.states_lost} lost; {m.uncertified_steps} uncertified steps, {m.violation_count} violations, "
        f"largest lag {m.max_lag * 1e3:.1f} ms, minimum distance {md}{behind}"
    )


def call_plan_task(
    node,
    goal: str = "",
    problem: str = "",
    scene: str = "",
    domain: str = "",
    timeout: float = 0.0,
    seed: int = -1,
    wait: float = 10.0,
    service: str | None = None,
    min_world_version: int = 0,
    start_world=None,
    deterministic: bool = False,
):
    """Call the planner from ``node``; returns the PlanTask response (raises ClientError).

    ``start_world``: a :class:`tmkit_planner.scene.world.WorldState` to plan from (None: the current world).
    Text holding a NUL is refused with ClientError before anything is sent (ROS strings end at NUL)."""
    from tmkit_planner.service.guard import nul_refusal

    refusal = nul_refusal({"goal": goal, "problem": problem, "scene": scene, "domain": domain})
    if refusal:
        raise ClientError(refusal)
    from tmkit_msgs.srv import PlanTask
    from tmkit_ros.interfaces import PLAN_TASK_SERVICE
    from tmkit_ros.worldmsg import world_to_msg

    service = service or PLAN_TASK_SERVICE

    client = node.create_client(PlanTask, service)
    name = node.resolve_service_name(service)
    try:
        wait_for_server(
            node, client.service_is_ready, f"planner serves {name}; start one with: tmkit node planner", wait
        )
        req = PlanTask.Request(
            goal=goal,
            problem=problem,
            scene=scene,
            domain=domain,
            timeout=float(timeout),
            seed=int(seed),
            deterministic=bool(deterministic),
            min_world_version=int(min_world_version),
        )
        if start_world is not None:
            req.start_world = world_to_msg(start_world)
        limit = (timeout if timeout > 0 else DEFAULT_PLANNING) + ANSWER_MARGIN
        return wait_future(node, client.call_async(req), limit, client.service_is_ready, f"the planner ({name})")
    finally:
        node.destroy_client(client)


def execute_plan(
    node,
    plan_msg,
    speed_scale: float = 0.0,
    wait: float = 10.0,
    action: str | None = None,
    timeout: float = 0.0,
    echo=lambda s: click.echo(s, err=True),
):
    """Send a TaskMotionPlan to the executor; print feedback; return (GoalStatus, Result)."""
    from tmkit_msgs.action import ExecutePlan
    from tmkit_ros.actions import ActionClient
    from tmkit_ros.interfaces import EXECUTE_PLAN_ACTION
    from tmkit_ros.planmsg import duration_to_seconds, msg_to_plan

    action = action or EXECUTE_PLAN_ACTION

    client = ActionClient(node, ExecutePlan, action)
    name = node.resolve_topic_name(action)
    duration = sum(
        duration_to_seconds(op.motion.points[-1].time_from_start)
        for op in plan_msg.ops
        if op.type == op.MOTION_PLAN and op.motion.points
    )
    limit = timeout if timeout > 0 else 60.0 + 4.0 * duration  # untimed motions are slower at small speed scales
    last = [None]
    # the counts of Plan.summary (a start header is no op of the plan); feedback's op_index and
    # op_count are positions in the file, where the header is op 0
    header = 1 if msg_to_plan(plan_msg).summary().start_header else 0

    def feedback(msg) -> None:
        f = msg.feedback
        key = (f.op_index, f.action, round(f.progress, 1))
        if key != last[0]:
            last[0] = key
            n = max(f.op_count - header, 0)
            echo(f"  op {min(max(f.op_index + 1 - header, 1), n)}/{n} {f.action or '-'}: {100 * f.progress:.0f}%")

    try:
        wait_for_server(
            node, client.server_is_ready, f"executor serves {name}; start one with: tmkit node executor", wait
        )
        goal = ExecutePlan.Goal(plan=plan_msg, speed_scale=float(speed_scale))
        handle = wait_future(
            node,
            client.send_goal_async(goal, feedback_callback=feedback),
            10.0,
            client.server_is_ready,
            f"the executor ({name})",
        )
        if not handle.accepted:
            raise ClientError(f"the executor ({name}) rejected the goal: a plan is already executing")
        try:
            res = wait_future(node, handle.get_result_async(), limit, client.server_is_ready, f"the executor ({name})")
        except KeyboardInterrupt:
            handle.cancel_goal_async()
            import rclpy

            rclpy.spin_once(node, timeout_sec=0.5)
            raise
        return res.status, res.result
    finally:
        client.destroy()


_STATUS = {4: "succeeded", 5: "canceled", 6: "aborted"}


@click.command()
@click.option("--goal", default="", help="PDDL goal formula.")
@click.option("--problem", "problem_path", type=click.Path(exists=True, dir_okay=False), help="PDDL problem file.")
@click.option(
    "--scene",
    "-s",
    default="",
    metavar="SCENE",
    help="Scene name, path or YAML; default: the planner's scene (its `scene` parameter, panda_blocks unless set).",
)
@click.option("--domain", default="", help="PDDL domain; empty = the planner's default.")
@click.option("--timeout", default=0.0, help="Planning time limit (s); 0 = the planner's default.")
@click.option("--seed", default=-1, help="Motion seed; negative = the planner's default.")
@click.option(
    "--deterministic", is_flag=True, help="Ask for a plan bounded by work, not wall time (the same on any load)."
)
@click.option(
    "--wait", default=10.0, show_default=True, help="Seconds to wait for the planner (and executor) to appear."
)
@click.option(
    "--start-world",
    "start_world_path",
    type=click.Path(exists=True, dir_okay=False),
    help="Plan from this world (JSON, as 'tmkit world --json' prints it) instead of the current one.",
)
@click.option(
    "--execute",
    is_flag=True,
    help="Execute the plan on the running executor (tmkit/execute_plan) and wait for the result.",
)
@speed_scale_option(0.0, help="With --execute: velocity scale in (0, 1]; 0 = the executor's default.", allow_zero=True)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, allow_dash=True),
    help="Write the plan file here (default stdout).",
)
def request(
    goal,
    problem_path,
    scene,
    domain,
    timeout,
    seed,
    deterministic,
    wait,
    start_world_path,
    execute,
    speed_scale,
    output,
):
    """Ask a running planner node for a plan (tmkit/plan_task), from the current world; optionally execute it."""
    from tmkit_planner import files

    problem = ""
    if problem_path:
        try:  # a regular file within its size limit (never a FIFO or a device)
            problem = files.read_input(problem_path, "PDDL problem")
        except files.FileRefused as e:
            click.echo(f"error: {e}", err=True)
            raise SystemExit(2) from None
    start_world = None
    if start_world_path:
        import json

        from tmkit_planner.scene.world import WorldError, WorldState

        try:
            start_world = WorldState.from_dict(json.loads(files.read_input(start_world_path, "start world")))
        except files.FileRefused as e:
            click.echo(f"error: {e}", err=True)
            raise SystemExit(2) from None
        except (ValueError, WorldError, TypeError, AttributeError, RecursionError) as e:
            click.echo(f"{start_world_path}: error: {e}", err=True)
            raise SystemExit(2) from None
    code = 0
    with client_session("tmkit_request") as node:
        res = call_plan_task(
            node,
            goal=goal,
            problem=problem,
            scene=scene,
            domain=domain,
            timeout=timeout,
            seed=seed,
            wait=wait,
            start_world=start_world,
            deterministic=deterministic,
        )
        if not res.success:
            click.echo(f"error: {res.message}", err=True)
            raise SystemExit(1)
        where = f"world version {res.world_version}" if res.world_version else "the scene file's start"
        click.echo(f"{res.message} (planning time {res.planning_time:.2f} s, from {where})", err=True)
        if output and output != "-":
            with open(output, "w", encoding="utf-8") as f:
                f.write(res.plan_file)
            click.echo(f"wrote {output}", err=True)
        elif not execute or output == "-":
            sys.stdout.write(res.plan_file)
        if execute:
            from tmkit_ros.interfaces import stamp_to_ns

            watch = MonitorWatch(node)
            try:
                status, result = execute_plan(node, res.plan, speed_scale=speed_scale, wait=wait)
                word = _STATUS.get(status, f"status {status}")
                click.echo(f"execution {word}: {result.message} (world version {result.world_version})", err=True)
                m, covers = watch.wait_covering(node, stamp_to_ns(result.report.header.stamp))
                click.echo(monitor_line(watch.name, m, covers), err=True)
            finally:
                watch.close()
            code = 0 if result.success else 1
    raise SystemExit(code)
