"""Controller mode's tolerances and times, and how the executor node's parameters give them (ROS-free)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ControllerSettings", "parse_tolerances", "settings_of", "tolerance_summary"]


@dataclass(frozen=True)
class ControllerSettings:
    """Tolerances and times of controller mode (the executor node's parameters).

    ``path_tolerance``/``goal_tolerance``: rad (m for prismatic joints) per joint, in the
    scene's joint order.  Times in seconds.
    """

    path_tolerance: np.ndarray
    goal_tolerance: np.ndarray
    start_tolerance: float = 0.01
    goal_time_tolerance: float = 1.0
    feedback_timeout: float = 0.5
    lead_time: float = 0.1
    settle_time: float = 1.0
    #: s a gripper goal (robot.gripper_controller) may take beyond its planned duration
    gripper_timeout: float = 5.0


def parse_tolerances(text: str, joint_names: Sequence[str], default: float, what: str) -> np.ndarray:
    """Per-joint tolerances: ``default`` for every joint, overridden by ``text``
    (``"joint=value,joint=value"``).  Raises ValueError naming the parameter and the entry."""
    tol = np.full(len(joint_names), float(default))
    if not (math.isfinite(default) and default > 0):
        raise ValueError(f"{what}: the tolerance must be a positive number, got {default}")
    for i, item in enumerate(t for t in text.replace(";", ",").split(",") if t.strip()):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise ValueError(f"{what}: entry {i + 1} {item.strip()!r} is not joint=value")
        if name not in joint_names:
            raise ValueError(f"{what}: unknown joint {name!r}; joints: {', '.join(joint_names)}")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"{what}: {name}: {value.strip()!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{what}: {name}: the tolerance must be a positive number, got {value.strip()}")
        tol[list(joint_names).index(name)] = v
    return tol


def tolerance_summary(tol: np.ndarray, names: Sequence[str]) -> str:
    """``0.05 rad`` when all are equal, else ``joint=value,...``."""
    if np.all(tol == tol[0]):
        return f"{tol[0]:g} rad"
    return ",".join(f"{n}={v:g}" for n, v in zip(names, tol.tolist(), strict=True))


def settings_of(values: Mapping[str, object], joint_names: Sequence[str]) -> ControllerSettings:
    """The :class:`ControllerSettings` of parameter values (names as the executor node's); raises ValueError."""
    return ControllerSettings(
        path_tolerance=parse_tolerances(
            str(values.get("joint_path_tolerances", "")),
            joint_names,
            float(values["path_tolerance"]),
            "joint_path_tolerances",
        ),
        goal_tolerance=parse_tolerances(
            str(values.get("joint_goal_tolerances", "")),
            joint_names,
            float(values["goal_tolerance"]),
            "joint_goal_tolerances",
        ),
        start_tolerance=float(values["start_tolerance"]),
        goal_time_tolerance=float(values["goal_time_tolerance"]),
        feedback_timeout=float(values["feedback_timeout"]),
    )
