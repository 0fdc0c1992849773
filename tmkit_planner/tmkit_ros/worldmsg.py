"""Conversions between :class:`tmkit_planner.scene.world.WorldState` and ``tmkit_msgs/WorldState``.

The adapter between the ROS-free world model and its message (no node, no DDS).
The topic name and QoS are in :mod:`tmkit_ros.interfaces`.
"""

from __future__ import annotations

import array

from geometry_msgs.msg import Pose

from tmkit_msgs.msg import WorldState as WorldStateMsg
from tmkit_planner.scene.world import WorldError, WorldState

from .interfaces import ns_to_stamp, stamp_to_ns

__all__ = ["WorldStateMsg", "msg_to_world", "pose7", "pose_msg", "world_to_msg"]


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
