"""What following the robot keeps and how a goal stops: tracking errors, the stop, the worst joint (ROS-free)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..stream import StreamStatus

__all__ = ["Stop", "TrackingStats", "worst"]


@dataclass
class TrackingStats:
    """Tracking errors of the last goal: per joint (scene order) max and RMS, in rad."""

    joint_names: tuple[str, ...]
    max_error: np.ndarray
    sum_sq: np.ndarray = field(repr=False)
    samples: int = 0

    @classmethod
    def empty(cls, names: Sequence[str]) -> TrackingStats:
        return cls(tuple(names), np.zeros(len(names)), np.zeros(len(names)), 0)

    def add(self, err: np.ndarray) -> None:
        self.max_error = np.maximum(self.max_error, err)
        self.sum_sq += err * err
        self.samples += 1

    @property
    def rms_error(self) -> np.ndarray:
        return np.sqrt(self.sum_sq / self.samples) if self.samples else np.zeros_like(self.max_error)

    def as_dict(self) -> dict:
        return {
            "samples": self.samples,
            "max_rad": dict(zip(self.joint_names, self.max_error.tolist(), strict=True)),
            "rms_rad": dict(zip(self.joint_names, self.rms_error.tolist(), strict=True)),
        }


class Stop(Exception):
    """A goal ends before its plan did: a violation or a cancel at ``tick``; the arm is then held."""

    def __init__(self, status: StreamStatus, message: str, tick: int):
        super().__init__(message)
        self.status = status
        self.message = message
        self.tick = tick


def worst(err: np.ndarray, tol: np.ndarray) -> tuple[int, float]:
    """The joint furthest beyond its tolerance (relative to it) and its error."""
    ratio = err / tol
    j = int(np.argmax(ratio))
    return j, float(err[j])
