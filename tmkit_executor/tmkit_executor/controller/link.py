"""How controller mode reaches a robot: the :class:`RobotLink` interface and its registry (ROS-free).

A link is what :class:`~tmkit_executor.controller.ControllerRunner` drives: it says whether the
controller can be commanded, hands over the robot's measured states, sends each motion's timed
trajectory (and a hold), and, where the scene's gripper has a controller of its own, its goals.

Links are registered by name (:func:`register_link`) with a factory and the host they are made
on: ``"node"`` for the executor node's links (``topic``: the controller's
``<controller>/joint_trajectory``; ``action``: its ``FollowJointTrajectory`` action; both in
:mod:`tmkit_executor.ros.robot_link`, which registers them when imported), ``"robot"`` for the
sim's in-process link (``sim``: :class:`~tmkit_executor.sim.link.LockstepLink` on a
:class:`~tmkit_executor.sim.SimRobot`).  A factory is called as
``factory(host, scene, controller, **options)`` (the executor node passes ``callback_group`` and
``robot_source``); :func:`create_link` looks the name up and :func:`link_kind` raises a
ValueError listing the registered names for one it does not know.  A link the executor node
makes may also have ``describe()`` (its part of the node's start-up line) and ``close()``
(called before the node is destroyed).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = [
    "LIMIT_SLACK",
    "GripResult",
    "LinkKind",
    "Measured",
    "RobotLink",
    "create_link",
    "link_kind",
    "link_names",
    "register_link",
]

#: A measured position this far (rad or m) beyond a joint limit is taken at the limit (a servo
#: settling on a limit overshoots it a little; the monitor's limit_tolerance for a robot's stream).
LIMIT_SLACK = 1e-3


@dataclass(frozen=True)
class Measured:
    """One state of the robot: every scene joint's position (scene order), its stamp, a sequence
    number and when it arrived (the executor's clock; 0: at its stamp)."""

    q: np.ndarray
    stamp_ns: int
    seq: int
    received_ns: int = 0


@dataclass(frozen=True)
class GripResult:
    """How a gripper goal ended: ``status`` ``succeeded``, ``aborted``, ``canceled`` or ``rejected``;
    the GripperCommand result's fields (position, effort, stalled, reached_goal)."""

    status: str
    position: float = math.nan
    effort: float = math.nan
    stalled: bool = False
    reached_goal: bool = False


class RobotLink(Protocol):
    """How the runner reaches the robot (the executor node: topics or an action; the sim in-process)."""

    def now_ns(self) -> int: ...

    def ready(self) -> str | None:
        """None when the controller can be commanded, else why not."""

    def latest(self) -> Measured | None: ...

    def wait_state(self, after_seq: int, timeout: float) -> Measured | None:
        """The first state newer than ``after_seq``, waiting up to ``timeout`` s (None: none came)."""

    def send(self, joint_names: Sequence[str], times, positions, velocities, accelerations, start_ns: int) -> None: ...

    def hold(self, joint_names: Sequence[str], positions) -> None:
        """Stop the arm at ``positions`` (a one-point trajectory, at rest)."""

    def motion_failed(self) -> str | None:
        """Why the controller gave up the motion last sent (an action's rejection or abort), else None."""

    def grip(self, position: float, max_effort: float) -> None:
        """Send a goal to the gripper's own controller (robot.gripper_controller)."""

    def grip_result(self) -> GripResult | None:
        """How the last gripper goal ended (None: not yet)."""

    def cancel_grip(self) -> None:
        """Cancel the running gripper goal (the gripper stops where it is)."""


@dataclass(frozen=True)
class LinkKind:
    """A registered controller interface: its name, what it is made on (``host``: ``"node"`` or
    ``"robot"``), its factory ``(host, scene, controller, **options) -> RobotLink`` and one line
    saying what it talks to."""

    name: str
    host: str
    factory: Callable[..., RobotLink]
    summary: str = ""


_KINDS: dict[str, LinkKind] = {}


def register_link(name: str, factory: Callable[..., RobotLink], *, host: str = "node", summary: str = "") -> None:
    """Register the controller interface ``name`` (a second registration of a name replaces the first)."""
    if not name or not name.strip() or name != name.strip():
        raise ValueError(f"a controller interface needs a name without surrounding blanks, got {name!r}")
    _KINDS[name] = LinkKind(name, host, factory, summary)


def link_names(host: str | None = None) -> tuple[str, ...]:
    """The registered names (of links made on ``host``; None: all), in registration order."""
    return tuple(k.name for k in _KINDS.values() if host is None or k.host == host)


def link_kind(
    name: str, host: str | None = None, what: str = "controller interface", also: Sequence[str] = ()
) -> LinkKind:
    """The interface registered as ``name`` (for ``host``); ValueError naming ``what`` and listing
    ``also`` (names the caller resolves itself) and the registered names otherwise."""
    kind = _KINDS.get(name)
    if kind is None or (host is not None and kind.host != host):
        choices = (*also, *link_names(host))
        raise ValueError(f"{what}: {name!r} is not one of {', '.join(choices) or '(none registered)'}")
    return kind


def create_link(name: str, host, scene, controller: str, **options) -> RobotLink:
    """A link of the interface registered as ``name``, made on ``host`` (see the module docstring)."""
    return link_kind(name).factory(host, scene, controller, **options)
