"""The one plan walker: the robot configuration and scene state before and after each op.

Checking, execution scheduling, timing and the pictures all walk a plan the same
way; :func:`walk` is that walk.  Reparents are applied here (with
:meth:`Checker.reparent`, so a frame keeps its world pose) and judged by geometry
(:func:`.reparents.judge_reparent`: a grasp only where the object is in the hand, a
release only where it ends supported), a motion moves the joints it names to its last
waypoint (mimic joints follow their masters, other joints hold), and actions change
nothing but the current action text.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..planfile.plan import Action, MotionPlan, Op, Plan, Reparent
from ..scene import ConfigurationError, ReparentError, SceneModel, SceneState
from .core import Checker
from .reparents import judge_reparent

__all__ = ["WalkError", "WalkStep", "walk", "walk_list"]


class WalkError(ValueError):
    """A plan cannot be walked; ``op_index`` names the op.

    ``error`` is the underlying :class:`ReparentError` or
    :class:`ConfigurationError` (its text without the ``op N:`` prefix), when
    there is one.
    """

    def __init__(self, op_index: int, message: str, error: Exception | None = None):
        self.op_index = op_index
        self.message = message
        self.error = error
        super().__init__(f"op {op_index}: {message}")


@dataclass(frozen=True)
class WalkStep:
    """One op with the world around it.

    ``q_before``/``q_after``: full configurations (scene order);
    ``state_before``/``state_after``: scene states; ``action``: text of the
    action being carried out (the last action op at or before this op, ``""``
    before any), ``action_index`` its op index (None before any);
    ``indices``: for a motion, the configuration indices of its variables.
    """

    index: int
    op: Op
    q_before: np.ndarray
    state_before: SceneState
    q_after: np.ndarray
    state_after: SceneState
    action: str
    action_index: int | None
    indices: np.ndarray | None = None

    def motion_states(self, scene: SceneModel, waypoints: np.ndarray | None = None) -> np.ndarray:
        """Full configurations ``(n, nq)`` of a motion's waypoints (or of ``waypoints`` given
        over the motion's variables), from ``q_before``."""
        assert isinstance(self.op, MotionPlan)
        w = self.op.waypoints if waypoints is None else waypoints
        return scene.motion_states(self.op.variables, w, self.q_before)


def walk(
    scene: SceneModel,
    plan: Plan,
    start_q: np.ndarray | None = None,
    start_state: SceneState | None = None,
    checker=None,
    judge: bool = True,
) -> Iterator[WalkStep]:
    """Yield a :class:`WalkStep` per op of ``plan`` from ``start_q``/``start_state``
    (default: the scene's start and initial state).

    Raises :class:`WalkError` naming the op for variables the robot does not
    have, for reparents of unknown or fixed frames and (``judge``, the default)
    for reparents the geometry refuses: a grasp from afar, a release in mid-air
    (``error`` is then the :class:`~.reparents.ReparentJudgement`'s message).
    ``checker`` (a :class:`~tmkit_planner.checker.Checker` of ``scene``) computes
    reparent poses and distances; a new one is made if needed.
    """
    q = scene.start_q.copy() if start_q is None else scene.check_q(start_q).copy()
    st = scene.initial_state if start_state is None else start_state
    action = ""
    action_index: int | None = None
    for i, op in enumerate(plan.ops):
        if isinstance(op, Action):
            action, action_index = op.text, i
            yield WalkStep(i, op, q, st, q, st, action, action_index)
        elif isinstance(op, Reparent):
            if checker is None:
                checker = Checker(scene)
            try:
                new = checker.reparent(st, q, op.frame, op.new_parent)
            except ReparentError as e:
                raise WalkError(i, str(e), e) from None
            if judge:
                bad = judge_reparent(checker, q, st, new, op.frame, op.new_parent)
                if bad is not None:
                    raise WalkError(i, bad.message, ReparentError(bad.message)) from None
            yield WalkStep(i, op, q, st, q, new, action, action_index)
            st = new
        elif isinstance(op, MotionPlan):
            try:
                idx = scene.variable_indices(op.variables)
            except ConfigurationError as e:
                raise WalkError(i, f"motion: {e}", e) from None
            after = scene.motion_states(op.variables, op.waypoints[-1:], q)[0]
            yield WalkStep(i, op, q, st, after, st, action, action_index, idx)
            q = after
        else:  # pragma: no cover - Plan validates its ops
            raise WalkError(i, f"unknown op {op!r}")


def walk_list(*args, **kwargs) -> list[WalkStep]:
    """:func:`walk` as a list."""
    return list(walk(*args, **kwargs))
