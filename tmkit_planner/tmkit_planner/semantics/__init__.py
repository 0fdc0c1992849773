"""Domain semantics: the bridge between task symbols and geometry (TMKit's domain scripts).

A semantics plug-in tells the task-motion planner three things about a domain:

1. the PDDL domain text (``domain_text``), unless the user passes one;
2. the PDDL objects and initial state of a scene (``objects``, ``initial_state``),
   and optionally a goal formula from a goal scene (``goal_from_scene``);
3. how one grounded action is refined into motion (``refine``): a list of
   :class:`MoveTo` steps (an end-effector pose, with alternatives, or a robot
   configuration) and :class:`Attach` steps (reparent a frame).

A plug-in is any object with these attributes; subclass :class:`Semantics` for
the defaults.  ``tmkit plan --semantics FILE.py`` loads (:mod:`tmkit_planner.semantics.loader`)
a Python file that defines ``SEMANTICS`` (an instance) or ``make_semantics(scene) -> Semantics``.
The blocks-world semantics (:mod:`tmkit_planner.semantics.blocks`) is written against
this interface and is the default.

Refinement is called with a :class:`World` (the scene model, a checker, the
current configuration and scene-graph state) and must not change it; the
planner applies the steps, plans the motions, and calls ``refine`` again for
the next action in the new world.  A refinement that cannot work (no grasp, a
place out of reach) raises :class:`RefinementError`: the planner turns it, like
a motion failure, into a constraint on the task level.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from ..checker import Checker
from ..scene import SceneModel, SceneState
from ..task.grounded import Atom, GroundAction

__all__ = [
    "Attach",
    "MoveTo",
    "RefinementError",
    "Semantics",
    "SemanticsPlugin",
    "Step",
    "World",
    "tmkit_script_import",
]


@dataclass(frozen=True)
class World:
    """The geometric situation: robot configuration ``q`` and scene-graph ``state``."""

    scene: SceneModel
    checker: Checker
    q: np.ndarray
    state: SceneState


@dataclass(frozen=True)
class MoveTo:
    """Move the end effector to one of ``poses`` (tried in order), or to ``configuration``.

    ``label`` names the target in messages (e.g. "grasp block_a").
    """

    poses: Sequence[pin.SE3] = ()
    configuration: np.ndarray | None = None
    label: str = ""

    def __post_init__(self) -> None:
        if (self.configuration is None) == (len(self.poses) == 0):
            raise ValueError("MoveTo needs either poses or a configuration, not both")


@dataclass(frozen=True)
class Attach:
    """Reparent ``frame`` under ``new_parent`` (its world pose is kept)."""

    frame: str
    new_parent: str


Step = MoveTo | Attach


class RefinementError(RuntimeError):
    """An action cannot be refined in this geometric situation; ``reason`` is a short tag."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


@runtime_checkable
class SemanticsPlugin(Protocol):
    name: str

    def domain_text(self) -> str: ...

    def objects(self, world: World) -> dict[str, str]: ...

    def initial_state(self, world: World) -> set[Atom]: ...

    def goal_from_scene(self, world: World, goal_scene: SceneModel) -> str: ...

    def refine(self, action: GroundAction, world: World) -> list[Step]: ...


class Semantics:
    """Base class with the defaults of the plug-in interface."""

    name = "semantics"

    def domain_text(self) -> str:
        raise NotImplementedError(f"semantics '{self.name}' ships no PDDL domain: pass one with --domain")

    def objects(self, world: World) -> dict[str, str]:
        raise NotImplementedError

    def initial_state(self, world: World) -> set[Atom]:
        raise NotImplementedError

    def goal_from_scene(self, world: World, goal_scene: SceneModel) -> str:
        raise NotImplementedError(f"semantics '{self.name}' cannot read goals from a goal scene")

    def refine(self, action: GroundAction, world: World) -> list[Step]:
        raise NotImplementedError


_TMKIT_IMPORT = re.compile(r"^\s*(?:import|from)\s+(aminopy|tmsmtpy|TMSMT|CL)\b", re.MULTILINE)


def tmkit_script_import(path: str) -> str | None:
    """``FILE:LINE: imports MODULE`` when a Python file imports TMKit's runtime, else None."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError:
        return None
    m = _TMKIT_IMPORT.search(text)
    if m is None:
        return None
    return f"{path}:{text.count(chr(10), 0, m.start(1)) + 1}: imports {m.group(1)}"
