"""Conversions between :class:`tmkit_planner.scene.world.WorldState` and ``tmkit_msgs/WorldState``,
and :class:`WorldFollower`, the adoption of received worlds every node that follows one shares.

The adapter between the ROS-free world model and its message (no node, no DDS).
The topic name and QoS are in :mod:`tmkit_ros.interfaces`.
"""

from __future__ import annotations

import array

from geometry_msgs.msg import Pose

from tmkit_msgs.msg import WorldState as WorldStateMsg
from tmkit_planner.scene.world import WorldError, WorldState
from tmkit_planner.scene.worldgate import Verdict, WorldGate

from .interfaces import WORLD_TOPIC, ns_to_stamp, stamp_to_ns
from .sourced import Sender, gid_hex

__all__ = ["WorldFollower", "WorldStateMsg", "msg_to_world", "pose7", "pose_msg", "world_to_msg"]


def world_to_msg(w: WorldState) -> WorldStateMsg:
    m = WorldStateMsg()
    m.header.stamp = ns_to_stamp(w.stamp_ns)
    m.header.frame_id = w.frame_id
    m.version = int(w.version)
    m.scene = w.scene
    m.robot.header = m.header
    m.robot.name = list(w.joint_names)
    m.robot.position = array.array("d", w.positions)
    m.frames = list(w.frames)
    m.parents = list(w.parents)
    m.poses = [pose_msg(x) for x in w.poses]
    m.held = [f for f, _ in w.held]
    m.held_from = [s for _, s in w.held]
    return m


def pose_msg(x) -> Pose:
    """``(x, y, z, qx, qy, qz, qw)`` as a ``geometry_msgs/Pose``."""
    p = Pose()
    p.position.x, p.position.y, p.position.z = x[0], x[1], x[2]
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = x[3], x[4], x[5], x[6]
    return p


def pose7(p) -> tuple[float, ...]:
    """A ``geometry_msgs/Pose`` as ``(x, y, z, qx, qy, qz, qw)``."""
    o, t = p.orientation, p.position
    return (t.x, t.y, t.z, o.x, o.y, o.z, o.w)


def msg_to_world(m: WorldStateMsg) -> WorldState:
    """The world of a message; raises :class:`WorldError` for misaligned arrays."""
    if len(m.held) != len(m.held_from):
        raise WorldError(f"world: {len(m.held)} held frames but {len(m.held_from)} held_from entries")
    if len(m.robot.name) != len(m.robot.position):
        raise WorldError(f"world: robot has {len(m.robot.name)} joint names but {len(m.robot.position)} positions")
    return WorldState(
        version=int(m.version),
        scene=m.scene,
        joint_names=tuple(m.robot.name),
        positions=tuple(float(x) for x in m.robot.position),
        frames=tuple(m.frames),
        parents=tuple(m.parents),
        poses=tuple(pose7(p) for p in m.poses),
        held=tuple(zip(m.held, m.held_from, strict=True)),
        stamp_ns=stamp_to_ns(m.header.stamp),
        frame_id=m.header.frame_id or "world",
    )


class WorldFollower:
    """The worlds a node adopts: only those of the node ``source`` (a node name), and only
    what ``gate`` accepts.  A refusal is logged (a warning) once per reason and sender, the
    first world of a new publisher (an info line); ``logger`` is the node's.  Not thread-safe,
    as the gate."""

    def __init__(self, gate: WorldGate, source: str, logger) -> None:
        self.gate = gate
        self.source = source
        self._logger = logger
        self._sender = ""  # the publisher (GID, hex) of the worlds adopted last

    def offer(self, msg: WorldStateMsg, sender: Sender) -> Verdict | None:
        """The gate's verdict on ``msg`` when it is adopted (``repeat``: it changes nothing), None when refused."""
        if sender.node != self.source:
            v = self.gate.refuse(sender.key, f"it comes from {sender}, not from {self.source} (world_source)")
        else:
            try:
                v = self.gate.offer(msg_to_world(msg), sender.key)
            except WorldError as e:
                v = self.gate.refuse(sender.key, str(e).removeprefix("world: "))
        if not v.adopted:
            if v.log:
                self._logger.warning(f"refused a world (version {msg.version}) on {WORLD_TOPIC}: {v.reason}")
            return None
        if sender.key != self._sender:
            self._sender = sender.key
            self._logger.info(
                f"following the worlds of {sender} (publisher GID {gid_hex(sender.gid)}) from version {msg.version}"
            )
        return v
