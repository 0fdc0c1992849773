"""Offline playback: a plan file or a recorded bag as a :class:`Timeline` (ROS-free).

* :func:`timeline_from_schedule` -- the schedule the executor would stream
  (:func:`tmkit_executor.stream.build_schedule`: same rate, same timing, same
  scene states), tick by tick.
* :func:`timeline_from_bag` -- the states and events an executor did stream,
  as recorded (header stamps; reparents keep the frame's world pose at the
  state they follow, as the executor computes them; check reports as
  published).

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

from ..bag.execution import ACTION_FAILED, ACTION_STARTED, read_execution, stamp_ns
from ..bag.reader import read_decoded
from ..stream import Schedule
from .model import MAX_PATH_POINTS, ViewError, ViewModel, ee_paths

__all__ = ["CheckMark", "Player", "Timeline", "timeline_from_bag", "timeline_from_schedule"]


@dataclass(frozen=True)
class CheckMark:
    """A check report at ``time`` (s from the timeline start)."""

    time: float
    ok: bool
    violations: tuple[str, ...]


@dataclass
class Timeline:
    """Robot states at ``times`` (s from the start, non-decreasing) with their scene states, actions and checks."""

    times: np.ndarray
    positions: np.ndarray  # (n, nq), scene joint order
    states: list[SceneState]
    state_index: np.ndarray
    op_index: np.ndarray
    actions: list[str]  # per sample
    paths: tuple[np.ndarray, ...]
    n_ops: int
    checks: list[CheckMark] = field(default_factory=list)
    source: str = ""

    def __len__(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self) else 0.0

    def index_at(self, t: float) -> int:
        """The last sample at or before ``t`` (the first one before the start)."""
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(k, 0), len(self) - 1)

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
        model.set_state(self.positions[k], self.states[int(self.state_index[k])])
        d = self.duration
        model.set_progress(1.0 if d <= 0 else min(1.0, max(0.0, t / d)), int(self.op_index[k]), self.actions[k])
        c = self.check_at(t)
        if c is None:
            model.set_check(True, [])
        else:
            model.set_check(c.ok, list(c.violations))
        return k


def timeline_from_schedule(scene: SceneModel, schedule: Schedule, source: str = "") -> Timeline:
    """The ticks of ``schedule`` (what the executor streams for it) as a timeline."""
    n = len(schedule)
    if n == 0:
        raise ViewError(f"{source or 'the plan'}: no motion to play (the plan has no waypoints)")
    op_index = np.asarray(schedule.op_index)
    actions = [schedule.action_of_op(int(i)) for i in op_index]
    return Timeline(
        times=np.arange(n, dtype=np.float64) / schedule.rate,
        positions=np.asarray(schedule.positions),
        states=list(schedule.states),
        state_index=np.asarray(schedule.state_index),
        op_index=op_index,
        actions=actions,
        paths=ee_paths(scene, schedule),
        n_ops=schedule.n_ops,
        source=source,
    )


def timeline_from_bag(scene: SceneModel, path: str | os.PathLike[str], namespace: str = "") -> Timeline:
    """The execution recorded in the rosbag2 directory ``path`` (topics under ``namespace``)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    jt, at, rt, ct = f"{ns}/joint_states", f"{ns}/tmkit/action", f"{ns}/tmkit/reparent", f"{ns}/tmkit/check"
    ex = read_execution(path, joint_topic=jt, action_topic=at, reparent_topic=rt)
    if ex.samples is None or len(ex.samples.times) == 0:
        raise ViewError(f"{path}: no {jt} messages to play")
    s = ex.samples
    unknown = [n for n in s.names if n not in scene.joint_names]
    if unknown:
        raise ViewError(
            f"{path}: {jt} names joints that scene {scene.name} does not have "
            f"({', '.join(unknown)}); pass the scene the bag was recorded with (--scene)"
        )
    cols = np.array([scene.joint_index(n) for n in s.names], dtype=np.intp)
    q = np.repeat(scene.start_q[None, :], len(s.times), axis=0)
    q[:, cols] = s.positions
    if scene.mimics:
        for k in range(len(q)):
            q[k] = scene.apply_mimics(q[k], given=cols.tolist())
    order = np.argsort(s.times, kind="stable")
    times_ns = np.asarray(s.times)[order]
    q = q[order]
    events = sorted(ex.events, key=lambda e: e.time_ns)
    t0 = int(min(times_ns[0], events[0].time_ns if events else times_ns[0]))
    checks: list[CheckMark] = []
    for m, r in read_decoded(path, [ct]):
        stamp = stamp_ns(r.header)
        when = stamp if (stamp > 0 and ex.used_stamps) else m.timestamp_ns
        checks.append(CheckMark(max(0.0, (when - t0) * 1e-9), bool(r.ok), tuple(r.violations)))
    checks.sort(key=lambda c: c.time)

    checker = Checker(scene)
    n = len(times_ns)
    state = scene.initial_state
    states = [state]
    state_index = np.zeros(n, dtype=np.int32)
    op_index = np.zeros(n, dtype=np.int32)
    actions = [""] * n
    action, op = "", 0
    bounds = [0]
    ei = 0
    for k in range(n):
        # an event is stamped with the state it follows: apply it before the next state
        # (events at the very first stamp come before the first state)
        while ei < len(events) and (events[ei].time_ns < times_ns[k] or (k == 0 and events[ei].time_ns <= times_ns[0])):
            e = events[ei]
            ei += 1
            prev = max(k - 1, 0)
            if e.kind == "reparent":
                try:
                    state = checker.reparent(state, q[prev], e.frame, e.new_parent)
                except ValueError as err:
                    raise ViewError(f"{path}: reparent of op {e.op_index}: {err}") from None
                states.append(state)
            elif e.status == ACTION_STARTED:
                action = e.text
            elif e.status == ACTION_FAILED:
                action = f"{e.text} (failed)"
            op = max(op, e.op_index)
            if bounds[-1] != k:
                bounds.append(k)
        state_index[k] = len(states) - 1
        op_index[k] = op
        actions[k] = action
    n_ops = max([e.op_index for e in events] + [0]) + 1
    bounds.append(n)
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
    return Timeline(
        times=(times_ns - t0) * 1e-9,
        positions=q,
        states=states,
        state_index=state_index,
        op_index=op_index,
        actions=actions,
        paths=tuple(paths),
        n_ops=n_ops,
        checks=checks,
        source=str(path),
    )


class Player:
    """Plays ``timeline`` into ``model``: :meth:`seek`, :meth:`play`, :meth:`pause`, ``speed``, ``loop``."""

    def __init__(self, timeline: Timeline, model: ViewModel, on_time=None, fps: float = 60.0):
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
