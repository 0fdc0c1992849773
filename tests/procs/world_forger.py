"""Test process: a forger on the DDS domain, node ``tmkit_world_forger``.

Publishes forged worlds on ``/tmkit/world`` over and over (every 20 ms), and a
colliding robot state on ``/joint_states`` and a reparent on ``/tmkit/reparent``:

* a NaN pose (block_a), a NaN joint, version 2^64-1, panda_joint1 shifted by 0.5 rad,
  block_b teleported into the arm (the last three well formed);
* on the line ``next N`` on stdin: versions N+1 .. N+5, each with block_b inside the arm
  (what would make a follower drop the executor's real N+1).

Prints ``forging K`` (K: the first forged version) once the first round of each set
went out.  Ends on SIGTERM/SIGINT or end of stdin.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import JointState

from tmkit_msgs.msg import Reparent
from tmkit_planner.checker import Checker
from tmkit_planner.scene import load_scene
from tmkit_planner.scene.world import WorldState
from tmkit_ros.interfaces import EVENT_QOS, WORLD_QOS, WORLD_TOPIC
from tmkit_ros.worldmsg import WorldStateMsg, world_to_msg


def _with_pose(w: WorldState, frame: str, pose, **kw) -> WorldState:
    poses = tuple(tuple(pose) if f == frame else p for f, p in zip(w.frames, w.poses, strict=True))
    return dataclasses.replace(w, poses=poses, **kw)


def forged(scene, base: int | None) -> list[WorldState]:
    w0 = WorldState.initial(scene)
    ck = Checker(scene)
    hand = ck.frame_pose("panda_link5", scene.start_q).translation
    i_b = w0.frames.index("block_b")
    # block_b's pose is in its parent's frame (the table): put it inside the arm (panda_link5)
    table = ck.frame_pose(w0.parents[i_b], scene.start_q, scene.initial_state).translation
    inside = (*(float(x) for x in hand - table), 0.0, 0.0, 0.0, 1.0)
    teleported = _with_pose(w0, "block_b", inside)
    if base is not None:
        return [dataclasses.replace(teleported, version=base + k) for k in range(1, 6)]
    nan_pose = _with_pose(w0, "block_a", (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), version=2)
    shifted = list(w0.positions)
    shifted[0] += 0.5
    nan_joint = list(w0.positions)
    nan_joint[2] = math.nan
    return [
        nan_pose,
        dataclasses.replace(w0, version=2**64 - 1),
        dataclasses.replace(w0, version=3, positions=tuple(shifted)),
        dataclasses.replace(teleported, version=4),
        dataclasses.replace(w0, version=5, positions=tuple(nan_joint)),
    ]


def main() -> int:
    scene = load_scene("panda_blocks")
    rclpy.init()
    node = rclpy.create_node("tmkit_world_forger")
    pub = node.create_publisher(WorldStateMsg, WORLD_TOPIC, WORLD_QOS)
    js = node.create_publisher(JointState, "joint_states", 10)
    rep = node.create_publisher(Reparent, "tmkit/reparent", EVENT_QOS)
    q = scene.start_q.copy()
    q[1], q[3] = 1.6, -0.3  # the arm down through the table
    bad_state = JointState(name=list(scene.joint_names), position=[float(x) for x in q])
    lock = threading.Lock()
    state = {"worlds": [world_to_msg(w) for w in forged(scene, None)], "first": 2, "rounds": 0}

    def tick() -> None:
        with lock:
            for m in state["worlds"]:
                m.header.stamp = node.get_clock().now().to_msg()
                pub.publish(m)
            bad_state.header.stamp = node.get_clock().now().to_msg()
            js.publish(bad_state)
            r = Reparent(frame="block_a", new_parent=scene.end_effector)
            r.header.stamp = bad_state.header.stamp
            rep.publish(r)
            state["rounds"] += 1
            if state["rounds"] == 1:
                print(f"forging {state['first']}", flush=True)

    def read_stdin() -> None:
        for line in sys.stdin:
            parts = line.split()
            if len(parts) == 2 and parts[0] == "next":
                n = int(parts[1])
                with lock:
                    state["worlds"] = [world_to_msg(w) for w in forged(scene, n)]
                    state["first"] = n + 1
                    state["rounds"] = 0
        rclpy.try_shutdown()

    node.create_timer(0.02, tick)
    threading.Thread(target=read_stdin, daemon=True).start()
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
        rclpy.spin(node)
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
