"""The scene after each action of a plan (:func:`plan_steps`), from the one plan walker."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from tmkit_planner.checker import Checker, start_configuration
from tmkit_planner.checker.walk import WalkError, walk
from tmkit_planner.planfile import Action, MotionPlan, Plan, Reparent
from tmkit_planner.planfile.start import start_header
from tmkit_planner.scene import ConfigurationError, SceneModel, SceneState

from .base import (
    RenderError,
    op_where,
)


@dataclass(frozen=True)
class Step:
    """The scene after one action of a plan (``index`` 0 is the start).

    ``caption`` is ``"N. ACTION"`` (``"start"`` for index 0), ``q``/``state``
    the configuration and scene-graph state once the action's motions and
    reparents are done, ``q_before``/``state_before`` those before it,
    ``moved`` the environment frames the action moved (reparented, else
    moveable frames its text names) and ``motions`` the full configurations
    ``(n, nq)`` of the action's motions, concatenated (empty for none).
    """

    index: int
    caption: str
    action: str | None
    q: np.ndarray
    state: SceneState
    q_before: np.ndarray
    state_before: SceneState
    moved: tuple[str, ...]
    motions: np.ndarray


def _named_moveables(scene: SceneModel, text: str) -> list[str]:
    out: list[str] = []
    for word in re.split(r"[\s(),]+", text):
        f = scene.frames.get(word)
        if f is not None and f.moveable and word not in out:
            out.append(word)
    return out


def walk_plan(scene: SceneModel, plan: Plan, q: np.ndarray, checker: Checker):
    """The one plan walker (:func:`tmkit_planner.checker.walk.walk`), errors as RenderErrors."""
    try:
        yield from walk(scene, plan, q, scene.initial_state, checker, judge=False)  # a picture shows any plan
    except WalkError as e:
        op = plan.ops[e.op_index]
        msg = e.message[len("motion: ") :] if e.message.startswith("motion: ") else e.message
        raise RenderError(f"{op_where(e.op_index, op)}: {msg}") from None


def plan_steps(scene: SceneModel, plan: Plan, start: object = None) -> list[Step]:
    """Walk ``plan`` from ``start`` (see :func:`~tmkit_planner.checker.start_configuration`)
    and return the start plus one :class:`Step` per action.

    A leading start header is the start, not a step of its own.  Other ops
    before the first action (rare) form a step captioned
    ``"(before the first action)"``.  Raises :class:`RenderError` for
    variables not in the robot and for invalid reparents.
    """
    checker = Checker(scene)
    try:
        q = start_configuration(scene, start)
    except ConfigurationError as e:
        raise RenderError(f"start configuration: {e}") from None
    state = scene.initial_state
    empty = np.zeros((0, scene.nq))
    steps: list[Step] = [Step(0, "start", None, q.copy(), state, q.copy(), state, (), empty)]
    n_actions = 0
    cur: dict | None = None

    def close() -> None:
        if cur is None:
            return
        moved = cur["moved"]
        if cur["text"] is not None and not moved:
            moved = _named_moveables(scene, cur["text"])
        steps.append(
            Step(
                index=len(steps),
                caption=cur["caption"],
                action=cur["text"],
                q=cur["q"].copy(),
                state=cur["state"],
                q_before=cur["q0"],
                state_before=cur["s0"],
                moved=tuple(moved),
                motions=np.concatenate(cur["qs"]) if cur["qs"] else empty,
            )
        )

    header = start_header(plan) is not None
    for st in walk_plan(scene, plan, q, checker):
        op = st.op
        if header and st.index == 0:  # the start header: where the start panel already is
            continue
        if isinstance(op, Action) or cur is None:
            close()
            if isinstance(op, Action):
                n_actions += 1
                caption = f"{n_actions}. {op.text}" if op.text else f"{n_actions}. (empty action)"
                text = op.text
            else:
                caption, text = "(before the first action)", None
            cur = {
                "caption": caption,
                "text": text,
                "q0": st.q_before.copy(),
                "s0": st.state_before,
                "moved": [],
                "qs": [],
                "q": st.q_before,
                "state": st.state_before,
            }
        if isinstance(op, MotionPlan):
            cur["qs"].append(st.motion_states(scene))
        elif isinstance(op, Reparent) and op.frame not in cur["moved"]:
            cur["moved"].append(op.frame)
        cur["q"], cur["state"] = st.q_after, st.state_after
    close()
    return steps
