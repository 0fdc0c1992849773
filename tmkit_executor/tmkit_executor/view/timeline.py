"""Offline playback: a plan file or a recorded bag as a :class:`Playback` (ROS-free).

A timeline is a :class:`~tmkit_executor.stream.Schedule` played tick by tick:

* :func:`timeline_from_schedule` -- the schedule the executor would stream
  (:func:`tmkit_executor.stream.build_schedule`: same rate, same timing, same
  scene states), lazily: its states are computed as they are shown.
* :func:`timeline_from_bag` -- the states and events an executor did stream,
  as recorded (:meth:`Schedule.from_execution
  <tmkit_executor.stream.Schedule.from_execution>`: header stamps; reparents
  keep the frame's world pose at the state they follow, as the executor
  computes them), with the check reports as published.

A :class:`Player` drives a :class:`~.model.ViewModel` along a timeline: seek
to a time, play and pause at a speed.
"""

from __future__ import annotations

import itertools
import math
import os
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from tmkit_planner.checker import Checker
from tmkit_planner.scene import SceneModel, SceneState

from ..bag.execution import read_execution, stamp_ns
from ..bag.reader import read_decoded
from ..stream import Schedule, ScheduleError
from .model import MAX_PATH_POINTS, ViewError, ViewModel, ee_paths

__all__ = ["CheckMark", "Playback", "Player", "timeline_from_bag", "timeline_from_schedule"]


@dataclass(frozen=True)
class CheckMark:
    """A check report at ``time`` (s from the timeline start)."""

    time: float
    ok: bool
    violations: tuple[str, ...]


@dataclass
class Playback:
    """A :class:`~tmkit_executor.stream.Schedule` as the view plays it: the tick at or before a
    time, with the end-effector ``paths`` drawn, the check reports and where it came from.

    The per-tick columns (``times``, ``positions``, ``state_index``, ``op_index``,
    ``actions``) are the schedule's own: lazy for a plan (nothing is materialised
    per tick), the recorded arrays for a bag.
    """

    schedule: Schedule
    paths: tuple[np.ndarray, ...]
    checks: list[CheckMark] = field(default_factory=list)
    source: str = ""

    def __post_init__(self) -> None:
        self.actions = _Actions(self.schedule)

    def __len__(self) -> int:
        return len(self.schedule)

    @property
    def times(self):
        return self.schedule.times

    @property
    def positions(self):
        return self.schedule.positions

    @property
    def states(self) -> list[SceneState]:
        return self.schedule.states

    @property
    def state_index(self):
        return self.schedule.state_index

    @property
    def op_index(self):
        return self.schedule.op_index

    @property
    def n_ops(self) -> int:
        return self.schedule.n_ops

    @property
    def duration(self) -> float:
        return self.schedule.duration

    def index_at(self, t: float) -> int:
        """The last sample at or before ``t`` (the first one before the start)."""
        return self.schedule.tick_at(t)

    def check_at(self, t: float) -> CheckMark | None:
        last = None
        for c in self.checks:
            if c.time > t + 1e-9:
                break
            last = c
        return last

    def apply(self, model: ViewModel, t: float) -> int:
        """Show the state at time ``t`` in ``model``; returns the sample index."""
        k = self.index_at(t)
        sch = self.schedule
        model.set_state(sch.positions[k], sch.states[int(sch.state_index[k])])
        d = self.duration
        model.set_progress(1.0 if d <= 0 else min(1.0, max(0.0, t / d)), int(sch.op_index[k]), sch.action_at_tick(k))
        c = self.check_at(t)
        if c is None:
            model.set_check(True, [])
        else:
            model.set_check(c.ok, list(c.violations))
        return k


class _Actions:
    """The action shown at each tick of a schedule, computed on access."""

    def __init__(self, schedule: Schedule):
        self._s = schedule

    def __len__(self) -> int:
        return len(self._s)

    def __getitem__(self, k: int) -> str:
        n = len(self._s)
        k = int(k) + (n if k < 0 else 0)
        if not 0 <= k < n:
            raise IndexError(f"tick {k} out of range 0..{n - 1}")
        return self._s.action_at_tick(k)

    def __iter__(self):
        for k in range(len(self._s)):
            yield self._s.action_at_tick(k)


def timeline_from_schedule(scene: SceneModel, schedule: Schedule, source: str = "") -> Playback:
    """The ticks of ``schedule`` (what the executor streams for it) as a timeline."""
    if len(schedule) == 0:
        raise ViewError(f"{source or 'the plan'}: no motion to play (the plan has no waypoints)")
    return Playback(schedule=schedule, paths=ee_paths(scene, schedule), source=source)


def timeline_from_bag(scene: SceneModel, path: str | os.PathLike[str], namespace: str = "") -> Playback:
    """The execution recorded in the rosbag2 directory ``path`` (topics under ``namespace``):
    :meth:`Schedule.from_execution <tmkit_executor.stream.Schedule.from_execution>` of what
    :func:`~tmkit_executor.bag.read_execution` reads, with the check reports as published."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    jt, at, rt, ct = f"{ns}/joint_states", f"{ns}/tmkit/action", f"{ns}/tmkit/reparent", f"{ns}/tmkit/check"
    ex = read_execution(path, joint_topic=jt, action_topic=at, reparent_topic=rt)
    if ex.samples is None or len(ex.samples.times) == 0:
        raise ViewError(f"{path}: no {jt} messages to play")
    unknown = [n for n in ex.samples.names if n not in scene.joint_names]
    if unknown:
        raise ViewError(
            f"{path}: {jt} names joints that scene {scene.name} does not have "
            f"({', '.join(unknown)}); pass the scene the bag was recorded with (--scene)"
        )
    checker = Checker(scene)
    try:
        sch = Schedule.from_execution(scene, ex, checker)
    except ScheduleError as e:
        raise ViewError(f"{path}: {e}") from None
    t0 = int(min(ex.samples.times.min(), min((e.time_ns for e in ex.events), default=ex.samples.times.min())))
    checks: list[CheckMark] = []
    for m, r in read_decoded(path, [ct]):
        stamp = stamp_ns(r.header)
        when = stamp if (stamp > 0 and ex.used_stamps) else m.timestamp_ns
        checks.append(CheckMark(max(0.0, (when - t0) * 1e-9), bool(r.ok), tuple(r.violations)))
    checks.sort(key=lambda c: c.time)
    return Playback(schedule=sch, paths=_recorded_paths(scene, sch, checker), checks=checks, source=str(path))


def _recorded_paths(scene: SceneModel, sch: Schedule, checker: Checker) -> tuple[np.ndarray, ...]:
    """End-effector paths of a recorded run: one per stretch between events in which the robot moves."""
    n = len(sch)
    q = sch.recorded.positions
    bounds = sorted({0, n} | {e.tick for e in sch.events if e.tick < n})
    fid = scene.robot_frame_id(scene.end_effector)
    paths = []
    for a, b in itertools.pairwise(bounds):
        if b - a < 2 or np.ptp(q[a:b], axis=0).max() < 1e-9:
            continue
        step = max(1, math.ceil((b - a) / MAX_PATH_POINTS))
        idx = list(range(a, b, step))
        if idx[-1] != b - 1:
            idx.append(b - 1)
        pts = np.empty((len(idx), 3))
        for i, k in enumerate(idx):
            pin.framesForwardKinematics(scene.model, checker.data, q[k])
            pts[i] = checker.data.oMf[fid].translation
        paths.append(pts)
    return tuple(paths)


class Player:
    """Plays ``timeline`` into ``model``: :meth:`seek`, :meth:`play`, :meth:`pause`, ``speed``, ``loop``."""

    def __init__(self, timeline: Playback, model: ViewModel, on_time=None, fps: float = 60.0):
        self.timeline = timeline
        self.model = model
        self.speed = 1.0
        self.loop = False
        self.time = 0.0
        self.on_time = on_time  # called with the time after each automatic step
        self._playing = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._period = 1.0 / fps
        self._thread = threading.Thread(target=self._run, name="tmkit-view-player", daemon=True)
        self._thread.start()
        self.seek(0.0)

    @property
    def playing(self) -> bool:
        return self._playing.is_set()

    def seek(self, t: float) -> None:
        with self._lock:
            self.time = min(max(0.0, float(t)), self.timeline.duration)
            self.timeline.apply(self.model, self.time)

    def play(self) -> None:
        if self.time >= self.timeline.duration:
            self.seek(0.0)
        self._playing.set()

    def pause(self) -> None:
        self._playing.clear()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            if not self._playing.wait(0.1):
                last = time.monotonic()
                continue
            now = time.monotonic()
            dt, last = now - last, now
            t = self.time + dt * self.speed
            if t >= self.timeline.duration:
                if self.loop:
                    t = 0.0
                else:
                    t = self.timeline.duration
                    self._playing.clear()
            self.seek(t)
            if self.on_time is not None:
                self.on_time(self.time)
            self._stop.wait(self._period)

    def close(self) -> None:
        self._stop.set()
        self._playing.set()
        self._thread.join(timeout=2)
