"""What a check report says, free of ROS: the executor and the monitor build these,
their nodes publish them as ``tmkit_msgs/CheckReport``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Report"]


@dataclass
class Report:
    """What a ``tmkit_msgs/CheckReport`` carries (-1: no op / waypoint; None: no distance)."""

    ok: bool
    violations: list[str] = field(default_factory=list)
    op_index: int = -1
    waypoint_index: int = -1
    time: float = 0.0
    min_distance: float | None = None
    states_checked: int = 0
    stamp_ns: int = 0
    #: a monitor's counts (:meth:`MonitorStats.as_dict`, with ``final``); None in the executor's reports
    monitor: dict[str, Any] | None = None
