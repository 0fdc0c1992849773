"""``tmkit demo``: the main job, end to end over DDS.

Starts the planner, executor, monitor and recorder nodes as separate processes
(loopback only, a DDS domain of its own unless ROS_DOMAIN_ID is set), calls the
plan service from a client node, executes the plan through the executor's action
(watching the monitor's reports), records everything to a rosbag2 bag, draws the
plan (storyboard PNG, animated GIF), shuts every node down, and prints a summary.
A failure anywhere exits non-zero with the reason.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import click

from tmkit_cli.options import retired_option, scene_option

SUSSMAN = "(and (on block_a block_b) (on block_b block_c))"
NODES = ("planner", "executor", "monitor", "recorder")
#: Seconds the monitor may take, after the execution ended, to have checked its last state.
MONITOR_CATCH_UP_S = 60.0
#: Seconds the monitor may take to stop and send its final report (its drain budget, DRAIN_S,
#: and the hard exit of every node, nodeutil.EXIT_DEADLINE, are within it).
MONITOR_STOP_S = 10.0
#: The monitor's node, whose own reports are the demo's monitor numbers (never the executor's).
MONITOR_NODE = "/tmkit_monitor"
#: the executor's joint states as the recorder names them in the bag (the demo runs in the root namespace)
_BAG_JOINT_STATES = "/joint_states"


class DemoError(RuntimeError):
    pass


@dataclass
class _Proc:
    name: str
    popen: subprocess.Popen
    log: Path


@dataclass
class _Watch:
    """What the client sees on /tmkit/check from the monitor node itself (its publisher's node,
    :data:`MONITOR_NODE`; the executor's reports on the same topic are not the monitor's)."""

    monitor_states: int = 0
    monitor_stamp_ns: int = 0  # the stamp of the last state the monitor had checked, by its reports
    monitor_violations: int = 0
    monitor_min_distance: float = float("nan")
    violation_reports: list[str] = field(default_factory=list)
    counts: dict | None = None  # the counts of the monitor's latest report
    final: dict | None = None  # the counts of its last report, sent as it stopped


def report_counts(msg) -> dict:
    """The monitor's counts in a ``tmkit_msgs/CheckReport`` (the keys of ``MonitorStats.as_dict``)."""
    md = float(msg.min_distance)
    return {
        "received": int(msg.states_received),
        "checked": int(msg.states_checked),
        "skipped": int(msg.states_skipped),
        "unchecked": int(msg.states_unchecked),
        "left": int(msg.states_left),
        "lost": int(msg.states_lost),
        "uncertified_steps": int(msg.uncertified_steps),
        "violations": int(msg.violation_count),
        "max_lag_s": float(msg.max_lag),
        "min_distance": md if md == md else None,
        "final": bool(msg.final),
    }


def log_counts(log: Path) -> dict | None:
    """The counts the monitor logged as it stopped (``monitor counts: {JSON}``), None if absent."""
    import json

    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        if line.startswith("monitor counts: "):
            try:
                return json.loads(line.removeprefix("monitor counts: "))
            except ValueError:
                return None
    return None


def _start_nodes(scene: str, rate: float, out: Path, bag: Path, env: dict[str, str]) -> list[_Proc]:
    tmkit = [sys.executable, "-m", "tmkit_cli"]
    args = {
        "planner": ["-p", f"scene:={scene}", "-p", f"output_dir:={out}"],
        "executor": ["-p", f"scene:={scene}", "-p", f"rate:={float(rate)}"],
        "monitor": ["-p", f"scene:={scene}"],
        "recorder": ["-p", f"output:={bag}"],
    }
    procs = []
    for name in NODES:
        log = out / f"{name}.log"
        with open(log, "w") as f:  # the node writes to its own copy of the descriptor
            p = subprocess.Popen(
                [*tmkit, "node", name, "--ros-args", *args[name]], env=env, stdout=f, stderr=subprocess.STDOUT
            )
        procs.append(_Proc(name, p, log))
    return procs


def _stop_nodes(procs: list[_Proc], timeout: float = 15.0) -> dict[str, int]:
    for p in procs:
        if p.popen.poll() is None:
            p.popen.send_signal(signal.SIGINT)
    codes = {}
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            codes[p.name] = p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            codes[p.name] = p.popen.wait()
    return codes


def _tail(path: Path, n: int = 8) -> str:
    try:
        return "".join(path.read_text(errors="replace").splitlines(True)[-n:])
    except OSError:
        return ""


def _demo_env() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # 1..100: Linux's ephemeral ports leave domains 0-101 (and 215-232) free of clashes
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env["PYTHONUNBUFFERED"] = "1"
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    return env


class _Client:
    """The demo's own ROS node: the planner's service, the executor's action, the monitor's reports."""

    def __init__(self, procs: list[_Proc], domain_id: int, echo):
        import rclpy

        from tmkit_msgs.action import ExecutePlan
        from tmkit_msgs.msg import ActionEvent, CheckReport
        from tmkit_msgs.srv import PlanTask
        from tmkit_ros.actions import ActionClient
        from tmkit_ros.interfaces import (
            ACTION_TOPIC,
            CHECK_TOPIC,
            EVENT_QOS,
            EXECUTE_PLAN_ACTION,
            PLAN_TASK_SERVICE,
        )
        from tmkit_ros.sourced import SourcedReader

        self.procs, self.echo, self.watch = procs, echo, _Watch()
        self.progress = 0.0
        self.actions_started: list[str] = []
        rclpy.init(domain_id=domain_id)
        self.node = rclpy.create_node("tmkit_demo_client")
        # the monitor's reports are those its node publishes (the executor's share the topic)
        self._reader = SourcedReader(self.node)
        self._reader.subscribe(CheckReport, CHECK_TOPIC, EVENT_QOS, self._on_sourced_check)
        self._reader.start()
        self.node.create_subscription(ActionEvent, ACTION_TOPIC, self._on_action, EVENT_QOS)
        self.plan_client = self.node.create_client(PlanTask, PLAN_TASK_SERVICE)
        self.exec_client = ActionClient(self.node, ExecutePlan, EXECUTE_PLAN_ACTION)

    def _on_sourced_check(self, msg, sender) -> None:
        if sender.node == MONITOR_NODE:
            self._on_check(msg)

    def _on_check(self, msg) -> None:
        """A report of the monitor's own."""
        from tmkit_ros.interfaces import stamp_to_ns

        watch = self.watch
        watch.monitor_states = max(watch.monitor_states, int(msg.states_checked))
        watch.monitor_stamp_ns = max(watch.monitor_stamp_ns, stamp_to_ns(msg.header.stamp))
        if not msg.ok:
            watch.monitor_violations = max(watch.monitor_violations, int(msg.violation_count), 1)
            watch.violation_reports = list(msg.violations)
        if msg.min_distance == msg.min_distance:  # not NaN
            watch.monitor_min_distance = float(msg.min_distance)
        watch.counts = report_counts(msg)
        if msg.final:
            watch.final = watch.counts

    def stop_monitor(self) -> dict:
        """Stop the monitor node first and take the counts of its last report (it works through
        its backlog, then reports and logs the same numbers); the counts it logged when no
        report arrived.  Raises DemoError when neither did."""
        mon = next(p for p in self.procs if p.name == "monitor")
        if mon.popen.poll() is None:
            mon.popen.send_signal(signal.SIGINT)
        import rclpy

        deadline = time.monotonic() + MONITOR_STOP_S
        exited = None
        while self.watch.final is None and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.05)
            if mon.popen.poll() is not None:
                exited = exited or time.monotonic()
                if time.monotonic() - exited > 1.0:  # what it sent before it exited has arrived by now
                    break
        try:
            mon.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            mon.popen.kill()
            mon.popen.wait()
        logged = log_counts(mon.log)
        final = self.watch.final or logged
        if final is None:
            raise DemoError(f"the monitor stopped without its final counts; the end of {mon.log}:\n{_tail(mon.log)}")
        if logged is not None and self.watch.final is not None:
            same = {k: logged.get(k) for k in final if k != "min_distance"}
            if same != {k: v for k, v in final.items() if k != "min_distance"}:
                raise DemoError(f"the monitor's final report {final} is not what it logged {logged}")
        self.watch.final = final
        return final

    def _on_action(self, msg) -> None:
        """One progress line per action, as the executor starts it (every action of the plan)."""
        if msg.status == msg.STARTED:
            self.actions_started.append(msg.action)
            self.echo(f"      {100 * self.progress:5.1f}%  {msg.action}")

    def spin_until(self, pred, limit: float, what: str) -> None:
        """Spin until pred(); any node that exits meanwhile ends the demo at once, naming it."""
        import rclpy

        deadline = time.monotonic() + limit
        while True:
            for p in self.procs:
                if p.popen.poll() is not None:
                    raise DemoError(
                        f"the {p.name} node exited (code {p.popen.returncode}) while {what}; "
                        f"the end of {p.log}:\n{_tail(p.log)}"
                    )
            if pred():
                return
            if time.monotonic() > deadline:
                raise DemoError(f"timed out after {limit:g} s {what}")
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def wait_for_nodes(self) -> None:
        from tmkit_ros.interfaces import JOINT_STATES_TOPIC

        self.spin_until(
            lambda: self.plan_client.service_is_ready() and self.exec_client.server_is_ready(),
            90,
            "waiting for the planner and executor",
        )
        topic = self.node.resolve_topic_name(JOINT_STATES_TOPIC)

        def recording() -> bool:
            names = {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}
            return {"tmkit_recorder", "tmkit_monitor"} <= names

        self.spin_until(recording, 60, "waiting for the monitor and recorder to subscribe")
        self.echo("      all nodes up")

    def plan(self, goal: str, timeout: float):
        from tmkit_msgs.srv import PlanTask

        fut = self.plan_client.call_async(PlanTask.Request(goal=goal, timeout=float(timeout), seed=-1))
        self.spin_until(fut.done, timeout + 60, "waiting for the plan")
        res = fut.result()
        if not res.success:
            raise DemoError(f"planning failed: {res.message}")
        return res

    def execute(self, goal, limit: float = 600.0):
        """Execute ``goal`` (a ``tmkit_msgs/ExecutePlan`` goal) through the executor's action,
        then wait until the monitor has checked the last streamed state; the action's result."""
        from tmkit_ros.interfaces import stamp_to_ns

        def on_fb(m) -> None:
            self.progress = m.feedback.progress

        gfut = self.exec_client.send_goal_async(goal, feedback_callback=on_fb)
        self.spin_until(gfut.done, 30, "sending the plan to the executor")
        handle = gfut.result()
        if not handle.accepted:
            raise DemoError("the executor rejected the plan")
        rfut = handle.get_result_async()
        self.spin_until(rfut.done, limit, "executing")
        result = rfut.result().result
        if not result.success:
            raise DemoError(f"execution failed: {result.message}")
        self.echo(f"      {result.message}")
        # the monitor's verdict covers the whole execution once its running summary is stamped
        # at or after the last streamed state (a loaded machine's monitor works through a backlog)
        end_ns = stamp_to_ns(result.report.header.stamp)
        self.spin_until(
            lambda: self.watch.monitor_stamp_ns >= end_ns,
            MONITOR_CATCH_UP_S,
            "waiting for the monitor to check the last streamed state",
        )
        return result

    def close(self) -> None:
        import rclpy

        from tmkit_ros.nodeutil import destroy_node

        self._reader.close()
        destroy_node(self.node)  # with its action clients: it leaves the DDS graph at once
        rclpy.try_shutdown()


def _start_all(scene: str, rate: float, out: Path, bag: Path, env: dict[str, str], view_port, echo) -> list[_Proc]:
    procs = _start_nodes(scene, rate, out, bag, env)
    if view_port is not None:  # the browser view (tmkit view), a process of its own like the nodes
        from .view_cmd import start_live_view

        with open(out / "view.log", "w") as log:
            vp, url = start_live_view(scene, port=view_port, env=env, log=log)
        procs.append(_Proc("view", vp, out / "view.log"))
        echo(f"      3D view: {url}")
    return procs


def _check_outputs(scene: str, bag: Path, plan_path: Path, states_streamed: int):
    """The plan file passes the checker and the bag holds every streamed state; (scene, plan, bag info)."""
    from tmkit_executor.bag import bag_info
    from tmkit_planner import planfile
    from tmkit_planner.checker import check_plan
    from tmkit_planner.scene import load_scene

    info = bag_info(bag)
    counts = info.counts()
    plan = planfile.parse_file(plan_path)
    sc = load_scene(scene)
    report = check_plan(sc, plan)
    if not report.ok:
        raise DemoError(f"the plan file does not pass the checker: {report.summary()}")
    if counts.get(_BAG_JOINT_STATES, 0) < states_streamed:
        raise DemoError(
            f"the bag holds {counts.get(_BAG_JOINT_STATES, 0)} JointStates, fewer than the {states_streamed} streamed"
        )
    return sc, plan, info


def monitor_rows(m: dict) -> dict:
    """The table rows of the monitor's own counts (its final report)."""
    md = m.get("min_distance")
    return {
        "states received (monitor)": m["received"],
        "states checked (monitor)": m["checked"],
        "states skipped in certified spans (monitor)": m["skipped"],
        "states not checked / left at stop / lost (monitor)": f"{m['unchecked']} / {m['left']} / {m['lost']}",
        "uncertified steps (monitor)": m["uncertified_steps"],
        "violations": m["violations"],
        "largest lag (monitor)": f"{m['max_lag_s'] * 1e3:.1f} ms",
        "minimum distance (monitor, contacts included)": "n/a" if md is None else f"{md:.4f} m",
    }


def monitor_json(m: dict) -> dict:
    """The ``monitor`` object of ``tmkit demo --json``: the monitor's final counts."""
    keys = ("received", "checked", "skipped", "unchecked", "left", "lost", "uncertified_steps", "violations")
    return {**{k: int(m[k]) for k in keys}, "max_lag_s": float(m["max_lag_s"]), "min_distance": m.get("min_distance")}


def _rows(plan, res, result, watch: _Watch, bag: Path, info, plan_path: Path, png, gif, t_all: float) -> dict:
    stats = {kv.key: kv.value for kv in res.statistics}
    s = plan.summary()
    assert watch.final is not None
    return {
        "ops": s.ops,
        "actions": s.actions,
        "motions": s.motion_plans,
        "waypoints": s.waypoints,
        "reparents": s.reparents,
        "planning time: task layer": f"{float(stats.get('task_time', 0)):.3f} s",
        "planning time: motion layer": f"{float(stats.get('motion_time', 0)):.3f} s",
        "planning time: final check": f"{float(stats.get('check_time', 0)):.3f} s",
        # one planning time: the planner's own total (the figure its message gives)
        "planning time: total": f"{float(stats.get('total_time', res.planning_time)):.3f} s",
        "task plans tried / constraints": f"{stats.get('candidates', '?')} / {stats.get('constraints', '?')}",
        "states streamed and checked (executor)": result.report.states_checked,
        **monitor_rows(watch.final),
        "bag": f"{bag} ({info.size_bytes / 1024:.0f} KiB, {info.message_count} messages, {info.storage})",
        "bag /joint_states": info.counts().get(_BAG_JOINT_STATES, 0),
        "plan file": str(plan_path),
        "storyboard": str(png) if png else "-",
        "animation": str(gif) if gif else "-",
        "wall time": f"{time.monotonic() - t_all:.1f} s",
    }


def run_demo(
    scene: str,
    goal: str,
    out: Path,
    rate: float,
    pictures: bool,
    gif_frames: int,
    timeout: float,
    echo,
    view_port: int | None = None,
) -> dict:
    """Run the demo; returns the summary rows.  Raises DemoError with the reason."""
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    env = _demo_env()
    t_all = time.monotonic()
    echo(
        f"[1/6] starting planner, executor, monitor and recorder (ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, loopback only)"
    )
    procs = _start_all(scene, rate, out, bag, env, view_port, echo)
    client = _Client(procs, int(env["ROS_DOMAIN_ID"]), echo)
    try:
        client.wait_for_nodes()
        echo(f"[2/6] planning {goal} on {scene}")
        res = client.plan(goal, timeout)
        plan_path = out / "plan.tmp"
        plan_path.write_text(res.plan_file)
        echo(f"      {res.message}")
        echo(f"      wrote {plan_path}")
        echo("[3/6] executing through /tmkit/execute_plan (checked online by the executor and the monitor)")
        from tmkit_msgs.action import ExecutePlan

        result = client.execute(ExecutePlan.Goal(plan=res.plan))
        echo("      stopping the monitor: its final report")
        client.stop_monitor()
    finally:
        echo("[4/6] stopping the nodes (the recorder finalizes the bag)")
        client.close()
        codes = _stop_nodes(procs)
    bad = {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT, 130)}
    if bad:
        raise DemoError(f"nodes exited with errors: {bad}; logs in {out}")
    final = client.watch.final
    assert final is not None
    if final["violations"] or client.watch.monitor_violations:
        raise DemoError(f"the monitor saw violations: {client.watch.violation_reports}")

    echo("[5/6] reading the bag back")
    sc, plan, info = _check_outputs(scene, bag, plan_path, result.report.states_checked)
    png = gif = None
    if pictures:
        echo("[6/6] drawing the storyboard and the animation")
        from tmkit_executor.render import render_animation, render_storyboard

        png, gif = out / "plan.png", out / "plan.gif"
        render_storyboard(sc, plan, png, title=f"{scene}: {goal}")
        render_animation(sc, plan, gif, max_frames=gif_frames)
    else:
        echo("[6/6] pictures skipped")
    rows = _rows(plan, res, result, client.watch, bag, info, plan_path, png, gif, t_all)
    rows["json"] = {
        "success": True,
        "message": result.message,
        "streamed": int(result.report.states_checked),
        "monitor": monitor_json(final),
        "plan_file": str(plan_path),
        "bag": str(bag),
        "wall_time_s": time.monotonic() - t_all,
    }
    return rows


@click.command()
@scene_option("Scene for every node")
@click.option("--goal", default=SUSSMAN, show_default=True, help="PDDL goal formula.")
@click.option(
    "--out-dir",
    "output_dir",
    default="out/demo",
    show_default=True,
    type=click.Path(file_okay=False),
    help="Folder where the plan file, bag, pictures and node logs go.",
)
@retired_option("-o", use="--out-dir DIR", why="-o is always a file; demo writes a folder")
@retired_option("--output-dir", use="--out-dir DIR")
@click.option("-r", "--rate", default=250.0, show_default=True, help="JointState stream rate (Hz).")
@click.option("--timeout", default=60.0, show_default=True, help="Planning time limit (s).")
@click.option("--pictures/--no-pictures", default=True, show_default=True, help="Draw the storyboard and the GIF.")
@click.option("--gif-frames", default=120, show_default=True, help="Most frames in the GIF.")
@click.option(
    "--view",
    "view_port",
    type=int,
    default=None,
    is_flag=False,
    flag_value=8080,
    metavar="[PORT]",
    help="Serve the live 3D view (tmkit view) on 127.0.0.1 while the demo runs (default port 8080).",
)
@click.option("--sim", is_flag=True, help="Run on the MuJoCo robot (tmkit node sim) in controller mode.")
@click.option("--speed-scale", default=1.0, show_default=True, help="With --sim: velocity scale of the plan.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object last (progress goes to stderr).")
@click.option(
    "--controller-interface",
    type=click.Choice(["auto", "topic", "action"]),
    default="auto",
    show_default=True,
    help="With --sim: how the executor commands the arm: the controller's joint_trajectory topic or its "
    "FollowJointTrajectory action (auto: the action where control_msgs is installed).",
)
def demo(
    scene_name: str,
    goal: str,
    output_dir: str,
    rate: float,
    timeout: float,
    pictures: bool,
    gif_frames: int,
    view_port: int | None,
    sim: bool = False,
    speed_scale: float = 1.0,
    as_json: bool = False,
    controller_interface: str = "auto",
) -> None:
    """Plan, execute, check and record a task on a scene, with every node in its own process."""
    from rich.console import Console
    from rich.table import Table

    con = Console() if sys.stdout.isatty() else Console(width=120)
    if sim:
        from .demo_sim import main_sim

        main_sim(
            sys.modules[__name__],
            con,
            sim,
            scene_name,
            goal,
            Path(output_dir),
            rate,
            speed_scale,
            pictures,
            gif_frames,
            timeout,
            as_json,
            controller_interface=controller_interface,
        )
        return
    echo = (lambda m: click.echo(m, err=True)) if as_json else (lambda m: con.print(m, highlight=False))
    try:
        rows = run_demo(
            scene_name, goal, Path(output_dir), rate, pictures, gif_frames, timeout, echo, view_port=view_port
        )
    except DemoError as e:
        if as_json:
            click.echo(json.dumps({"success": False, "message": str(e)}))
        click.echo(f"demo failed: {e}", err=True)
        raise SystemExit(1) from None
    summary = rows.pop("json")
    if as_json:
        click.echo(json.dumps(summary))
        return
    t = Table(title=f"tmkit demo: {goal} on {scene_name}", show_header=False)
    t.add_column("what")
    t.add_column("value")
    for k, v in rows.items():
        t.add_row(k, str(v))
    con.print(t)
