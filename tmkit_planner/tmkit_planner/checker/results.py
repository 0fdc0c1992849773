"""What checking answers: one state, the clearance, one motion; the defaults every check shares
(the check resolution's is ``tmkit_planner.defaults.CHECK_RESOLUTION``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: States in the first batch of a motion given to the filter (later batches grow).
FIRST_CHUNK = 8
#: Default tolerance for "first waypoint equals the current configuration".
DEFAULT_JUMP_TOLERANCE = 1e-6
#: Where a minimum distance may be computed: nowhere, at waypoints, at every checked state.
CLEARANCE_MODES = ("none", "waypoints", "states")


@dataclass
class StateCheck:
    """Result of checking one configuration."""

    ok: bool
    violations: list[str]
    min_distance: float | None = None
    closest_pair: tuple[str, str] | None = None


@dataclass(frozen=True)
class Clearance:
    """Minimum distance over the configuration-dependent collision pairs."""

    distance: float
    pair: tuple[str, str] | None


@dataclass
class MotionCheck:
    """Result of checking one motion.

    On failure ``waypoint_index`` and ``parameter`` locate the first invalid
    state: ``(1 - t) * w[i] + t * w[i + 1]`` with ``i = waypoint_index`` and
    ``t = parameter`` in ``[0, 1)`` (``t = 0`` is the waypoint itself).
    ``q_end`` is the final configuration (the last waypoint) when ok.
    """

    ok: bool
    waypoint_index: int | None
    parameter: float | None
    violations: list[str]
    states_checked: int
    min_distance: float | None
    closest_pair: tuple[str, str] | None
    q_end: np.ndarray | None
    q_violation: np.ndarray | None = None


def check_clearance_mode(mode: str) -> None:
    if mode not in CLEARANCE_MODES:
        raise ValueError(f"clearance must be one of {', '.join(CLEARANCE_MODES)}, got {mode!r}")


def dedupe(pairs: Sequence[tuple[str, str]]) -> list[tuple[str, str]]:
    seen: set[frozenset[str]] = set()
    out: list[tuple[str, str]] = []
    for a, b in pairs:
        key = frozenset((a, b))
        if key not in seen:
            seen.add(key)
            out.append((a, b))
    return out
