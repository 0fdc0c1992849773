"""The monitor's checks of one received state, as a list of rules (ROS-free).

A rule is a small object with a ``name`` and a ``check(step)`` that returns the
violations of a :class:`StateStep` (empty: it passes).  The monitor runs its list
(:attr:`Monitor.rules <tmkit_executor.monitoring.Monitor.rules>`, built by
:func:`default_rules`) in order for every state it checks; the first rule that finds
violations judges the state invalid and names them, and the later rules are not run.

* :class:`StepRule`: non-finite values, and the joint velocities implied by the step
  from the last checked state (URDF limits times ``velocity_tolerance``).
* :class:`StateRule`: joint limits and collisions at the state (:meth:`Checker.is_valid`,
  then :meth:`Checker.check` to name the violation).
* :class:`MotionRule`: the motion between the last checked state and this one.  Between
  two received states the robot may have moved any way the joint velocity and
  acceleration limits (times ``velocity_tolerance`` and ``acceleration_tolerance``) allow:
  such a motion stays in a tube around the straight line between the states (at most
  ``a dt^2/8`` per joint off it, :func:`~tmkit_planner.checker.certify.gap_tube`).  The step
  is *certified* when that tube is proven clear (:meth:`MotionCertifier.certify_gap`).  A
  step whose tube cannot be proven clear is not a collision: its straight line is
  certified instead, and the step is counted as uncertified (``MonitorStats.uncertified_gaps``,
  one warning per run of them).  A collision on the straight line is a violation.  Where
  three consecutive states imply an acceleration above the limits (the tube's assumption
  does not hold there, :func:`accelerates`), the step is bounded by the velocity limits
  alone and counted (``MonitorStats.acceleration_exceeded``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from tmkit_planner.checker import Checker, MotionCertifier
from tmkit_planner.scene import SceneState
from tmkit_planner.trajectory.trajcheck import step_violations

from .stats import MonitorStats

__all__ = [
    "NO_VIOLATION_NAMED",
    "Log",
    "MotionRule",
    "Rule",
    "StateRule",
    "StateStep",
    "StepRule",
    "accelerates",
    "pose_difference",
]

#: What an invalid state is called when the full check names nothing.
NO_VIOLATION_NAMED = "invalid state (no violation named on re-check)"


@dataclass(frozen=True, eq=False)
class StateStep:
    """One state to judge: the configuration ``q`` (full, in the scene's order) in the scene
    state ``state`` at ``stamp_ns``, and the step to it from the last checked state ``prev``
    ((stamp, q, state); None for the first state of a stream).  ``accel``: the last three
    states imply accelerations within the limits; ``gap``: the step's certificate, when
    known (a span's)."""

    q: np.ndarray
    state: SceneState
    stamp_ns: int
    prev: tuple[int, np.ndarray, SceneState] | None
    accel: bool = True
    gap: object | None = None

    @property
    def dt(self) -> float:
        """Seconds from the last checked state (0 for the first)."""
        return 0.0 if self.prev is None else (self.stamp_ns - self.prev[0]) * 1e-9


class Rule(Protocol):
    """One check of every state the monitor judges."""

    name: str

    def check(self, step: StateStep) -> Sequence[str]:
        """The violations of ``step`` (empty: it passes)."""
        ...


class Log(Protocol):
    """Where a rule logs (the monitor's output)."""

    def log(self, level: str, text: str) -> None: ...


def accelerates(
    q: np.ndarray, stamp_ns: int, p1: tuple[int, np.ndarray] | None, p2: tuple[int, np.ndarray] | None, alim
) -> bool:
    """Whether the states ``p2``, ``p1`` ((stamp, q), the last two checked) and ``q`` at
    ``stamp_ns`` imply an acceleration within ``alim`` (the second divided difference is the
    acceleration somewhere between them); True when there are not three."""
    if p1 is None or p2 is None:
        return True
    t0, t1 = (p1[0] - p2[0]) * 1e-9, (stamp_ns - p1[0]) * 1e-9
    if not (t0 > 0 and t1 > 0):
        return True
    acc = 2.0 * ((q - p1[1]) / t1 - (p1[1] - p2[1]) / t0) / (t0 + t1)
    return bool((np.abs(acc) <= alim).all())


def pose_difference(
    frame: str, new_parent: str, pose: Sequence[float], new: SceneState, tolerance: float
) -> str | None:
    """What is wrong with a reparent's ``pose`` (x, y, z, qx, qy, qz, qw) of ``frame`` in its
    new parent, as its sender computed it, against the monitor's own scene state ``new``
    after the reparent (None: within ``tolerance``, m / rad)."""
    x, y, z, qx, qy, qz, qw = pose
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not 0.9 < norm < 1.1:
        return f"reparent {frame} -> {new_parent}: the message's orientation quaternion has norm {norm:.4g}, not 1"
    # every pose is a pose: the identity (the message default) is compared like any other
    theirs = pin.XYZQUATToSE3(np.array([x, y, z, qx / norm, qy / norm, qz / norm, qw / norm]))
    err = pin.log6(new.pose(frame).inverse() * theirs).vector
    if np.abs(err).max() > tolerance:
        return (
            f"reparent {frame} -> {new_parent}: the message's pose differs from the monitor's "
            f"scene graph by {np.abs(err[:3]).max():.4g} m / {np.abs(err[3:]).max():.4g} rad"
        )
    return None


class StepRule:
    """Non-finite values, and the velocities the step from the last checked state implies."""

    name = "step"

    def __init__(self, joint_names: Sequence[str], velocity_limits: np.ndarray, velocity_tolerance: float):
        self.joint_names = tuple(joint_names)
        self.velocity_limits = velocity_limits
        self.velocity_tolerance = float(velocity_tolerance)

    def check(self, step: StateStep) -> Sequence[str]:
        prev = step.prev
        return step_violations(
            self.joint_names,
            None if prev is None else prev[1],
            step.q,
            step.dt,
            self.velocity_limits,
            self.velocity_tolerance,
        )


class StateRule:
    """Joint limits and collisions at the state."""

    name = "state"

    def __init__(self, checker: Checker):
        self.checker = checker

    def check(self, step: StateStep) -> Sequence[str]:
        if self.checker.is_valid(step.q, step.state):
            return []
        return self.checker.check(step.q, step.state).violations or [NO_VIOLATION_NAMED]


class MotionRule:
    """The motion from the last checked state (in the same scene state, elsewhere): certified
    for any motion within the velocity limits ``vmax`` and (where the states allow) the
    acceleration limits ``alim``, else its straight line (see the module docstring).
    ``certifier`` None (a model the certifier cannot bound): the straight line sampled at
    ``resolution``.  ``time_of(stamp_ns)``: the time of a stamp in the monitor's reports."""

    name = "motion"

    def __init__(
        self,
        checker: Checker,
        certifier: MotionCertifier | None,
        resolution: float,
        vmax: np.ndarray,
        alim: np.ndarray,
        stats: MonitorStats,
        out: Log,
        time_of: Callable[[int], float],
    ):
        self.checker = checker
        self.certifier = certifier
        self.resolution = float(resolution)
        self.vmax = vmax
        self.alim = alim
        self.stats = stats
        self.out = out
        self.time_of = time_of
        self._in_gap = False  # in a run of uncertified steps (warned once per run)

    def check(self, step: StateStep) -> Sequence[str]:
        prev, q, st = step.prev, step.q, step.state
        if prev is None or prev[2] is not st or not np.isfinite(prev[1]).all() or np.array_equal(prev[1], q):
            return []  # no motion to judge: a new stream, a new scene state, or the robot still
        if not step.accel and step.gap is None:
            self.stats.acceleration_exceeded += 1
        ok, line = self._between(prev[1], q, step.dt, st, step.stamp_ns, step.gap, step.accel)
        if ok:
            return []
        sc = self.checker.check(q, st)  # the state's own violations, when the full check finds any, name it
        if sc.ok and line:
            return [line]
        return sc.violations or [NO_VIOLATION_NAMED]

    def _between(
        self, q1: np.ndarray, q2: np.ndarray, dt: float, st: SceneState, stamp_ns: int, gap, accel: bool
    ) -> tuple[bool, str]:
        """Whether the step from ``q1`` to ``q2`` (``dt`` s) passes: certified, or uncertified
        with a clear straight line (counted); else the straight line's violation ("" unnamed)."""
        cert = self.certifier
        if cert is None:  # a model the certifier cannot bound: the sampled line
            res = self.resolution
            return (
                float(np.max(np.abs(q2 - q1))) <= res or self.checker.check_path(np.stack([q1, q2]), resolution=res).ok
            ), ""
        if gap is None and dt > 0:
            gap = cert.certify_gap(q1, q2, dt, self.vmax, st, self.alim if accel else None)
        if gap is not None and gap.certified:
            self._in_gap = False
            return True, ""
        line = cert.certify_path(np.stack([q1, q2]), st)
        if not line.ok:
            return False, f"between states: {line.violation}"
        self.stats.uncertified_gaps += 1
        if not self._in_gap:
            self._in_gap = True
            self.stats.gap_episodes += 1
            pairs = "" if gap is None else ", ".join(f"{a} <-> {b}" for a, b in gap.pairs[:3])
            tube = "" if gap is None or not gap.tube else f", the limits' tube reaches {gap.tube * 1e3:.3g} mm"
            need = (
                ""
                if gap is None or gap.needed_dt is None
                else f" (velocity limits alone: certifiable up to {gap.needed_dt * 1e3:.3g} ms{tube})"
            )
            self.out.log(
                "warning",
                f"uncertified gap at t = {self.time_of(stamp_ns):.4f} s: {dt * 1e3:.3g} ms between states is too "
                f"long to prove no collision near {pairs}{need}; its straight line is collision-free "
                "(reported once per run)",
            )
        return True, ""
