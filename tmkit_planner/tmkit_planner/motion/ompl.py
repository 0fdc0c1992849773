"""The OMPL side: planner names, seeding, the motion validator, the bisection order of checks."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

#: The planner used when none is named.
DEFAULT_PLANNER = "RRTConnect"


class UnknownPlannerError(ValueError):
    """A planner name that the OMPL bindings do not provide."""


@functools.lru_cache(maxsize=1)
def available_planners() -> tuple[str, ...]:
    """Names of the OMPL geometric planners these bindings provide, sorted."""
    names = []
    for n in dir(og):
        c = getattr(og, n)
        if isinstance(c, type) and issubclass(c, ob.Planner) and c is not ob.Planner:
            names.append(n)
    return tuple(sorted(names))


def planner_class(name: str) -> type:
    known = available_planners()
    if name not in known:
        close = [k for k in known if k.lower() == name.lower()]
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UnknownPlannerError(
            f"unknown planner {name!r}{hint}; planners available in these OMPL bindings: {', '.join(known)}"
        )
    return getattr(og, name)


class MotionValidator(ob.MotionValidator):
    """OMPL motion validator that interpolates like :meth:`Checker.check_path`."""

    def __init__(self, si: ob.SpaceInformation, valid: Callable[[ob.State, ob.State], bool]):
        super().__init__(si)
        self._valid = valid  # the motion planner's check (a weak reference: no cycle through OMPL)

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:
        return self._valid(s1, s2)


def seed_ompl(seed: int) -> None:
    """Seed OMPL's RNG for the objects created from now on (quietly: OMPL
    complains when sampling already started, but reseeds nevertheless)."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % 2_147_483_646 + 1)
    finally:
        ou.setLogLevel(level)


def check_timeout(timeout: float) -> None:
    if not (timeout > 0 and math.isfinite(timeout)):
        raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
