"""Checking a schedule along the path it streams (its interpolation between ticks)."""

from __future__ import annotations

from dataclasses import dataclass, field

from tmkit_planner.checker import Checker

from .schedule import Schedule

__all__ = ["PathCheck", "check_schedule_path"]


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_schedule_path`."""

    ok: bool
    op_index: int | None = None
    waypoint_index: int | None = None
    violations: list[str] = field(default_factory=list)
    states_checked: int = 0


def check_schedule_path(schedule: Schedule, checker: Checker, resolution: float) -> PathCheck:
    """Check every motion of ``schedule`` along its interpolation (the path the stream
    follows between ticks), no joint moving more than ``resolution`` between checked
    states; the first invalid state is reported with its op and segment."""
    scene = schedule.scene
    assert scene is not None
    total = 0
    for m in schedule.motions:
        st = schedule.states[m.state_index]
        for j, _, q in m.interpolation.iter_dense(resolution):
            full = scene.motion_states(m.motion.variables, q, m.q_base)
            mc = checker.check_path(full, state=st, resolution=resolution)
            total += mc.states_checked
            if not mc.ok:
                return PathCheck(
                    False, m.op_index, j, [f"between waypoints {j} and {j + 1}: {v}" for v in mc.violations], total
                )
    return PathCheck(True, states_checked=total)
