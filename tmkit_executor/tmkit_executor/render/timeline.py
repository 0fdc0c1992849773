"""A plan in time exactly as the executor streams it (:func:`plan_timeline`, from its schedule)."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from tmkit_planner.checker import Checker, start_configuration
from tmkit_planner.planfile import Action, Plan
from tmkit_planner.planfile.start import start_header
from tmkit_planner.scene import ConfigurationError, SceneModel, SceneState

from ..stream.build import build_schedule
from ..stream.schedule import DEFAULT_RATE, Schedule, ScheduleError
from .base import (
    RenderError,
    op_where,
)
from .steps import walk_plan


class _SpanPath:
    """The streamed motion of one schedule span, as the joint plots sample it."""

    def __init__(self, span):
        self.span = span
        self.interp = span.interpolation

    @property
    def duration(self) -> float:
        return self.interp.duration

    def sample_uniform(self, dt: float):
        """Samples every ``dt`` s plus every waypoint: (t, q, qd, qdd), t from the motion's start."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"sample period must be positive, got {dt}")
        t0 = self.interp.times[0]
        ts = np.union1d(np.arange(0.0, self.duration, dt), self.interp.times - t0)
        q, qd, qdd = self.interp.sample(ts + t0)
        return ts, q, qd, qdd


@dataclass(frozen=True)
class _Segment:
    step: int
    t0: float
    path: _SpanPath
    indices: np.ndarray
    q_base: np.ndarray

    @property
    def t1(self) -> float:
        return self.t0 + self.path.duration


@dataclass
class StepTimeline:
    """The executed plan in time: its :class:`~tmkit_executor.stream.Schedule` (motions
    back to back one stream period apart, actions and reparents instantaneous at the
    motion boundaries) with the pictures' steps.

    ``step_times[k]`` is when step ``k`` (action ``k``; 0 is the start) begins and
    ``captions[k]`` its caption; ``segments`` the motions as the plots sample them.
    :meth:`sample` gives the full configuration, velocity, scene-graph state and
    current step at any time (:meth:`Schedule.state_at <tmkit_executor.stream.Schedule.state_at>`).
    """

    schedule: Schedule
    segments: list[_Segment]
    step_times: list[float]
    captions: list[str]
    variables: tuple[str, ...] = field(default=())

    @property
    def duration(self) -> float:
        return self.schedule.duration

    def step_at(self, t: float) -> int:
        """Index of the step running at time ``t`` (the latest step begun by ``t``)."""
        return max(bisect.bisect_right(self.step_times, t + 1e-12) - 1, 0)

    def state_at(self, t: float) -> SceneState:
        """Scene-graph state at time ``t`` (reparents at ``t`` included)."""
        return self.schedule.state_at(t).state

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, SceneState, int]:
        """``(q, qd, state, step)`` at time ``t`` (clamped to [0, duration])."""
        st = self.schedule.state_at(t)
        return st.q, st.qd, st.state, self.step_at(st.time)


def plan_timeline(
    scene: SceneModel, plan: Plan, start: object = None, speed_scale: float = 1.0, rate: float = DEFAULT_RATE
) -> StepTimeline:
    """The timeline of ``plan`` as the executor streams it at ``rate`` and ``speed_scale``
    (:func:`tmkit_executor.stream.build_schedule`: timed motions keep their timing,
    untimed ones are timed through their waypoints under the URDF limits).

    Raises :class:`RenderError` like :func:`plan_steps`.
    """
    checker = Checker(scene)
    try:
        q = start_configuration(scene, start)
    except ConfigurationError as e:
        raise RenderError(f"start configuration: {e}") from None
    for _ in walk_plan(scene, plan, q, checker):  # names and reparents, as RenderErrors
        pass
    try:
        sch = build_schedule(scene, plan, rate=rate, start_q=q, speed_scale=speed_scale, checker=checker)
    except ScheduleError as e:
        where = op_where(e.op_index, plan.ops[e.op_index]) if e.op_index is not None else "plan"
        raise RenderError(f"{where}: cannot time the plan: {e.message}") from None
    # step boundaries: each action starts a step; ops before any action form a step of their own,
    # except a leading start header, which belongs to the start
    header = start_header(plan) is not None
    step_of_op: list[int] = []
    step_times = [0.0]
    captions = ["start"]
    step = 0
    n_actions = 0
    first_op_time: dict[int, float] = {}
    for m in sch.motions:
        first_op_time[m.op_index] = sch.time(m.first_tick)
    for ev in sch.events:
        first_op_time.setdefault(ev.op_index, ev.time)
    t_cursor = 0.0
    for i, op in enumerate(plan.ops):
        t_cursor = first_op_time.get(i, t_cursor)
        if isinstance(op, Action):
            n_actions += 1
            step += 1
            step_times.append(t_cursor)
            captions.append(f"{n_actions}. {op.text}" if op.text else f"{n_actions}. (empty action)")
        elif step == 0 and not (header and i == 0):
            step = 1
            step_times.append(t_cursor)
            captions.append("(before the first action)")
        step_of_op.append(step)
    segments = []
    seen_vars: list[str] = []
    for m in sch.motions:
        t0 = sch.time(m.first_tick)
        segments.append(_Segment(step_of_op[m.op_index], t0, _SpanPath(m), m.indices, m.q_base.copy()))
        for v in m.motion.variables:
            if v not in seen_vars:
                seen_vars.append(v)
    order = {n: k for k, n in enumerate(scene.joint_names)}
    return StepTimeline(
        schedule=sch,
        segments=segments,
        step_times=step_times,
        captions=captions,
        variables=tuple(sorted(seen_vars, key=lambda n: order.get(n, 0))),
    )
