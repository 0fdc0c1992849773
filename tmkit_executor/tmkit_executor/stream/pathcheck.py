"""Checking a schedule along the path it streams (its interpolation between ticks), certified."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from tmkit_planner.checker import Checker, MotionCertifier

from .schedule import Schedule

__all__ = ["PathCheck", "check_schedule_path"]


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_schedule_path`.  ``min_clearance``: the certified clearance
    of the streamed path (None: no pair to keep apart, or not certified)."""

    ok: bool
    op_index: int | None = None
    waypoint_index: int | None = None
    violations: list[str] = field(default_factory=list)
    states_checked: int = 0
    min_clearance: float | None = None


def check_schedule_path(
    schedule: Schedule, checker: Checker, resolution: float, stop: Callable[[int], None] | None = None
) -> PathCheck:
    """Certify every motion of ``schedule`` along the exact interpolation it streams
    between ticks (:class:`MotionCertifier`); the first collision is reported with its
    op, segment, fraction, pair and depth.  ``resolution`` is the sampled fallback's
    step, used only for a model the certifier cannot bound.  ``stop(op_index)``
    (optional) is called before each motion and may raise to end the check there."""
    scene = schedule.scene
    assert scene is not None
    certifier = MotionCertifier.for_checker(checker)
    total = 0
    best: float | None = None
    for m in schedule.motions:
        if stop is not None:
            stop(m.op_index)
        st = schedule.states[m.state_index]
        if certifier is None:
            for j, _, q in m.interpolation.iter_dense(resolution):
                full = scene.motion_states(m.motion.variables, q, m.q_base)
                mc = checker.check_path(full, state=st, resolution=resolution)
                total += mc.states_checked
                if not mc.ok:
                    return PathCheck(
                        False, m.op_index, j, [f"between waypoints {j} and {j + 1}: {v}" for v in mc.violations], total
                    )
            continue
        c = certifier.certify_interpolation(m.interpolation, m.motion.variables, m.q_base, st)
        total += c.evaluations
        if not c.ok:
            j = int(c.segment or 0)
            return PathCheck(
                False,
                m.op_index,
                j,
                [f"between waypoints {j} and {j + 1} at {c.fraction or 0.0:.6f}: {c.violation}"],
                total,
            )
        if c.min_clearance is not None and (best is None or c.min_clearance < best):
            best = c.min_clearance
    return PathCheck(True, states_checked=total, min_clearance=best)
