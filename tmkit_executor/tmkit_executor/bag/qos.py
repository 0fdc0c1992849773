"""QoS profiles as rosbag2 stores them (rosbags' :class:`Qos`, rmw enum values)."""

from __future__ import annotations

from collections.abc import Sequence

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

__all__ = ["make_qos", "qos_summary"]


def _qtime(ns: int) -> QosTime:
    ns = max(0, int(ns))
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def make_qos(
    *,
    history: int = 3,
    depth: int = 0,
    reliability: int = 1,
    durability: int = 2,
    deadline_ns: int = 2**63 - 1,
    lifespan_ns: int = 2**63 - 1,
    liveliness: int = 1,
    liveliness_lease_duration_ns: int = 2**63 - 1,
    avoid_ros_namespace_conventions: bool = False,
) -> Qos:
    """A rosbags :class:`Qos` from rmw enum values and durations in nanoseconds.

    The enum values are those of ``rmw`` (and ``rclpy.qos``); an infinite duration is
    ``2**63 - 1`` ns, stored as rosbag2 stores ``RMW_DURATION_INFINITE``.
    """
    return Qos(
        QosHistory(history),
        int(depth),
        QosReliability(reliability),
        QosDurability(durability),
        _qtime(deadline_ns),
        _qtime(lifespan_ns),
        QosLiveliness(liveliness),
        _qtime(liveliness_lease_duration_ns),
        bool(avoid_ros_namespace_conventions),
    )


def qos_summary(profiles: Sequence[Qos]) -> str:
    """A short text such as ``reliable/transient_local`` (joined by ``,`` per publisher)."""
    return ",".join(sorted({f"{q.reliability.name.lower()}/{q.durability.name.lower()}" for q in profiles}))
