"""The running counts of a :class:`~tmkit_executor.monitoring.Monitor` and their summary (ROS-free)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

__all__ = ["MAX_LISTED", "MonitorStats"]

#: Distinct violation texts kept in :attr:`MonitorStats.seen` (and in a summary report).
MAX_LISTED = 20


@dataclass
class MonitorStats:
    """Running counts of a monitor."""

    states_checked: int = 0
    violations: int = 0  # violation episodes reported
    invalid_states: int = 0
    min_distance: float = math.inf
    closest_pair: tuple[str, str] | None = None
    clearance_queries: int = 0
    reparents: int = 0
    worlds: int = 0  # worlds applied from tmkit/world
    source_conflicts: int = 0  # episodes of two joint_states publishers
    unchecked_states: int = 0  # states not checked because of a source conflict
    uncertified_gaps: int = 0  # steps between states too large to certify (not collisions)
    gap_episodes: int = 0  # runs of consecutive uncertified steps (each logged once)
    late_reparents: int = 0  # stamped reparents that arrived after later states were checked
    states_received: int = 0  # every state of the stream judged that arrived
    states_skipped: int = 0  # states inside a certified span (limits checked, collisions covered by the span)
    states_left: int = 0  # states received but not processed when the monitor stopped
    states_lost: int = 0  # states the publisher sent that never arrived (gaps in its sequence numbers)
    acceleration_exceeded: int = 0  # steps whose states imply accelerations above the limits
    max_lag_s: float = 0.0  # largest time from receiving a state to processing it
    seen: list[str] = field(default_factory=list)  # distinct violation texts, first MAX_LISTED

    def note(self, texts: Sequence[str]) -> None:
        """Remember violation texts not seen before (the first :data:`MAX_LISTED`)."""
        for v in texts:
            if v not in self.seen and len(self.seen) < MAX_LISTED:
                self.seen.append(v)

    def summary(self) -> str:
        md = "n/a" if not math.isfinite(self.min_distance) else f"{self.min_distance:.4f} m"
        pair = f" ({self.closest_pair[0]} <-> {self.closest_pair[1]})" if self.closest_pair else ""
        head = (
            f"{self.states_checked} states checked, {self.violations} violations ({self.invalid_states} invalid states)"
        )
        counts = (
            f" of {self.states_received} received ({self.states_skipped} skipped in certified spans, "
            f"{self.unchecked_states} not checked, {self.states_left} left at stop, "
            f"{self.states_lost} lost before arrival)"
        )
        conflict = (
            f", {self.source_conflicts} times two joint_states publishers ({self.unchecked_states} states not checked)"
            if self.source_conflicts
            else ""
        )
        gaps = (
            f", {self.uncertified_gaps} steps too long to certify ({self.gap_episodes} runs; not collisions)"
            if self.uncertified_gaps
            else ""
        )
        acc = (
            f", {self.acceleration_exceeded} steps above the acceleration limits (bounded by velocity alone)"
            if self.acceleration_exceeded
            else ""
        )
        late = f" ({self.late_reparents} arrived after later states)" if self.late_reparents else ""
        return (
            f"{head}{counts}, {self.reparents} reparents{late}, {self.worlds} worlds{conflict}{gaps}{acc}, "
            f"largest lag {self.max_lag_s * 1e3:.1f} ms, minimum clearance {md}{pair} over "
            f"{self.clearance_queries} queries"
        )

    def as_dict(self) -> dict:
        """The counts as JSON-ready values (``min_distance`` None when not measured)."""
        return {
            "received": self.states_received,
            "checked": self.states_checked,
            "skipped": self.states_skipped,
            "unchecked": self.unchecked_states,
            "left": self.states_left,
            "lost": self.states_lost,
            "uncertified_steps": self.uncertified_gaps,
            "acceleration_exceeded": self.acceleration_exceeded,
            "violations": self.violations,
            "invalid_states": self.invalid_states,
            "reparents": self.reparents,
            "worlds": self.worlds,
            "max_lag_s": self.max_lag_s,
            "min_distance": self.min_distance if math.isfinite(self.min_distance) else None,
            "closest_pair": list(self.closest_pair) if self.closest_pair else None,
        }
