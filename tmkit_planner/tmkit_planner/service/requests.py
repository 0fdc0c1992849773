"""What the planning service takes and gives: requests and answers (plain data, light to import)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the workers import this before their environment is set: no heavy imports
    from ..planfile.plan import Plan
    from ..scene import SceneModel
    from ..scene.world import WorldState
    from ..tamp import TampResult

__all__ = ["CheckAnswer", "PlanAnswer", "TaskRequest"]


@dataclass
class TaskRequest:
    """A request to plan a goal (or a problem) on a scene, from a start or a world."""

    domain: str = ""
    problem: str = ""
    goal: str = ""
    scene: str = ""
    start: Mapping[str, float] = field(default_factory=dict)  # joint name -> position
    timeout: float = 0.0
    seed: int = -1
    world: WorldState | None = None  # start world; None: the scene file's start
    deterministic: bool = False  # bound planning by work, not wall time (also on when the service's options say so)


@dataclass
class PlanAnswer:
    success: bool
    status: str
    message: str
    plan_file: str = ""  # the plan-file text: a start header (where the plan starts), then the ops
    result: TampResult | None = None  # result.plan: the ops alone (what TaskMotionPlan carries)
    file_plan: Plan | None = None  # what plan_file holds: the start header, then result.plan's ops
    scene: SceneModel | None = None
    planning_time: float = 0.0
    statistics: dict[str, str] = field(default_factory=dict)
    world_version: int = 0  # version of the start world (0: the scene file's start)
    assumed_world: WorldState | None = None  # the frames the plan touches, as it assumes them
    header: str = ""  # plan_file's leading comment lines (without '#'), the assumed world's included


@dataclass
class CheckAnswer:
    ok: bool
    message: str
    report: Any = None  # checker.PlanCheckReport
