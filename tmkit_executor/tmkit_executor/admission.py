"""What the executor is asked to run, and the rules a request passes before anything is scheduled (ROS-free).

An :class:`ExecutionRequest` ("run a plan") carries a plan or plan-file text; :func:`admit`
applies steps 1 and 2 of :mod:`tmkit_executor.execution` and the timing check of step 3: the
request could be read, the text parses, the plan has ops and not too many, the goal's
``speed_scale`` is within the bounds every request has, a leading one-waypoint motion (the
start header) matches where the robot is, the world the plan was made for
(:attr:`ExecutionRequest.world`, or the text's ``tmkit-world`` header:
:mod:`tmkit_planner.scene.assumed`) is the world the executor holds, and timed motions are
valid.  A request that fails is refused with a :class:`Refusal` naming why.
:func:`plan_text_refusal` and :func:`speed_scale_refusal` are the bounds a goal is held to
before it is even converted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tmkit_planner import defaults, planfile
from tmkit_planner.checker.budget import op_lines_over, ops_refusal
from tmkit_planner.planfile import Plan, PlanFileError
from tmkit_planner.planfile.start import StartHeaderMismatch, settle_start_header
from tmkit_planner.scene import SceneModel, SceneState
from tmkit_planner.scene.assumed import read_header, world_mismatches
from tmkit_planner.scene.world import WorldState
from tmkit_planner.trajectory.trajcheck import validate_timed_plan

__all__ = [
    "AdmissionSettings",
    "ExecutionRequest",
    "Refusal",
    "admit",
    "plan_text_refusal",
    "speed_scale_refusal",
]


def speed_scale_refusal(scale: float) -> str | None:
    """Why a goal's ``speed_scale`` is out of bounds (0: the default, else within
    [:data:`~tmkit_planner.defaults.MIN_SPEED_SCALE`, :data:`~tmkit_planner.defaults.MAX_SPEED_SCALE`]), or None."""
    lo, hi = defaults.MIN_SPEED_SCALE, defaults.MAX_SPEED_SCALE
    if scale == 0:
        return None
    if not isinstance(scale, int | float) or not math.isfinite(scale) or not lo <= scale <= hi:
        return f"speed_scale: must be 0 (the default) or in [{lo:g}, {hi:g}], got {scale!r}"
    return None


def plan_text_refusal(text: str, field: str = "plan_file") -> str | None:
    """Why a goal's plan-file text is refused (a NUL character, more than
    :data:`~tmkit_planner.defaults.MAX_PLAN_CHARS` characters, more than
    :data:`~tmkit_planner.defaults.MAX_PLAN_OPS` op lines), or None."""
    at = text.find("\0")
    if at >= 0:
        return f"{field}: contains a NUL character at offset {at}"
    if len(text) > defaults.MAX_PLAN_CHARS:
        return f"{field}: is {len(text)} characters long, more than the maximum of {defaults.MAX_PLAN_CHARS}"
    return op_lines_over(text, field)


@dataclass
class ExecutionRequest:
    """What to execute: a plan (its motions may be timed) or plan-file text."""

    plan: Plan | None = None
    text: str | None = None
    filename: str = "<plan_file>"
    speed_scale: float = 0.0  # 0: the executor's speed_scale setting
    source: str = "goal"
    error: str | None = None  # the request could not be read (refused with this message)
    #: the world the plan was made for (its touched frames); None: read the plan text's
    #: header, and where there is none the reparents are judged by geometry alone
    world: WorldState | None = None


class Refusal(Exception):
    """A plan refused before streaming; the fields go into the report."""

    def __init__(
        self,
        message: str,
        *,
        op_index: int | None = None,
        waypoint_index: int | None = None,
        violations: list[str] | None = None,
    ):
        super().__init__(message)
        self.message = message
        self.op_index = op_index
        self.waypoint_index = waypoint_index
        self.violations = violations


class AdmissionSettings(Protocol):
    """The settings admission reads (:class:`~tmkit_executor.execution.ExecutionSettings` has them)."""

    speed_scale: float
    jump_tolerance: float
    world_position_tolerance: float
    world_angle_tolerance: float


def admit(
    req: ExecutionRequest,
    scene: SceneModel,
    q0: np.ndarray,
    st0: SceneState,
    s: AdmissionSettings,
    world_version: int,
) -> tuple[Plan, float]:
    """The plan to execute from ``q0`` and ``st0`` (start header settled, its world the
    executor's, which is at ``world_version``) and its speed scale; raises :class:`Refusal`."""
    if req.error is not None:
        raise Refusal(req.error)
    plan, world = req.plan, req.world
    if plan is None:
        try:
            plan = planfile.parse_string(req.text or "", filename=req.filename)
            if world is None:
                world = read_header(req.text or "", filename=req.filename)
        except PlanFileError as e:
            extra = f" (and {len(e.errors) - 1} more errors)" if len(e.errors) > 1 else ""
            raise Refusal(f"{e}{extra}", violations=[str(x) for x in e.errors]) from None
    if not plan.ops:
        raise Refusal("the plan has no ops (empty TaskMotionPlan and empty plan_file)")
    too_many = ops_refusal(len(plan.ops), "plan")  # MAX_PLAN_OPS, as CheckPlan's
    if too_many is not None:
        raise Refusal(too_many)
    bad_scale = speed_scale_refusal(req.speed_scale)  # the bounds of every request: [0.001, 1] or 0
    if bad_scale is not None:
        raise Refusal(bad_scale)
    speed = req.speed_scale if req.speed_scale else float(s.speed_scale)
    # a leading one-waypoint motion is the plan's start header: where the robot must already be
    try:
        at = dict(zip(scene.joint_names, q0.tolist(), strict=True))
        plan = settle_start_header(plan, at, float(s.jump_tolerance))
    except StartHeaderMismatch as e:
        raise Refusal(str(e), op_index=0, waypoint_index=0) from None
    if world is not None:
        off = world_mismatches(world, scene, st0, float(s.world_position_tolerance), float(s.world_angle_tolerance))
        if off:
            made = f"world version {world.version}" if world.version else "the scene file's start"
            raise Refusal(
                f"the plan was made for another world ({made}; this executor holds world version "
                f"{world_version}): {'; '.join(off)}",
                violations=off,
            )
    # timed motions: finite, increasing, bounded times, velocities within the limits
    bad = validate_timed_plan(scene, plan)
    if bad is not None:
        raise Refusal(bad.message, op_index=bad.op_index, waypoint_index=bad.waypoint_index)
    return plan, speed
