"""``tmkit demo --sim``: the demo on a robot that obeys physics.

The planner, the MuJoCo robot (``tmkit node sim``), the executor in controller mode
(it commands the sim's ``joint_trajectory_controller`` and follows its ``joint_states``),
the monitor (it judges the robot's stream) and the recorder, each a process of its own.
After the plan ran, the objects settle and every moveable object's pose in MuJoCo is
compared with the plan's final world: the demo fails when one is more than
:data:`~tmkit_executor.sim.compare.POSITION_TOLERANCE` (5 mm) or
:data:`~tmkit_executor.sim.compare.TILT_TOLERANCE_DEG` (2 degrees) off, or fell.
The plan file goes to the executor, which times it at ``--speed-scale``.  The
storyboard and GIF are drawn from the robot's recorded joint states (``bag2plan`` of
the bag).
"""

from __future__ import annotations

import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["SIM_NODES", "run_sim_demo"]

SIM_NODES = ("planner", "sim", "executor", "monitor", "recorder")
#: the sim node's name (tmkit node sim)
SIM_NODE = "tmkit_sim"
#: seconds the objects get to come to rest after the plan (they usually need well under one)
SETTLE_LIMIT = 10.0


def _start(
    demo,
    scene: str,
    rate: float,
    speed_scale: float,
    out: Path,
    bag: Path,
    env: dict[str, str],
    controller_interface: str = "auto",
) -> list:
    from tmkit_executor.controller import LIMIT_SLACK

    tmkit = [sys.executable, "-m", "tmkit_cli"]
    args = {
        "planner": ["-p", f"scene:={scene}", "-p", f"output_dir:={out}"],
        "sim": ["-p", f"scene:={scene}", "-p", f"rate:={float(rate)}"],
        "executor": [
            "-p",
            f"scene:={scene}",
            "-p",
            "use_sim_time:=true",  # the sim's /clock: a sim slower than real time is slower, not late
            "-p",
            "mode:=controller",
            "-p",
            f"speed_scale:={float(speed_scale)}",
            "-p",
            "jump_tolerance:=0.001",
            "-p",
            f"robot_source:={SIM_NODE}",  # the robot's states are the sim's, nobody else's
            "-p",
            f"controller_interface:={controller_interface}",
        ],
        # the monitor judges the robot's stream (the sim's), in the executor's worlds
        "monitor": [
            "-p",
            f"scene:={scene}",
            "-p",
            "use_sim_time:=true",
            "-p",
            f"stream_source:={SIM_NODE}",
            "-p",
            f"limit_tolerance:={LIMIT_SLACK}",  # as the executor takes the robot's states
        ],
        "recorder": ["-p", f"output:={bag}", "-p", "use_sim_time:=true"],
    }
    procs = []
    for name in SIM_NODES:
        log = out / f"{name}.log"
        with open(log, "w") as f:
            p = subprocess.Popen(
                [*tmkit, "node", name, "--ros-args", *args[name]], env=env, stdout=f, stderr=subprocess.STDOUT
            )
        procs.append(demo._Proc(name, p, log))
    return procs


class _SimWatch:
    """The sim's world, the executor's world and tracking, on the demo's client node."""

    def __init__(self, client):
        from tmkit_executor.ros.executor_node import subscribe_tracking
        from tmkit_executor.ros.sim_node import SIM_WORLD_TOPIC
        from tmkit_ros.interfaces import WORLD_READER_QOS, WORLD_TOPIC
        from tmkit_ros.worldmsg import WorldStateMsg

        self.sim_worlds: list = []
        self.worlds: list = []
        self.tracking: list[dict] = []
        n = client.node
        n.create_subscription(WorldStateMsg, SIM_WORLD_TOPIC, self.sim_worlds.append, WORLD_READER_QOS)
        n.create_subscription(WorldStateMsg, WORLD_TOPIC, self.worlds.append, WORLD_READER_QOS)
        subscribe_tracking(n, self.tracking.append)


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process (Linux /proc), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        import os

        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _real_time_factor(log: Path) -> float | None:
    """The sim's real-time factor from its exit line (``sim stopped: ... (real-time factor X)``)."""
    import re

    try:
        found = re.findall(r"real-time factor ([0-9.]+)\)", log.read_text(errors="replace"))
    except OSError:
        return None
    return float(found[-1]) if found else None


#: What the ROS graph says of an endpoint whose node it has not discovered yet.
_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def _named_publishers(client, topic: str) -> list[str]:
    """The nodes publishing ``topic``, once the graph names every one of them (discovery
    learns of an endpoint before it learns its node: wait up to 30 s for the names)."""
    names: list[str] = []

    def named() -> bool:
        nonlocal names
        names = sorted({i.node_name for i in client.node.get_publishers_info_by_topic(topic)})
        return bool(names) and _UNKNOWN_NODE not in names

    client.spin_until(named, 30, f"waiting for the graph to name the publishers of {topic}")
    return names


def _interfaces(log: Path) -> tuple[str | None, str | None]:
    """How the executor drove the robot, from its start line (``controller mode: action NAME, gripper: G``):
    ``topic`` or ``action``, and ``trajectory`` (the fingers go with the arm) or ``action NAME``."""
    import re

    try:
        m = re.search(r"controller mode: (\w+) \S+, gripper: (.+)$", log.read_text(errors="replace"), re.M)
    except OSError:
        return None, None
    return (m.group(1), m.group(2).strip()) if m else (None, None)


def _settled(watch: _SimWatch, since: int) -> bool:
    """Two sim worlds after ``since``, 0.5 s apart, with no object moved more than 0.1 mm."""
    from tmkit_ros.worldmsg import msg_to_world

    ws = watch.sim_worlds[since:]
    if len(ws) < 6:
        return False
    a, b = msg_to_world(ws[-6]), msg_to_world(ws[-1])
    return all(math.dist(pa[:3], pb[:3]) < 1e-4 for pa, pb in zip(a.poses, b.poses, strict=True))


def run_sim_demo(
    demo,
    scene: str,
    goal: str,
    out: Path,
    rate: float,
    speed_scale: float,
    pictures: bool,
    gif_frames: int,
    timeout: float,
    echo,
    controller_interface: str = "auto",
) -> dict:
    """Run the demo on the MuJoCo robot; returns the summary (the ``--json`` fields first).

    ``demo`` is :mod:`tmkit_cli.demo_cmd` (its client, node start-up and stop helpers; passed in,
    so that the two modules do not import each other).

    Raises DemoError with the reason when something fails before the comparison; a
    comparison that fails returns ``success`` False with the reason in ``message``."""
    from tmkit_executor.sim.compare import POSITION_TOLERANCE, TILT_TOLERANCE_DEG, object_errors
    from tmkit_planner.scene import load_scene
    from tmkit_ros.interfaces import JOINT_STATES_TOPIC
    from tmkit_ros.worldmsg import msg_to_world

    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        shutil.rmtree(bag)
    DemoError = demo.DemoError
    env = demo._demo_env()
    t_all = time.monotonic()
    echo(
        f"[1/6] starting planner, sim, executor (controller mode), monitor and recorder "
        f"(ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, loopback only)"
    )
    procs = _start(demo, scene, rate, speed_scale, out, bag, env, controller_interface)
    client = demo._Client(procs, int(env["ROS_DOMAIN_ID"]), echo)
    watch = _SimWatch(client)
    sc = load_scene(scene)
    try:
        client.wait_for_nodes()
        topic = client.node.resolve_topic_name(JOINT_STATES_TOPIC)
        publishers = _named_publishers(client, topic)
        states_from_robot = publishers == ["tmkit_sim"]
        echo(f"      {topic} published by {', '.join(publishers) or 'nobody'}")
        echo(f"[2/6] planning {goal} on {scene}")
        res = client.plan(goal, timeout)
        plan_path = out / "plan.tmp"
        plan_path.write_text(res.plan_file)
        echo(f"      {res.message}")
        echo(
            f"[3/6] executing on the MuJoCo robot at speed scale {speed_scale:g} "
            "(controller mode, tracked against the timed plan)"
        )
        from tmkit_msgs.action import ExecutePlan

        # the plan file, timed by the executor at speed_scale
        result = client.execute(ExecutePlan.Goal(plan_file=res.plan_file, speed_scale=float(speed_scale)), 900)
        echo("[4/6] letting the objects settle, comparing them with the plan's final world")
        since = len(watch.sim_worlds)
        client.spin_until(lambda: _settled(watch, since), SETTLE_LIMIT + 30, "waiting for the objects to settle")
        client.spin_until(lambda: bool(watch.tracking) and bool(watch.worlds), 10, "waiting for the tracking report")
        planned = msg_to_world(watch.worlds[-1])
        simulated = msg_to_world(watch.sim_worlds[-1])
        cpu = {p.name: _cpu_seconds(p.popen.pid) for p in procs}
        echo("      stopping the monitor: its final report")
        monitor = client.stop_monitor()
    finally:
        client.close()
        codes = demo._stop_nodes(procs)
    bad = {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT, 130)}
    if bad:
        raise DemoError(f"nodes exited with errors: {bad}; logs in {out}")
    interfaces = _interfaces(out / "executor.log")
    errors = object_errors(sc, planned, simulated)
    tracking = watch.tracking[-1]
    track_max = max(tracking["max_rad"].values()) if tracking["max_rad"] else 0.0
    failed = [e for e in errors if not e.ok]
    message = "every object within tolerance"
    if failed:
        message = (
            "; ".join(
                f"{e.name} {'fell' if e.fell else 'is off'}: {e.position_m * 1000:.1f} mm, tilted {e.tilt_deg:.2f} deg"
                for e in failed
            )
            + f" (tolerance {POSITION_TOLERANCE * 1000:g} mm, {TILT_TOLERANCE_DEG:g} deg)"
        )
    if monitor["violations"]:
        message += f"; the monitor saw violations: {client.watch.violation_reports}"
    if not states_from_robot:
        message += f"; {JOINT_STATES_TOPIC} was published by {', '.join(publishers)}, not by the sim alone"
    success = not failed and not monitor["violations"] and states_from_robot
    png = gif = None
    if pictures:
        echo("[5/6] drawing the storyboard and the animation from the robot's recorded joint states")
        from tmkit_executor.bag import bag_to_plan
        from tmkit_executor.render import render_animation, render_storyboard

        robot_plan = bag_to_plan(bag)
        png, gif = out / "robot.png", out / "robot.gif"
        render_storyboard(sc, robot_plan, png, title=f"{scene} (MuJoCo robot): {goal}")
        render_animation(sc, robot_plan, gif, max_frames=gif_frames)
    else:
        echo("[5/6] pictures skipped")
    echo("[6/6] done")
    from tmkit_executor.bag import bag_info

    # the one place the summary (and --json's object) is assembled
    return {
        "success": bool(success),
        "message": message,
        "objects_max_error_m": max((e.position_m for e in errors), default=0.0),
        "objects_max_tilt_deg": max((e.tilt_deg for e in errors), default=0.0),
        "objects": {e.name: {"position_error_m": e.position_m, "tilt_deg": e.tilt_deg} for e in errors},
        "tracking_error_max_rad": track_max,
        "tracking": tracking,
        "states_from_robot": bool(states_from_robot),
        "controller_interface": interfaces[0],
        "gripper_interface": interfaces[1],
        "violations": int(monitor["violations"]),
        "monitor_states": int(monitor["checked"]),
        # the states the robot published, as the recorder recorded them, and the monitor's own counts
        "streamed": int(bag_info(bag).counts().get(demo._BAG_JOINT_STATES, 0)),
        "monitor": demo.monitor_json(monitor),
        "execution": result.message,
        "plan_duration_s": float(result.report.time),
        "speed_scale": speed_scale,
        "plan_file": str(plan_path),
        "bag": str(bag),
        "storyboard": str(png) if png else None,
        "animation": str(gif) if gif else None,
        "wall_time_s": time.monotonic() - t_all,
        "cpu_s": cpu,
        "sim_real_time_factor": _real_time_factor(out / "sim.log"),
        "sim_time": True,  # the executor, monitor and recorder kept the sim's /clock (use_sim_time)
    }


def main_sim(
    demo,
    con,
    sim,
    scene,
    goal,
    out,
    rate,
    speed_scale,
    pictures,
    gif_frames,
    timeout,
    as_json,
    controller_interface="auto",
) -> None:
    """The ``--sim`` path of ``tmkit demo``: run, print a table (or one JSON object last), exit 1 on failure."""
    import click
    from rich.table import Table

    if not 0 < speed_scale <= 1:
        raise click.BadParameter(f"{speed_scale} is not in (0, 1]", param_hint="--speed-scale")
    echo = (lambda m: click.echo(m, err=True)) if as_json else (lambda m: con.print(m, highlight=False))
    try:
        summary = run_sim_demo(
            demo, scene, goal, out, rate, speed_scale, pictures, gif_frames, timeout, echo, controller_interface
        )
    except demo.DemoError as e:
        if as_json:
            click.echo(json.dumps({"success": False, "message": str(e)}))
        click.echo(f"demo failed: {e}", err=True)
        raise SystemExit(1) from None
    if as_json:
        click.echo(json.dumps(summary))
    else:
        t = Table(title=f"tmkit demo --sim: {goal} on {scene}", show_header=False)
        t.add_column("what")
        t.add_column("value")
        for k, v in summary.items():
            if k not in ("tracking", "monitor"):
                t.add_row(k, f"{v:.6g}" if isinstance(v, float) else str(v))
        for k, v in demo.monitor_rows(summary["monitor"]).items():
            t.add_row(k, str(v))
        con.print(t)
    if not summary["success"]:
        click.echo(f"demo failed: {summary['message']}", err=True)
        raise SystemExit(1)
