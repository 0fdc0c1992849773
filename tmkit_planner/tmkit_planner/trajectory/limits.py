"""Joint limits for timing and execution checks: the one place they are read.

* velocity: the URDF's ``<limit velocity=...>`` of each joint (a joint without a
  positive, finite velocity limit is a :class:`LimitError` naming it; there is
  no silent default);
* acceleration and jerk: the caller's values (scalar or one per joint), else
  the scene's ``robot.limits.acceleration`` / ``robot.limits.jerk`` (one number
  for every joint, or ``{JOINT: number}``), else :data:`DEFAULT_ACCELERATION`
  and :data:`DEFAULT_JERK` (also for joints a per-joint mapping leaves out).

Everything that times or checks a motion (planner, executor, monitor, pictures,
benchmarks) calls :func:`joint_limits`, so all of them agree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "DEFAULT_ACCELERATION",
    "DEFAULT_JERK",
    "LimitError",
    "Limits",
    "joint_limits",
]

#: Joint acceleration limit (rad/s^2 or m/s^2) when the caller gives none.
DEFAULT_ACCELERATION = 3.0
#: Joint jerk limit (rad/s^3 or m/s^3) when the caller gives none.
DEFAULT_JERK = 30.0


class LimitError(ValueError):
    """A joint has no usable limit; the message names the joint and where the limit comes from."""


@dataclass(frozen=True)
class Limits:
    """Per-joint velocity, acceleration and jerk limits (positive, finite)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        k = len(self.velocity)
        for name in ("velocity", "acceleration", "jerk"):
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if a.shape != (k,):
                raise ValueError(f"{name} limits must have {k} entries, got {a.shape[0]}")
            if not (np.isfinite(a).all() and (a > 0).all()):
                raise ValueError(f"{name} limits must be positive and finite, got {a.tolist()}")
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.velocity)

    @classmethod
    def from_velocity(
        cls,
        velocity,
        acceleration: float | np.ndarray | None = None,
        jerk: float | np.ndarray | None = None,
    ) -> Limits:
        v = np.asarray(velocity, dtype=np.float64).reshape(-1)
        a = np.full_like(v, DEFAULT_ACCELERATION) if acceleration is None else np.broadcast_to(acceleration, v.shape)
        j = np.full_like(v, DEFAULT_JERK) if jerk is None else np.broadcast_to(jerk, v.shape)
        return cls(v, np.array(a, dtype=np.float64), np.array(j, dtype=np.float64))

    def scaled(self, speed_scale: float) -> Limits:
        """Limits for a speed scale s in (0, 1]: velocity*s, acceleration*s^2, jerk*s^3.

        Scaling this way slows the same profile down uniformly in time.
        """
        if not (math.isfinite(speed_scale) and 0 < speed_scale <= 1):
            raise ValueError(f"speed_scale must be in (0, 1], got {speed_scale}")
        s = float(speed_scale)
        return Limits(self.velocity * s, self.acceleration * s * s, self.jerk * s**3)

    def select(self, indices: Sequence[int] | np.ndarray) -> Limits:
        i = np.asarray(indices, dtype=np.intp)
        return Limits(self.velocity[i], self.acceleration[i], self.jerk[i])


def joint_limits(
    scene,
    names: Sequence[str],
    acceleration: float | Sequence[float] | None = None,
    jerk: float | Sequence[float] | None = None,
) -> Limits:
    """Limits of the joints ``names`` of ``scene`` (a :class:`~tmkit_planner.scene.SceneModel`).

    ``acceleration``/``jerk`` given here win over the scene's
    ``robot.limits``; without either, the defaults apply (see the module doc).

    Raises :class:`LimitError` for an unknown joint or a joint whose URDF gives
    no positive, finite velocity limit.
    """
    model = scene.model
    vel = np.empty(len(names))
    missing = []
    for i, name in enumerate(names):
        if not model.existJointName(name):
            raise LimitError(f"no joint {name!r} in the robot model {model.name!r}")
        j = model.joints[model.getJointId(name)]
        if j.nv != 1:
            raise LimitError(f"joint {name!r} has {j.nv} velocity dimensions; only 1-dof joints can be timed")
        v = float(model.velocityLimit[j.idx_v])
        if not (math.isfinite(v) and v > 0):
            missing.append(name)
        vel[i] = v
    if missing:
        src = getattr(getattr(scene, "spec", None), "robot", None)
        urdf = getattr(src, "urdf", None) or "the URDF"
        raise LimitError(
            f"joint{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"{'have' if len(missing) > 1 else 'has'} no positive velocity limit in {urdf} "
            f'(add <limit velocity="..."/> to the joint)'
        )
    spec_limits = getattr(getattr(getattr(scene, "spec", None), "robot", None), "limits", None) or {}
    acc = (
        _scene_limit(spec_limits, "acceleration", names, DEFAULT_ACCELERATION)
        if acceleration is None
        else np.asarray(acceleration, dtype=np.float64)
    )
    jk = _scene_limit(spec_limits, "jerk", names, DEFAULT_JERK) if jerk is None else np.asarray(jerk, dtype=np.float64)
    return Limits.from_velocity(vel, acc, jk)


def _scene_limit(spec_limits, what: str, names: Sequence[str], default: float) -> np.ndarray:
    """Per-joint ``what`` limits from a scene's ``robot.limits`` (validated when parsed)."""
    value = spec_limits.get(what)
    if value is None:
        return np.full(len(names), default)
    if isinstance(value, Mapping):
        return np.array([float(value.get(n, default)) for n in names], dtype=np.float64)
    return np.full(len(names), float(value))
