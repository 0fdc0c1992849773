"""What a motion query answers: the result, its failure reason and its statistics."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..planfile import MotionPlan
from .ik import MotionPlanningError


def path_length(waypoints: np.ndarray) -> float:
    """Euclidean joint-space length of the polyline through ``waypoints`` (n, k)."""
    w = np.asarray(waypoints, dtype=np.float64)
    if w.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())


@dataclass
class PlanStats:
    """Timing (seconds) and checker call counts of one query.

    ``state_checks``: OMPL state validity calls; ``motion_checks``: OMPL
    motion validations, ``motion_reused`` those answered by an earlier judgement of the
    same edge in the query, and ``motion_states`` the states the others checked;
    ``sampled_motions``/``sampled_states``: motions a lazy search judged by their states
    every ``SAMPLE_STEP`` (the re-check certifies the path they make) and those states; ``lazy_refused``: 1 when
    the lazy search's path was refused (or none found), ``lazy_recertified``: 1 when the
    answer then came from that search's own path, its edges certified (else the search ran
    again, every edge certified);
    ``direct_states``/``recheck_states``: states checked on the straight line
    and in the final re-check; ``ik_checks``: checks of IK solutions;
    ``endpoint_checks``: start/goal checks.
    """

    total: float = 0.0
    ik: float = 0.0
    direct: float = 0.0
    ompl: float = 0.0
    simplify: float = 0.0
    recheck: float = 0.0
    state_checks: int = 0
    motion_checks: int = 0
    motion_states: int = 0
    motion_reused: int = 0
    sampled_motions: int = 0
    sampled_states: int = 0
    direct_states: int = 0
    recheck_states: int = 0
    ik_checks: int = 0
    ik_attempts: int = 0
    endpoint_checks: int = 0
    waypoints_raw: int = 0
    recheck_failures: int = 0
    lazy_refused: int = 0
    lazy_recertified: int = 0

    @property
    def checker_calls(self) -> int:
        """Every configuration the checker was asked about in this query."""
        return (
            self.state_checks
            + self.motion_states
            + self.sampled_states
            + self.direct_states
            + self.recheck_states
            + self.ik_checks
            + self.endpoint_checks
        )

    def to_dict(self) -> dict[str, float | int]:
        """JSON-ready: times in milliseconds, counts as they are."""
        d: dict[str, float | int] = {
            f"{k}_ms": round(getattr(self, k) * 1e3, 4)
            for k in ("total", "ik", "direct", "ompl", "simplify", "recheck")
        }
        for k in (
            "state_checks",
            "motion_checks",
            "motion_states",
            "motion_reused",
            "sampled_motions",
            "sampled_states",
            "direct_states",
            "recheck_states",
            "ik_checks",
            "ik_attempts",
            "endpoint_checks",
            "waypoints_raw",
            "recheck_failures",
            "lazy_refused",
            "lazy_recertified",
        ):
            d[k] = getattr(self, k)
        d["checker_calls"] = self.checker_calls
        return d


@dataclass
class MotionResult:
    """Outcome of one planning query.

    When ``ok``: ``path`` holds the full configurations ``(n, nq)`` of the
    waypoints (first = start, last = goal), ``motion`` the group waypoints as
    a plan-file motion, ``q_goal`` the goal reached, ``direct`` whether the
    straight line was used (then ``planner`` is ``"direct"``).  When not:
    ``reason`` is one of :data:`FAILURE_REASONS` and ``message`` says what
    failed (``pair`` names a colliding pair where there is one).
    """

    ok: bool
    reason: str | None
    message: str
    planner: str
    direct: bool = False
    path: np.ndarray | None = field(default=None, repr=False)
    motion: MotionPlan | None = field(default=None, repr=False)
    q_goal: np.ndarray | None = field(default=None, repr=False)
    path_length: float = 0.0
    pair: tuple[str, str] | None = None
    stats: PlanStats = field(default_factory=PlanStats)

    @property
    def error(self) -> MotionPlanningError | None:
        """The failure as an exception (None when ok)."""
        if self.ok:
            return None
        assert self.reason is not None
        return MotionPlanningError(self.reason, self.message, self.pair)

    def raise_if_failed(self) -> MotionResult:
        """``self`` when ok; raises the :class:`MotionPlanningError` otherwise."""
        err = self.error
        if err is not None:
            raise err
        return self

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (no waypoints)."""
        return {
            "ok": self.ok,
            "reason": self.reason,
            "message": self.message,
            "planner": self.planner,
            "direct": self.direct,
            "waypoints": 0 if self.path is None else int(self.path.shape[0]),
            "path_length": self.path_length,
            "pair": list(self.pair) if self.pair else None,
            "stats": self.stats.to_dict(),
        }
