"""What a task-motion planning call takes and gives: its options, its result and its counters."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import defaults
from ..planfile.plan import MotionPlan, Plan
from ..trajectory.timeplan import DEFAULT_MAX_STEP

__all__ = ["STATUSES", "TampOptions", "TampResult", "TampStats"]

#: Result statuses: success, or why there is no plan.
STATUSES = ("success", "timeout", "infeasible", "unreachable", "invalid_request")


@dataclass
class TampOptions:
    """Knobs of :func:`plan_tamp`."""

    timeout: float = defaults.TIMEOUT  # s, the whole call
    seed: int = defaults.SEED
    planner: str = defaults.MOTION_PLANNER
    max_horizon: int = defaults.MAX_HORIZON
    motion_timeout: float = defaults.MOTION_TIMEOUT  # s, one motion query
    resolution: float = defaults.CHECK_RESOLUTION  # rad, sampled fallback only (models the certifier cannot bound)
    speed_scale: float = defaults.SPEED_SCALE
    sample_period: float = defaults.SAMPLE_PERIOD  # s, unused (motions are timed at their waypoints)
    max_step: float | None = DEFAULT_MAX_STEP  # rad, largest joint step between returned waypoints
    # True: the SMT task planner (shortest task plans); False: Fast Downward with
    # the learned constraints compiled in (much faster on long plans, not always
    # shortest); None: the SMT planner for small problems (at most
    # fd.AUTO_SMT_ACTIONS ground actions), Fast Downward for larger ones
    optimal: bool | None = None
    # True: bound the motion layer by work, not wall time (OMPL iterations, IK attempts), so
    # that the same request on the same world gives the same plan on any machine load; the
    # timeout still bounds the call (reaching it is a timeout, never a different plan)
    deterministic: bool = False
    # True: where the robot has finger joints, the fingers close on an object before it is
    # grasped and open before it is placed (motions of their own, :mod:`tmkit_planner.semantics.gripper`);
    # False: kinematic grasps only, as in TMKit (the fingers never move)
    gripper_motions: bool = True
    # True: once a task plan refines and passes the check, and the time left pays for it
    # (:func:`tmkit_planner.tamp.improve_deadlines`), ask the task planner for a shorter plan
    # (Fast Downward's anytime search, bounded by the current length) and keep it when it
    # refines too; never with ``deterministic`` (that search is bounded by wall time only) nor
    # with the SMT planner (its plans are the shortest already)
    anytime: bool = True


@dataclass
class TampStats:
    task_time: float = 0.0
    motion_time: float = 0.0
    check_time: float = 0.0
    total_time: float = 0.0
    horizon: int = 0
    candidates: int = 0
    motion_attempts: int = 0
    motion_failures: int = 0
    constraints: int = 0
    cache_hits: int = 0
    improve_attempts: int = 0  # searches for a shorter task plan after the first refined one
    improvements: int = 0  # shorter task plans refined, checked and kept
    # s, those searches (beside the timing of the plan before them, so not in task_time) and the
    # refinements and checks of shorter plans (in motion_time and check_time too)
    improve_time: float = 0.0

    def to_dict(self) -> dict[str, float | int]:
        return dict(self.__dict__)


@dataclass
class TampResult:
    """Outcome of :func:`plan_tamp`; ``status`` is one of :data:`STATUSES`."""

    ok: bool
    status: str
    message: str
    plan: Plan | None = None
    trajectories: dict[int, MotionPlan] = field(default_factory=dict)  # op index -> the timed motion of plan
    task_plan: list[str] = field(default_factory=list)
    learned: list[str] = field(default_factory=list)  # human-readable constraints
    stats: TampStats = field(default_factory=TampStats)
    start_q: np.ndarray | None = None
