"""How a received joint state becomes the monitor's full configuration (ROS-free)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from tmkit_planner.scene import SceneModel
from tmkit_planner.scene.joints import nearest_turn

__all__ = ["JointMap"]


class _Log(Protocol):
    def log(self, level: str, text: str) -> None: ...


class JointMap:
    """Puts the named positions of a joint state into a full configuration of ``scene``:
    joints the scene does not have are ignored (logged to ``out`` once each), a continuous
    joint's angle is taken the short way from the last state (a driver that wraps it into
    (-pi, pi] crosses the wrap by a small step, not a turn), mimic joints follow their
    master, and a position at most ``limit_tolerance`` beyond a joint limit is taken at the
    limit (a robot's servo settling on a limit it was sent to overshoots it a little)."""

    def __init__(self, scene: SceneModel, out: _Log, limit_tolerance: float = 0.0):
        self.scene = scene
        self.out = out
        self.limit_tolerance = float(limit_tolerance)
        self._wraps = bool(np.any(scene.continuous))  # a continuous joint a driver may report wrapped
        self._names: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}
        self._unknown_reported: set[str] = set()

    def indices(self, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """(positions of the scene's joints in ``names``, their configuration indices), cached."""
        got = self._names.get(names)
        if got is not None:
            return got
        known = [i for i, n in enumerate(names) if n in self.scene.joint_names]
        unknown = [n for n in names if n not in self.scene.joint_names and n not in self._unknown_reported]
        if unknown:
            self._unknown_reported.update(unknown)
            self.out.log(
                "warning",
                f"JointState names joints not in the robot of scene {self.scene.name}: {', '.join(unknown)} "
                "(ignored; reported once)",
            )
        idx = self.scene.variable_indices([names[i] for i in known]) if known else np.zeros(0, dtype=np.intp)
        got = (np.array(known, dtype=np.intp), idx)
        self._names[names] = got
        return got

    def apply(self, q: np.ndarray, names: tuple[str, ...], positions: Sequence[float]) -> np.ndarray:
        """``q`` (changed in place) with the state's positions; the result may be a new array."""
        cols, idx = self.indices(names)
        if idx.size:
            values = np.asarray(positions, dtype=np.float64)
            prev = q.copy() if self._wraps else None
            q[idx] = values[cols]
            if prev is not None:
                q = nearest_turn(q, prev, self.scene.continuous)
            self.scene.apply_mimics(q, idx)
            if self.limit_tolerance > 0:
                c = np.clip(q, self.scene.lower, self.scene.upper)
                q = np.where(np.abs(q - c) <= self.limit_tolerance, c, q)
        return q
